# CSCI699 HW2 Problem 3, scenario B: reach a random goal from the bottom-left
# corner of an N×N grid, visiting as few of the K random mines as possible
# (K uniform in [ceil(max(1, N/8)), floor(N/4)]; mines do not end the episode).
name: gridworld_mines
size: 8
max_steps: 50        # steps before the episode is truncated
view: egocentric      # or absolute: planes in grid coordinates (see README)
shaping:             # used with reward=shaped (added to the sparse +1 at the goal)
  distance: 0.5      # potential-based: Φ(s) = −distance·d(agent, goal)/(2N) (keeps the optimal policy)
  step_penalty: 0.01 # not potential-based: a cost per step
  mine_penalty: 0.2  # not potential-based: a cost per mine visited (the task's second objective)
