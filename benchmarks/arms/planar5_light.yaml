# Issue 16's light-link arm: a 5-DOF planar arm (urdf/planar5_light: links 1-4 kg, 0.2-0.6 m) moving in a
# horizontal plane (gravity along the joint axes, so it does no work). Step changes of the set point to six
# points on a 20 cm circle around its start (the paper's 3 s moves, 2 s holds), and a joint torque
# tau_d = [-4, 3, -2, 1, 0.5] N m during every hold. PPC at its default parameters: the case where the paper's
# adaptive observer holds worse than no observer (benchmarks/OBSERVERS.md).
name: planar5_light
robot:
  urdf: ../../urdf/planar5_light/planar5_light.urdf
  ee_frame: ee
  task: xy
  gravity: [0.0, 0.0, -9.81]    # horizontal plane of motion
  q0: [0.2, 0.5, 0.5, 0.5, 0.5]
controller:
  type: ppc
funnel:
  rho_inf: 0.01
  decay: 2.0
  delta: 0.8
reference:
  circle: {center: [0.95905, 1.27332], radius: 0.2, count: 6}
  move_time: 3.0
  hold_time: 2.0
  profile: step
disturbances:
  - {type: joint_torque, torque: [-4.0, 3.0, -2.0, 1.0, 0.5], during: holds}
simulation:
  dt: 0.001
  physics_dt: 0.00025
  integrator: rk4
  duration: auto
