# CSCI699 HW2 Problem 3: tabular Q-learning on the custom gridworlds, the DQN's comparison row.
#   hammerlab --config tabular [env=gridworld_mines] [reward=shaped]
defaults:
  - env: gridworld_apple
  - _self_
job: tabular
seed: 1
reward: sparse              # sparse or shaped (env.shaping)
gamma: 0.99
alpha: 0.5
num_train_steps: 60000      # env steps, as the DQN's
epsilon_start: 1.0
epsilon_end: 0.05
epsilon_decay_steps: 20000
eval_every: 2000
num_eval_episodes: 50       # greedy, on the DQN's evaluation layouts
