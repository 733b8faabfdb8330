# The paper's scenario (see paper_planar_step.yaml) with smooth minimum-jerk moves instead of step changes.
name: paper_planar_minjerk
robot:
  urdf: ../urdf/planar3/planar3.urdf
  ee_frame: ee
  task: xy
  gravity: [0.0, -9.81, 0.0]    # the arm moves in a vertical plane (the paper does not say; see urdf/planar3)
  x0: [0.4, 2.0]
  q_guess: [0.5, 1.3, 1.3]      # elbow-up branch of the IK
controller:
  type: ppc
  kp: 50.0
  k1: 10.0
  gamma: 0.1
  barrier_weight: 1.0
  observer: adaptive
  null_frequency: 4.0
funnel:
  rho_inf: 0.01
  decay: 2.0
  delta: 0.8
reference:
  circle: {center: [0.4, 2.0], radius: 0.4, count: 6, start_angle: 2.0943951}
  move_time: 3.0
  hold_time: 2.0
  profile: minjerk
disturbances:
  - {type: joint_torque, torque: [-10.0, -20.0, 10.0], during: holds}
simulation:
  dt: 0.001
  physics_dt: 0.00025
  integrator: rk4
  duration: auto
