env:
  name: fetch_push
  max_episode_steps: 50
  distance_threshold: 0.05
  target_range: 0.15
  obj_range: 0.15
job: her
seed: 2
her:
  strategy: future
  k: 4
gamma: 0.98
n_epochs: 200
n_cycles: 50
rollouts_per_cycle: 2
batches_per_cycle: 40
batch_size: 256
buffer_size: 1000000
actor_hidden:
- 256
- 256
- 256
critic_hidden:
- 256
- 256
- 256
actor_layer_norm: false
critic_layer_norm: false
actor_lr: 0.001
critic_lr: 0.001
polyak: 0.95
update_every: cycle
action_l2: 1.0
random_eps: 0.3
noise_eps: 0.2
clip_return: true
clip_obs: 200.0
norm_clip: 5.0
norm_eps: 0.01
num_eval_episodes: 10
learner_threads: 2
save_video: false
