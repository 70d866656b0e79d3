job: a2c
seed: 10
env:
  max_steps: 200
  init_state: null
a2c:
  mask_terminal: false
  init: torch
episodes: 90
gamma: 0.6
failure_reward: -10.0
buffer_size: 10000
batch_size: 1000
hidden_dim: 128
actor_lr: 0.0003
critic_lr: 0.0003
test_episodes: 3
save_video: false
