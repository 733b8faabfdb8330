# The Panda push scenario (panda_push.yaml) under the task-space PID baseline (pid_task).
name: pid_panda
robot:
  example: panda
  task: xyz
  q0: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
controller:
  type: pid_task
funnel:
  rho_inf: 0.01
  decay: 2.0
  delta: 0.8
reference:
  circle: {center: [0.30702, 0.0, 0.48687], radius: 0.1, count: 4}
  move_time: 2.0
  hold_time: 2.0
  profile: minjerk
disturbances:
  - {type: force, link: panda_link4, point: [0.0, 0.0, 0.0], force: [0.0, 20.0, 0.0], during: holds}
simulation:
  dt: 0.001
  physics_dt: 0.00025
  integrator: rk4
  duration: auto
