# CS224R HW2 Problem 1: tabular Q-learning on a 5x4 gridworld.
# hammerlab --config gridworld [scenario=1|2|3|all] [alpha=0.1] ...
job: gridworld
seed: 0
# Which reward scenario to train: a key of `scenarios`, or all of them.
scenario: all
grid:
  width: 5
  height: 4
  start: [0, 0]
  goal_1: [4, 3]   # 7 steps away
  goal_2: [4, 0]   # 4 steps away
# r(s, a, s') = r_step + r_goal_1*[s' = goal_1] + r_goal_2*[s' = goal_2]
scenarios:
  "1": {r_step: -1.0, r_goal_1: 10.0, r_goal_2: 5.0}
  "2": {r_step: -2.0, r_goal_1: 10.0, r_goal_2: 5.0}
  "3": {r_step: 1.0, r_goal_1: 1.0, r_goal_2: 1.0}
alpha: 0.2
gamma: 0.98
# epsilon decays linearly from epsilon_start to epsilon_end over epsilon_decay_episodes
epsilon_start: 0.4
epsilon_end: 0.02
epsilon_decay_episodes: 5000
num_episodes: 5000
horizon: 20
