# The UFactory xArm 7 of example-robot-data (7 DOF) holds four set points on a 10 cm circle around its start
# while a 15 N push acts on the middle of the arm (link4, the elbow's link) during every hold: a second 7-DOF
# arm beside the Panda of configs/panda_push.yaml. The start is well inside every joint's URDF limits.
name: xarm7_push
robot:
  example: xarm7
  ee_frame: link_eef
  task: xyz
  q0: [0.0, -0.3, 0.0, 1.2, 0.0, 1.5, 0.0]
controller:
  type: ppc
funnel:
  rho_inf: 0.01
  decay: 2.0
  delta: 0.8
reference:
  circle: {center: [0.38669, 0.0, 0.51851], radius: 0.1, count: 4}
  move_time: 2.0
  hold_time: 2.0
  profile: minjerk
disturbances:
  - {type: force, link: link4, point: [0.0, 0.0, 0.0], force: [0.0, 15.0, 0.0], during: holds}
simulation:
  dt: 0.001
  physics_dt: 0.00025
  integrator: rk4
  duration: auto
