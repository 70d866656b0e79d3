# The seed report's settings ("AI-based motion planning": gym FetchReach-v1,
# TF 1.15) for comparison with cfgs/her.yaml (SPEC §10): LayerNorm actor
# 400-300, critic 200-300, batch 128, γ 0.99, HER 'final', 200-step episodes.
# What the report leaves unsaid (noise, targets, normalisation, the cycle
# structure) stays at cfgs/her.yaml's values.
#   hammerlab --config her_report
defaults:
  - her
  - _self_
env:
  max_episode_steps: 200
her:
  strategy: final
  k: 4
gamma: 0.99
batch_size: 128
actor_hidden: [400, 300]
critic_hidden: [200, 300]
actor_layer_norm: true
n_cycles: 10
rollouts_per_cycle: 1     # one 200-step episode per cycle: 2000 env steps per epoch
