# DDPG + hindsight experience replay on Fetch, with OpenAI baselines' HER
# defaults (openai/baselines baselines/her/experiment/config.py, Andrychowicz et al. 2017;
# baselines runs 1 worker with 2 parallel rollouts per cycle).
#   hammerlab --config her                      FetchReach, 10 epochs = 10k env steps
#   hammerlab --config her her.strategy=none    DDPG alone
#   hammerlab --config her env=fetch_push n_cycles=50 n_epochs=200
defaults:
  - env: fetch_reach
  - _self_
job: her
seed: 1
her:
  strategy: future        # future | final | episode | none
  k: 4                    # relabelled : original = k : 1 (future_p = 0.8)
gamma: 0.98
n_epochs: 10
n_cycles: 10              # per epoch (baselines: 10 for reach, 50 for the others)
rollouts_per_cycle: 2     # episodes collected per cycle
batches_per_cycle: 40     # updates per cycle, then the targets
batch_size: 256
buffer_size: 1000000      # transitions (whole episodes)
actor_hidden: [256, 256, 256]
critic_hidden: [256, 256, 256]
actor_layer_norm: false
critic_layer_norm: false
actor_lr: 0.001
critic_lr: 0.001
polyak: 0.95              # target ← polyak·target + (1 − polyak)·online, once per cycle
update_every: cycle       # cycle: batches_per_cycle updates after the cycle's rollouts, then the targets; step: one update + target update per env step
action_l2: 1.0            # actor loss + action_l2·mean(π²)
random_eps: 0.3           # probability of a uniform random action
noise_eps: 0.2            # Gaussian noise σ on the actor's action
clip_return: true         # targets clipped to [−1/(1−γ), 0]
clip_obs: 200.0           # observations and goals clipped before normalising
norm_clip: 5.0            # normalised inputs clipped to ±this
norm_eps: 0.01            # the normaliser's smallest std
num_eval_episodes: 10     # deterministic episodes after each epoch
learner_threads: 2        # 1 or 2: the critic and actor losses on one or two threads (same numbers); bench her, idle machine: 3.6-4.1 vs 6.0-6.6 ms per update
save_video: false         # videos/epoch_N.mp4: the first evaluation episode, goal drawn in red
