# CSCI699 HW2 Problem 3: DQN on the custom gridworlds, sparse vs shaped rewards.
#   hammerlab --config dqn env=gridworld_mines reward=shaped
#   hammerlab --config dqn env=gridworld_apple reward=sparse
defaults:
  - env: gridworld_mines
  - _self_
job: dqn
seed: 1
reward: sparse              # sparse: 1 when the task is done, else 0; shaped: plus env.shaping
gamma: 0.99
num_train_steps: 60000      # env steps
learning_starts: 1000
train_every: 1              # one update every this many env steps
batch_size: 64
buffer_size: 50000
lr: 5.0e-4
hidden_dim: 128             # two hidden layers
double_dqn: true            # false: plain DQN's max over the target network
target_update_every: 500    # env steps between target updates
target_tau: 1.0             # 1: a hard copy; < 1: Polyak averaging
epsilon_start: 1.0
epsilon_end: 0.05
epsilon_decay_steps: 20000
eval_every: 2000            # env steps; greedy, on a fixed set of seeded layouts
num_eval_episodes: 50
log_every: 1000
