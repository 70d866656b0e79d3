# The seed report's settings ("AI-based motion planning": gym FetchReach-v1,
# TF 1.15), read from its hyperparameter list and its actor, critic and
# training-code snippets, for comparison with cfgs/her.yaml:
# - one critic and one actor update after every env step, each followed by a
#   soft update of both targets (the training snippet: train_critic,
#   train_actor, update_critic_target_net, update_target_tar inside the step
#   loop), once the buffer holds more than batch_size transitions;
# - τ: the report's target update is θ′ ← τθ + (1 − τ)θ′ with no value given;
#   τ = 0.001 is the DDPG paper's (Lillicrap et al. 2016, section 7), so
#   polyak = 1 − τ = 0.999;
# - batch 128, Adam lr 1e-3 for both, γ 0.99, 200-step episodes (its list);
# - the target r + γ·Q′(s′, μ′(s′)), not clipped (the snippet's `tar`), and an
#   actor loss without an action penalty (its actor gradient is
#   −∂Q/∂a·∂μ/∂θ / batch alone): clip_return false, action_l2 0;
# - HER 'final', relabelled : original = 1 : 1 (each transition kept with its
#   own goal and with the episode's final achieved goal): k 1, drawn when a
#   batch is sampled (half the rows relabelled), the same mixture;
# - actor 400-300, critic 200-300, LayerNorm after each hidden layer in both
#   (the snippets' tc.layers.layer_norm; the text's "batch-normalization" is
#   not what its code does).
# Not followed (the report's, then what runs here):
# - the inputs' LayerNorm over the whole batch (begin_norm_axis=0): the
#   running observation/goal normaliser of cfgs/her.yaml;
# - the critic's action branch (state → 200 → 200, action → 200, joined, then
#   300): here [o, g, u] enters one 200-300 MLP;
# - the last layers' U(±0.003) init: orthogonal init as every hammerlab MLP;
# - 5000 episodes (1M env steps, 7.5 h on a P100): 100 episodes, 20k env steps;
# - updates from the first episode on (its deque holds each step at once): the
#   HER buffer takes whole episodes, so updates start in the second episode;
# - its exploration ("a random process N", no details) and buffer size: kept
#   at cfgs/her.yaml's (Gaussian 0.2 + 30 % uniform actions, 1M transitions).
#   hammerlab --config her_report
defaults:
  - her
  - _self_
env:
  max_episode_steps: 200
her:
  strategy: final
  k: 1
gamma: 0.99
batch_size: 128
actor_hidden: [400, 300]
critic_hidden: [200, 300]
actor_layer_norm: true
critic_layer_norm: true
actor_lr: 0.001
critic_lr: 0.001
update_every: step        # one update per env step, each followed by the targets'
polyak: 0.999             # τ = 0.001 (Lillicrap et al. 2016)
clip_return: false
action_l2: 0.0
n_cycles: 10
rollouts_per_cycle: 1     # one 200-step episode per cycle: 2000 env steps per epoch
