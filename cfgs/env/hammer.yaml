# The Sawyer hammer task as CS224R HW2 runs it (the CS224R HW2 handout and starter
# code, on Meta-World 3.1.1's sawyer_hammer scene and SawyerXYZEnv step).
# Meta-World's own defaults: `env=metaworld` (cfgs/env/metaworld.yaml).
xml: assets/metaworld/sawyer_xyz/sawyer_hammer.xml
action_repeat: 2            # env steps per agent step
episode_length: 50          # agent steps per episode (= 100 env steps)
hand_init: [0.1, 0.5, 0.30] # mocap target during the reset settle
hand_init_noise: 0.03       # std of the Gaussian added to hand_init per reset
zero_steps_after_reset: 10  # zero-action env steps after reset
frame_skip: 5               # mj_step calls per env step (0.0125 s)
forward_after_step: true   # mj_rnePostConstraint + mj_forward after each env step (Meta-World's sequence)
