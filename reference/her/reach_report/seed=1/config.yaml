env:
  name: fetch_reach
  max_episode_steps: 200
  distance_threshold: 0.05
  target_range: 0.15
  obj_range: 0.15
job: her
seed: 1
her:
  strategy: final
  k: 1
gamma: 0.99
n_epochs: 10
n_cycles: 10
rollouts_per_cycle: 1
batches_per_cycle: 40
batch_size: 128
buffer_size: 1000000
actor_hidden:
- 400
- 300
critic_hidden:
- 200
- 300
actor_layer_norm: true
critic_layer_norm: true
actor_lr: 0.001
critic_lr: 0.001
polyak: 0.999
update_every: step
action_l2: 0.0
random_eps: 0.3
noise_eps: 0.2
clip_return: false
clip_obs: 200.0
norm_clip: 5.0
norm_eps: 0.01
num_eval_episodes: 10
learner_threads: 2
save_video: false
