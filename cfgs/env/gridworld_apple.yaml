# CSCI699 HW2 Problem 3, scenario A: cut the apple (`use` on it), pick up the
# slices (`use` again), put them on the plate (`use` on the plate) in an N×N grid;
# the agent starts at (0, 0), apple and plate at random distinct cells.
name: gridworld_apple
size: 6
max_steps: 100       # steps before the episode is truncated
view: egocentric      # or absolute: planes in grid coordinates (see README)
shaping:             # used with reward=shaped (added to the sparse +1 at completion)
  subtask: 0.2       # potential-based: Φ = subtask·(stages done: cut 1, carried 2)
  distance: 0.5      # potential-based: Φ = −distance·d(agent, current target)/(2N)
  step_penalty: 0.01 # not potential-based: a cost per step
