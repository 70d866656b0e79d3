env:
  name: gridworld_apple
  size: 6
  max_steps: 100
  view: egocentric
  shaping:
    subtask: 0.2
    distance: 0.5
    step_penalty: 0.01
num_eval_episodes: 50
job: tabular
seed: 1
reward: shaped
gamma: 0.99
alpha: 0.5
num_train_steps: 60000
epsilon_start: 1.0
epsilon_end: 0.05
epsilon_decay_steps: 20000
eval_every: 2000
