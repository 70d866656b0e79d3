# Fetch reach (Gymnasium-Robotics 1.4.2 FetchReach-v4 semantics on MuJoCo 2.2.2,
# gymnasium_robotics/envs/fetch/reach.py and assets/fetch/reach.xml):
# move the gripper to a goal within ±0.15 m of its start, in the air.
name: fetch_reach
max_episode_steps: 50     # then truncated; never terminated
distance_threshold: 0.05  # success: ‖grip − goal‖ < this (metres)
target_range: 0.15        # goal = initial grip + U(−r, r)³
obj_range: 0.15           # unused by reach
