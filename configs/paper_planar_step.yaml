# The paper's simulation study (Sec. V): the 3-DOF planar arm of Table I starts at x(0) = [0.4, 2] m, visits six
# set points on a circle of radius 0.4 m around it (step changes of the desired position), holds each for 2 s
# while the disturbance tau_d = [-10, -20, 10] N m acts, with Kp = 50 I, k1 = 10, Gamma = 0.1 I at 1 ms.
# The paper gives no funnel or null-space gains; ours are below. barrier_weight: 1.0 is the paper's V1 = xi^T xi / 2.
name: paper_planar_step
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
  profile: step
disturbances:
  - {type: joint_torque, torque: [-10.0, -20.0, 10.0], during: holds}
simulation:
  dt: 0.001
  physics_dt: 0.001             # RK4 at the control period: x within 1.8e-6 m of RK4 at 0.25 ms, 3x faster (measured)
  integrator: rk4
  duration: auto
