# Quadruped walking a clockwise circle (CS224R 2025 Problem 1.1). dm-control 1.0.53 suite/quadruped.xml.
name: quadruped
model: assets/dm_control/suite/quadruped.xml
duration: 20.0
planner:                # this project's circle-walk settings (measured with a C prototype on MuJoCo 2.2.2: N 30, P 3, horizon 0.35, σ 0.3)
  samples: 30
  knots: 3
  interpolation: linear
  sigma: 0.3
  horizon: 0.35
  agent_dt: 0.02
  threads: 2
cost:
  # The handout's Table 1: w0 height weight, w1 position weight, w2 goal speed (m/s),
  # w3 goal turn rate (rad/s; < 0 clockwise): a 1 m circle at 0.25 m/s.
  w: [1.0, 5.0, 0.25, -0.25]
  c: [2.0, 0.5, 0.01, 0.01, 0.01]    # upright, heading, posture, effort, angvel
  norm: [smooth_abs, l2, quadratic, quadratic, quadratic, quadratic, quadratic]
  p: [0.02, 0.02, 0.0, 0.0, 0.0, 0.0, 0.0]
quadruped:
  height_target: 0.45   # torso over the mean toe height (m)
  fall_height: 0.2      # fell: torso centre below this (m), or upside down
  init_noise: 0.05      # start: leg joints moved by U(±0.05) rad
  settle: 0.5           # s standing with zero controls before planning starts
  marker_height: 0.9    # the ball marking the goal is drawn this high (m)
  bar_tracking: 0.05    # the bar: mean tracking error < 5 cm, upright throughout
render:
  width: 480
  height: 480
  camera: free
  azimuth: 90.0
  elevation: -50.0
  distance: 5.0
  lookat: [0.0, -1.0, 0.0]
  shadows: false
  multisample: false
