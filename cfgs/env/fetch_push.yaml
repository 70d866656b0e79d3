# Fetch push (Gymnasium-Robotics 1.4.2 FetchPush-v4 semantics on MuJoCo 2.2.2,
# gymnasium_robotics/envs/fetch/push.py and assets/fetch/push.xml):
# push a 5 cm block to a goal on the table; the gripper is blocked closed.
name: fetch_push
max_episode_steps: 50     # then truncated; never terminated
distance_threshold: 0.05  # success: ‖block − goal‖ < this (metres)
target_range: 0.15        # goal = initial grip xy + U(−r, r)², on the table
obj_range: 0.15           # block = initial grip xy + U(−r, r)², at least 0.1 m from it
