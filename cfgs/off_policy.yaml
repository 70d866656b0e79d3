# CS224R HW2 2026 Problem 3: BC + off-policy actor-critic on the Sawyer hammer.
#   hammerlab --config off_policy agent.num_critics=10 utd=5
defaults:
  - env: hammer
  - _self_
job: off_policy
seed: 1
agent:
  lr: 1.0e-4
  hidden_dim: 256
  num_critics: 2          # N critics in the ensemble; the target is a min over 2 of them
  critic_target_tau: 0.005
  stddev: 0.1             # fixed σ of the actor's TruncatedNormal
  stddev_clip: 0.3
  learner_threads: 2      # 1 or 2; same results, 2 uses both cores
utd: 1                    # critic updates per agent step
batch_size: 256
nstep: 3
discount: 0.99
num_train_frames: 300000  # frames = action_repeat x agent steps
eval_every_frames: 2000
num_eval_episodes: 50
bc_freq: 2                # one BC step every bc_freq agent steps
warmup: 2000              # frames before actor/BC updates start
pretrain_steps: 2000      # BC steps on the demos before RL
replay_buffer_size: 1000000
demos: demos
save_video: false
eval_workers: 0           # threads for eval episodes; 0 = all cores
eval_fresh_starts: false  # false: every evaluation uses the same seeded start states
log_every_frames: 1000
