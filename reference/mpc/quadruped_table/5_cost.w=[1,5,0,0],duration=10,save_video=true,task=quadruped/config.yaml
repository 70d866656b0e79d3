task:
  name: quadruped
  model: assets/dm_control/suite/quadruped.xml
  duration: 20.0
  planner:
    samples: 30
    knots: 3
    interpolation: linear
    sigma: 0.3
    horizon: 0.35
    agent_dt: 0.02
    threads: 2
  cost:
    w:
    - 1.0
    - 5.0
    - 0.25
    - -0.25
    c:
    - 2.0
    - 0.5
    - 0.01
    - 0.01
    - 0.01
    norm:
    - smooth_abs
    - l2
    - quadratic
    - quadratic
    - quadratic
    - quadratic
    - quadratic
    p:
    - 0.02
    - 0.02
    - 0.0
    - 0.0
    - 0.0
    - 0.0
    - 0.0
  quadruped:
    height_target: 0.45
    fall_height: 0.2
    init_noise: 0.05
    settle: 0.5
    marker_height: 0.9
    bar_tracking: 0.05
  render:
    width: 480
    height: 480
    camera: free
    azimuth: 90.0
    elevation: -50.0
    distance: 5.0
    lookat:
    - 0.0
    - -1.0
    - 0.0
    shadows: false
    multisample: false
job: mpc
seed: 1
duration: 10
planner:
  samples: null
  knots: null
  interpolation: null
  sigma: null
  horizon: null
  agent_dt: null
  threads: null
cost:
  w:
  - 1
  - 5
  - 0
  - 0
  c: null
  norm: null
  p: null
save_video: true
video_fps: 30
