# The paper's scenario (see paper_planar_step.yaml) with minimum-jerk moves and, instead of the joint torque, a
# 40 N push on the middle of link 2 during every hold: the body yields in the null space, the tip holds.
name: paper_planar_force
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
  - {type: force, link: link2, point: [0.65, 0.0, 0.0], force: [0.0, -40.0, 0.0], during: holds}
simulation:
  dt: 0.001
  physics_dt: 0.00025
  integrator: rk4
  duration: auto
