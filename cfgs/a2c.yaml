# USC CSCI699 HW2 Problem 2: A2C on cart-pole with the settings of the course notebook p2_a2c.ipynb.
#   hammerlab --config a2c [seed=2] [a2c.mask_terminal=true] [gamma=0.99]
job: a2c
seed: 1
env:
  max_steps: 200          # CartPole-v0 (the notebook's); 500 is v1
  init_state: null        # or [x, x_dot, theta, theta_dot] to start every episode there
a2c:
  mask_terminal: false    # true: no bootstrap at terminations (the notebook bootstraps through them)
  init: torch             # PyTorch's nn.Linear default (the notebook's); or orthogonal
episodes: 90
gamma: 0.6
failure_reward: -10.0     # replaces the last reward of an episode that fails before max_steps
buffer_size: 10000        # the newest rows kept
batch_size: 1000          # rows per update, without replacement; updates start at this many rows
hidden_dim: 128
actor_lr: 3.0e-4
critic_lr: 3.0e-4
test_episodes: 3          # after training, each with the greedy and the sampled policy
save_video: false         # videos/test_greedy.mp4 of the first greedy test episode
