# A planar arm on a linear rail (urdf/planar_slider: a prismatic joint with limits -0.5 to 0.5 m, then three
# revolute links of 0.5, 0.4, 0.3 m) in a vertical plane holds four set points on a 10 cm circle around its start
# while a 15 N push acts on the middle of link 2 during every hold: an arm with a prismatic joint.
name: slider_push
robot:
  urdf: ../../urdf/planar_slider/planar_slider.urdf
  ee_frame: ee
  task: xy
  gravity: [0.0, -9.81, 0.0]    # the arm moves in a vertical plane; the rail is horizontal
  q0: [0.0, 1.0, -0.8, -0.6]    # slider [m], joints [rad]
controller:
  type: ppc
funnel:
  rho_inf: 0.01
  decay: 2.0
  delta: 0.8
reference:
  circle: {center: [0.93850, 0.38338], radius: 0.1, count: 4}
  move_time: 2.0
  hold_time: 2.0
  profile: minjerk
disturbances:
  - {type: force, link: link2, point: [0.2, 0.0, 0.0], force: [0.0, -15.0, 0.0], during: holds}
simulation:
  dt: 0.001
  physics_dt: 0.00025
  integrator: rk4
  duration: auto
