# CS224R HW2 2026 Problem 2: PPO with a reverse-KL penalty to a BC reference.
#   hammerlab --config on_policy [agent.reverse_kl_coef=0.0] [ppo.step_per_minibatch=true]
defaults:
  - env: hammer
  - _self_
job: on_policy
seed: 1
agent:
  lr: 3.0e-4
  hidden_dim: 64
  clip_eps: 0.1
  ppo_epochs: 3
  value_coef: 0.5
  entropy_coef: 0.01
  reverse_kl_coef: 0.01
  gae_lambda: 0.99
  gamma: 0.99
  max_grad_norm: 1.0
  # The learned σ = exp(head).clamp(min_std, max_std). The course clamps at
  # (1e-5, 1); min_std=0.1 is one of the two defaults here that are not the course's:
  # the demos' gripper action is exactly 0 or 0.8, so under a 1e-5 floor BC
  # shrinks that σ to ~3e-3, which skews the BC fit and blows up the reverse-KL
  # estimate (results/README.md, PPO). agent.min_std=1e-5 is the course's actor.
  # soft_std_bounds=true: σ = exp(ln min + (ln max − ln min)·sigmoid(head)), the
  # same range with a gradient far beyond the clamp's (head 0 → σ = √(min·max)).
  min_std: 0.1
  max_std: 1.0
  soft_std_bounds: false
  # sampled: the course's reverse-KL estimate on rollout actions,
  # mean(ρ·(log π(a) − log π_ref(a))); analytic: the closed-form KL between the
  # two diagonal Gaussians (finite for any actions, no sampling noise).
  kl_estimator: sampled
  # true: the σ clamp passes its gradient through at max_std (false: the course's clamp).
  std_straight_through: false
ppo:
  # false: sum the gradients of an epoch's minibatches, one step per epoch (the course code);
  # true: one Adam step per minibatch (standard PPO).
  step_per_minibatch: false
  # false: an episode end (time limit) masks the bootstrap, as the course does.
  bootstrap_time_limit: false
rollout_length: 4096      # agent steps per rollout, spanning episodes
# Envs stepped in lockstep, each with its own seed (1 = the course): a rollout's
# steps are split evenly across them, GAE per env. It changes the data.
num_envs: 1
env_threads: 1            # threads stepping the envs (speed only: same CSVs for any value)
batch_size: 64            # PPO minibatch
# BC steps before PPO; the reference policy is frozen after them. The course
# takes 10000 (pretrain_steps=10000); the second default here that is not the
# course's: after 10k steps BC-only success is 0.29 ± 0.08 on seeds 6-15 and
# PPO ends ≥ 25 % on 8 of 10; after 30k 0.57 ± 0.23 and 10 of 10 (results/README.md).
pretrain_steps: 30000
pretrain_batch_size: 64
num_train_frames: 1000000
eval_every_frames: 20000   # evaluations fall between rollouts: at the first rollout boundary ≥ this many frames after the last (0, 24576, 49152, … here)
num_eval_episodes: 50
demos: demos
save_video: false
eval_workers: 0
eval_fresh_starts: false  # false: every evaluation uses the same seeded start states
