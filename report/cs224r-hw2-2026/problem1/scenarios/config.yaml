job: gridworld
seed: 0
scenario: all
grid:
  width: 5
  height: 4
  start:
  - 0
  - 0
  goal_1:
  - 4
  - 3
  goal_2:
  - 4
  - 0
scenarios:
  '1':
    r_step: -1.0
    r_goal_1: 10.0
    r_goal_2: 5.0
  '2':
    r_step: -2.0
    r_goal_1: 10.0
    r_goal_2: 5.0
  '3':
    r_step: 1.0
    r_goal_1: 1.0
    r_goal_2: 1.0
alpha: 0.2
gamma: 0.98
epsilon_start: 0.4
epsilon_end: 0.02
epsilon_decay_episodes: 5000
num_episodes: 5000
horizon: 20
