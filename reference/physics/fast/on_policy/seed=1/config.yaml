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
job: on_policy
seed: 1
agent:
  lr: 0.0003
  hidden_dim: 64
  clip_eps: 0.1
  ppo_epochs: 3
  value_coef: 0.5
  entropy_coef: 0.01
  reverse_kl_coef: 0.01
  gae_lambda: 0.99
  gamma: 0.99
  max_grad_norm: 1.0
  min_std: 0.1
  max_std: 1.0
  soft_std_bounds: false
  kl_estimator: sampled
  std_straight_through: false
ppo:
  step_per_minibatch: false
  bootstrap_time_limit: false
rollout_length: 4096
num_envs: 1
env_threads: 1
batch_size: 64
pretrain_steps: 30000
pretrain_batch_size: 64
num_train_frames: 200000
eval_every_frames: 20000
num_eval_episodes: 50
demos: demos
save_video: false
eval_workers: 1
eval_fresh_starts: false
