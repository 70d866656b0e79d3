# USC CSCI699 HW2 Problem 1c: policy iteration on a 3-state, 2-action MDP.
#   hammerlab --config policy_iteration [method=value_iteration] [gamma=0.5]
# Type in another small MDP by editing the lists below (or a copy of this file).
job: policy_iteration
method: policy_iteration   # or value_iteration (from V = 0, until sup|ΔV| < tolerance)
gamma: 0.9
tolerance: 1.0e-12
max_iterations: 1000       # policy iterations, or value sweeps
states: [A, B, C]
actions: [X, Y]
# R(s, a): one row per state (in `states` order), one column per action.
rewards:
  - [5.0, -2.0]    # A
  - [1.0, 2.0]     # B
  - [-1.0, 0.0]    # C
# P(s' | s, a): for each action, one row per state s, one column per s'.
transitions:
  X:
    - [0.3, 0.6, 0.1]
    - [0.7, 0.2, 0.1]
    - [0.4, 0.4, 0.2]
  Y:
    - [0.2, 0.4, 0.4]
    - [0.1, 0.6, 0.3]
    - [0.3, 0.3, 0.4]
initial_policy: [X, X, X]
