job: a2c
seed: 6
env:
  max_steps: 200
  init_state: null
a2c:
  mask_terminal: true
  init: torch
episodes: 90
gamma: 0.99
failure_reward: -10.0
buffer_size: 10000
batch_size: 256
hidden_dim: 128
actor_lr: 0.002
critic_lr: 0.002
test_episodes: 3
save_video: false
