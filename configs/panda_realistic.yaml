# The Franka Panda as a real torque-controlled arm sees it: panda_push's four set points on a 10 cm circle,
# minimum-jerk moves and the 20 N push on panda_link4 during the holds, now with the URDF torque limits
# (87 / 12 N m), a torque-rate limit of 1000 N m/s (1 N m per 1 ms period), encoder noise of 1e-4 rad on q,
# joint velocity estimated from those positions (no velocity sensor), one control period of measurement delay,
# and a plant whose link masses and inertias differ from the controller's model by up to 10 % (seeded).
name: panda_realistic
robot:
  example: panda
  task: xyz
  q0: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
controller:
  type: ppc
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
  torque_limits: urdf
  torque_rate_limit: 1000.0
  measurement_noise: [1.0e-4, 0.0]   # [rad, rad/s]: on q only; the velocity is estimated from q
  velocity_estimate: {cutoff_hz: 30.0}   # no velocity sensor; the state filter (auto: 4.3 Hz here) estimates v from q
  measurement_delay: 1
  plant: {mass_perturbation: 0.1}   # each link's mass and inertia x a factor in [0.9, 1.1] (seed)
  seed: 0
