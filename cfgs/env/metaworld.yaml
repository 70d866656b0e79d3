# Meta-World hammer-v2/v3's own setting: single steps, 500-step episodes,
# fixed hand start, no zero-action steps.
xml: assets/metaworld/sawyer_xyz/sawyer_hammer.xml
action_repeat: 1
episode_length: 500
hand_init: [0.0, 0.4, 0.2]
hand_init_noise: 0.0
zero_steps_after_reset: 0
frame_skip: 5
forward_after_step: true   # mj_rnePostConstraint + mj_forward after each env step (Meta-World's sequence)
