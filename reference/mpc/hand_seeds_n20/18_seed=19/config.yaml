task:
  name: hand
  model: assets/hand/hand/manipulate_block.xml
  duration: 3.0
  planner:
    samples: 20
    knots: 6
    interpolation: linear
    sigma: 0.1
    horizon: 0.25
    agent_dt: 0.01
    threads: 1
  cost:
    w:
    - 20.0
    - 3.0
    - 10.0
    - 0.1
    c: []
    norm:
    - l22
    - quadratic
    - quadratic
    - quadratic
    p:
    - 0.02
    - 0.0
    - 0.0
    - 0.0
  hand:
    palm_offset:
    - 0.0
    - -0.026
    - 0.08
    goal_axis:
    - 1.0
    - 0.0
    - 0.0
    goal_angle_deg: 90.0
    drop_below: 0.04
    init_noise: 0.005
    init_yaw_deg: 10.0
    settle: 0.2
    marker_offset:
    - -0.12
    - 0.0
    - 0.0
    bar_deg: 30.0
    bar_time: 3.0
  render:
    width: 480
    height: 480
    camera: free
    azimuth: 90.0
    elevation: -40.0
    distance: 0.45
    lookat:
    - 0.95
    - 0.88
    - 0.17
    shadows: false
    multisample: false
job: mpc
seed: 19
duration: null
planner:
  samples: null
  knots: null
  interpolation: null
  sigma: null
  horizon: null
  agent_dt: null
  threads: null
cost:
  w: null
  c: null
  norm: null
  p: null
save_video: false
video_fps: 30
