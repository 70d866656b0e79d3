# CS224R 2025 Problem 1: MuJoCo MPC's predictive-sampling planner with designed costs.
#   hammerlab --config mpc [task=quadruped] [duration=5] [cost.w=[20,3,10,1]] [planner.horizon=2.5] [save_video=true]
# Each task's values live in cfgs/task/<task>.yaml (task.planner, task.cost, task.duration);
# the null keys below keep them, a value set here (or on the command line) replaces them.
defaults:
  - task: hand
  - _self_
job: mpc
seed: 1                 # fixes the planner's noise and the start state
duration: null          # simulated seconds (null: task.duration)
planner:
  samples: null         # candidates per planning step, the nominal included (N)
  knots: null           # spline knots per actuator (P)
  interpolation: null   # zero | linear | cubic
  sigma: null           # knot noise, control units (absolute)
  horizon: null         # rollout length, simulated seconds
  agent_dt: null        # simulated seconds between planning steps (rounded to whole mj_steps, at least one)
  threads: null         # rollout threads (results are the same for any number)
cost:
  w: null               # the handout's [w0, w1, w2, w3]
  c: null               # weights of the other terms (quadruped: upright, heading, posture, effort, angvel)
  norm: null            # per term: quadratic | l22 | l2 | smooth_abs | cosh
  p: null               # per term: the norm's parameter
save_video: false       # videos/mpc.mp4 in the run directory
video_fps: 30           # frames per simulated second (the video plays in real time)
