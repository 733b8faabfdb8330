# The Panda of panda_push on the MuJoCo engine, with a fixed box beside its elbow. The 20 N push on panda_link4
# during every hold swings the elbow sideways (+y, about 5 cm when nothing is in the way); the box stands 2 cm from
# the elbow (panda_link3's collision mesh) at rest, so the pushed body meets it and leans on it while the hand
# holds its set point in the funnel. metrics.json reports the contact (steps, peak normal force per link).
# The body is the soft one of the inertia-scaled posture spring alone (kv_floor: 0): with the default floor of
# 50 N m/rad (docs/derivation.md §6.1) the elbow yields only about 1.4 cm in a hold, less than it sweeps sideways
# during the moves, so no box placement meets it in the holds without touching it in the moves (measured).
name: panda_obstacle
robot:
  example: panda
  task: xyz
  q0: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
controller:
  type: ppc
  kv_floor: 0.0        # [N m/rad]: a compliant body, to meet the box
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
obstacles:
  - {name: box, shape: box, size: [0.12, 0.1, 0.12], position: [-0.2, 0.18, 0.58]}
simulation:
  engine: mujoco
  dt: 0.001
  physics_dt: 0.00025
  integrator: rk4
  duration: auto
