# In-hand manipulation (CS224R 2025 Problem 1.2): keep the cube in the Shadow hand
# and turn it to a goal orientation. Gymnasium-Robotics 1.4.2 hand/manipulate_block.xml.
name: hand
model: assets/hand/hand/manipulate_block.xml
duration: 3.0
planner:                # MJPC's 2023 Hand task (mujoco_mpc mjpc/tasks/hand/task.xml: sampling, 10 samples, 6 knots, σ 0.1, horizon 0.25)
  samples: 10
  knots: 6
  interpolation: linear
  sigma: 0.1
  horizon: 0.25
  agent_dt: 0.01
  threads: 2
cost:
  w: [20.0, 3.0, 10.0, 0.1]        # cube_pos, cube_ori, cube_vel, actuation (the handout's part 2a weights)
  c: []
  norm: [l22, quadratic, quadratic, quadratic]
  p: [0.02, 0.0, 0.0, 0.0]
hand:
  palm_offset: [0.0, -0.026, 0.08]   # where the cube rests, in the palm body's frame (m)
  goal_axis: [1.0, 0.0, 0.0]         # world axis of the goal rotation (x: roll the cube over)
  goal_angle_deg: 90.0               # goal = start orientation turned this far
  drop_below: 0.04                   # dropped: cube centre this far below the palm point (m)
  init_noise: 0.005                  # start: cube x, y moved by U(±0.005) m
  init_yaw_deg: 10.0                 # and its yaw by U(±10°)
  settle: 0.2                        # s with the home controls before planning starts
  marker_offset: [-0.12, 0.0, 0.0]   # the goal cube is drawn here, from the palm point (m)
  bar_deg: 30.0                      # the bar: orientation error < 30° within 3 s, cube in hand
  bar_time: 3.0
render:
  width: 480
  height: 480
  camera: free
  azimuth: 90.0
  elevation: -40.0
  distance: 0.45
  lookat: [0.95, 0.88, 0.17]
  shadows: false
  multisample: false
