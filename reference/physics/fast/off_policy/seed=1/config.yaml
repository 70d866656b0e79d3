env:
  xml: assets/metaworld/sawyer_xyz/sawyer_hammer.xml
  action_repeat: 2
  episode_length: 50
  hand_init:
  - 0.1
  - 0.5
  - 0.3
  hand_init_noise: 0.03
  zero_steps_after_reset: 10
  frame_skip: 5
  forward_after_step: true
job: off_policy
seed: 1
agent:
  lr: 0.0001
  hidden_dim: 256
  num_critics: 2
  critic_target_tau: 0.005
  stddev: 0.1
  stddev_clip: 0.3
  learner_threads: 1
utd: 1
batch_size: 256
nstep: 3
discount: 0.99
num_train_frames: 20000
eval_every_frames: 2000
num_eval_episodes: 50
bc_freq: 2
warmup: 2000
pretrain_steps: 2000
replay_buffer_size: 1000000
demos: demos
save_video: false
eval_workers: 1
eval_fresh_starts: false
log_every_frames: 1000
