//! The learning rules themselves, against independent computations: the
//! off-policy TD target (target critics, a min over a random pair, γⁿ from
//! the batch), an actor step that raises Q, and PPO's minibatch loss and the
//! course cadence's summed-gradient step.

use candle_core::{Device, Tensor, D};
use hammerlab::algos::{ac, ppo};
use hammerlab::buffers::rollout::{RolloutBuffer, RolloutStep};
use hammerlab::buffers::{Batch, RolloutBatch};
use hammerlab::config::compose;
use hammerlab::nets::{clip_grad_norm, CriticEnsemble, Grad, Params};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

fn randn(rows: usize, cols: usize, scale: f32, rng: &mut ChaCha8Rng) -> Tensor {
    let v: Vec<f32> = (0..rows * cols).map(|_| rng.gen_range(-1.0f32..1.0) * scale).collect();
    Tensor::from_vec(v, (rows, cols), &Device::Cpu).unwrap()
}

fn vals(t: &Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1().unwrap()
}

fn off_policy_agent(n: usize, lr: f64, threads: usize) -> ac::Agent {
    let cfg = ac::AgentConfig {
        lr,
        hidden_dim: 16,
        num_critics: n,
        critic_target_tau: 0.005,
        stddev: 0.1,
        stddev_clip: 0.3,
        learner_threads: threads,
    };
    ac::Agent::new(&cfg, 3).unwrap()
}

/// A batch whose bootstrap factors are γ³ (full 3-step windows) and γ¹ (a
/// window cut at an episode end), so a target that ignores them is caught.
fn batch(b: usize, rng: &mut ChaCha8Rng) -> Batch {
    let gamma: f32 = 0.99;
    let disc: Vec<f32> = (0..b).map(|k| if k % 2 == 0 { gamma.powi(3) } else { gamma }).collect();
    Batch {
        obs: randn(b, 39, 1.0, rng),
        act: randn(b, 4, 0.9, rng),
        rew: randn(b, 1, 1.0, rng),
        next_obs: randn(b, 39, 1.0, rng),
        discount: Tensor::from_vec(disc, (b, 1), &Device::Cpu).unwrap(),
    }
}

#[test]
fn td_target_is_reward_plus_discounted_min_of_two_target_critics() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut agent = off_policy_agent(4, 1e-2, 1);
    // Move the online critics away from the targets (EMA τ = 0.005), so a
    // target computed from the online critics would differ.
    for _ in 0..20 {
        agent.update_critic(&batch(32, &mut rng)).unwrap();
    }
    let mut pairs = std::collections::BTreeSet::new();
    for _ in 0..40 {
        let b = batch(8, &mut rng);
        let t = agent.td_target(&b).unwrap();
        let [i, j] = t.pair;
        assert_ne!(i, j);
        pairs.insert((i.min(j), i.max(j)));
        // By hand: each target member on (s′, a′), the elementwise min, r + d·min.
        let x = CriticEnsemble::input(&b.next_obs, &t.next_act).unwrap();
        let qi = vals(&agent.targets.forward_member(i, &x, Grad::Frozen).unwrap());
        let qj = vals(&agent.targets.forward_member(j, &x, Grad::Frozen).unwrap());
        let (r, d, y) = (vals(&b.rew), vals(&b.discount), vals(&t.y));
        for k in 0..8 {
            let want = r[k] + d[k] * qi[k].min(qj[k]);
            assert!((y[k] - want).abs() < 1e-5, "row {k}: y {} want {want}", y[k]);
        }
        // The online critics give other values: the test tells them apart.
        let oi = vals(&agent.critics.forward_member(i, &x, Grad::Frozen).unwrap());
        assert!(oi.iter().zip(&qi).any(|(a, b)| (a - b).abs() > 1e-4), "critics still equal their targets");
    }
    assert!(pairs.len() >= 5, "the pair is drawn at random: {pairs:?}");
}

/// The critics' mean Q of the actor's mean action on `obs`.
fn mean_q(agent: &ac::Agent, obs: &Tensor) -> f32 {
    let mean = agent.actor.dist_with(obs, Some(0.1), Grad::Frozen).unwrap().mean().clone();
    let all: Vec<usize> = (0..agent.critics.len()).collect();
    let q = agent.critics.forward_members(obs, &mean, &all, Grad::Frozen).unwrap();
    q.mean_all().unwrap().to_scalar::<f32>().unwrap()
}

#[test]
fn actor_steps_raise_the_critics_mean_q() {
    for threads in [1, 2] {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut agent = off_policy_agent(4, 1e-3, threads);
        let obs = randn(64, 39, 1.0, &mut rng);
        let before = mean_q(&agent, &obs);
        for _ in 0..30 {
            agent.update_actor(&obs).unwrap();
        }
        let after = mean_q(&agent, &obs);
        assert!(after > before + 1e-4, "threads {threads}: mean Q {before} → {after}");
    }
}

fn ppo_config(overrides: &[&str]) -> ppo::OnPolicyConfig {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let cfgs = Path::new(env!("CARGO_MANIFEST_DIR")).join("cfgs");
    compose(&cfgs, "on_policy", &o).unwrap().typed().unwrap()
}

fn rollout_batch(agent: &mut ppo::Agent, b: usize, rng: &mut ChaCha8Rng) -> RolloutBatch {
    let obs = randn(b, 39, 1.0, rng);
    // Actions from the policy itself, with old log-probs nearby, so ratios
    // fall both inside and outside the clip range.
    let dist = agent.actor.dist_with(&obs, None, Grad::Frozen).unwrap();
    let act = dist.sample(None, rng).unwrap();
    let logp = dist.log_prob(&act).unwrap().sum_keepdim(D::Minus1).unwrap();
    let old = (logp + randn(b, 1, 0.3, rng)).unwrap();
    RolloutBatch { obs, act, log_prob: old, adv: randn(b, 1, 1.0, rng), ret: randn(b, 1, 1.0, rng) }
}

/// A fresh agent (Adam not stepped yet) whose actor differs from its
/// frozen reference, as after some PPO updates.
fn ppo_agent(cfg: &ppo::OnPolicyConfig) -> ppo::Agent {
    let mut agent = ppo::Agent::new(&cfg.agent, 4).unwrap();
    agent.freeze_reference().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for (_, v) in agent.actor.named_vars() {
        let (r, c) = match v.dims() {
            [r, c] => (*r, *c),
            [n] => (1, *n),
            d => panic!("parameter of shape {d:?}"),
        };
        let moved = (v.as_tensor() + randn(r, c, 0.05, &mut rng).reshape(v.dims()).unwrap()).unwrap();
        v.set(&moved).unwrap();
    }
    agent
}

#[test]
fn ppo_minibatch_loss_matches_a_plain_computation() {
    let cfg = ppo_config(&[]);
    let a = &cfg.agent;
    let mut agent = ppo_agent(&cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let b = rollout_batch(&mut agent, 48, &mut rng);
    let (loss, m) = agent.minibatch_loss(&b, a).unwrap();
    // The same terms from the networks' outputs, combined here in f64.
    let dist = agent.actor.dist_with(&b.obs, None, Grad::Frozen).unwrap();
    let logp = vals(&dist.log_prob(&b.act).unwrap().sum(D::Minus1).unwrap());
    let refp = vals(
        &agent
            .reference
            .dist_with(&b.obs, None, Grad::Frozen)
            .unwrap()
            .log_prob(&b.act)
            .unwrap()
            .sum(D::Minus1)
            .unwrap(),
    );
    let ent = vals(&dist.entropy().unwrap().sum(D::Minus1).unwrap());
    let v = vals(&agent.value.forward(&b.obs, Grad::Frozen).unwrap());
    let (old, adv, ret) = (vals(&b.log_prob), vals(&b.adv), vals(&b.ret));
    let n = 48.0;
    let (mut pg, mut vl, mut h, mut kl, mut clipped) = (0.0f64, 0.0, 0.0, 0.0, 0);
    for k in 0..48 {
        let r = (logp[k] as f64 - old[k] as f64).exp();
        let rc = r.clamp(1.0 - a.clip_eps, 1.0 + a.clip_eps);
        clipped += usize::from(rc != r);
        pg -= (r * adv[k] as f64).min(rc * adv[k] as f64) / n;
        vl += (v[k] as f64 - ret[k] as f64).powi(2) / n;
        h += ent[k] as f64 / n;
        kl += r * (logp[k] as f64 - refp[k] as f64) / n;
    }
    assert!(clipped > 0 && clipped < 48, "some ratios clipped, some not ({clipped})");
    let want = pg + a.value_coef * vl - a.entropy_coef * h + a.reverse_kl_coef * kl;
    let got = loss.to_scalar::<f32>().unwrap() as f64;
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-4 * (1.0 + y.abs());
    assert!(close(got, want), "loss {got}, by hand {want}");
    assert!(close(m.policy_loss, pg) && close(m.value_loss, vl), "{m:?}");
    assert!(close(m.entropy, h) && close(m.reverse_kl, kl), "{m:?}");
}

/// Adam's first step moves each parameter by −lr·sign(g) (|g| ≫ ε), whatever
/// the gradient's scale: the step reveals which gradient it took.
fn first_step_direction(before: &[Vec<f32>], after: &[Vec<f32>], lr: f64) -> Vec<f32> {
    before
        .iter()
        .zip(after)
        .flat_map(|(b, a)| b.iter().zip(a).map(move |(b, a)| ((a - b) as f64 / lr) as f32))
        .collect()
}

fn param_values(agent: &ppo::Agent) -> Vec<Vec<f32>> {
    agent.params().iter().map(|v| vals(v.as_tensor())).collect()
}

#[test]
fn course_cadence_steps_once_on_the_summed_gradient() {
    let cfg = ppo_config(&["agent.max_grad_norm=0.5"]);
    let mut agent = ppo_agent(&cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let batches: Vec<RolloutBatch> = (0..3).map(|_| rollout_batch(&mut agent, 32, &mut rng)).collect();
    // The gradient of the sum of the minibatch losses, computed here.
    let mut total: Option<Tensor> = None;
    let mut metrics = [0.0f64; 4];
    for b in &batches {
        let (l, m) = agent.minibatch_loss(b, &cfg.agent).unwrap();
        for (s, v) in metrics.iter_mut().zip([m.policy_loss, m.value_loss, m.entropy, m.reverse_kl]) {
            *s += v;
        }
        total = Some(match total {
            None => l,
            Some(t) => (t + l).unwrap(),
        });
    }
    let grads = total.unwrap().backward().unwrap();
    let g: Vec<f32> = agent.params().iter().flat_map(|v| vals(grads.get(v.as_tensor()).unwrap())).collect();
    let norm = g.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
    assert!(norm > 0.5, "the clip must act for this test ({norm})");

    let before = param_values(&agent);
    let mut sums = ppo::Sums::default();
    agent.epoch_step(&batches, &cfg, &mut sums).unwrap();
    let step = first_step_direction(&before, &param_values(&agent), cfg.agent.lr);
    assert_eq!((sums.count, sums.steps), (3, 1), "three minibatches, one optimiser step");
    // Every minibatch is scored before the one step: the sums are those of the losses above.
    let got = [sums.m.policy_loss, sums.m.value_loss, sums.m.entropy, sums.m.reverse_kl];
    for (g, w) in got.iter().zip(metrics) {
        assert!((g - w).abs() <= 1e-6 * (1.0 + w.abs()), "metric sums {got:?}, by hand {metrics:?}");
    }
    // Clipping comes after the sum: the norm logged is the summed gradient's.
    assert!((sums.m.grad_norm - norm).abs() < 1e-3 * norm, "grad_norm {} vs ‖Σg‖ {norm}", sums.m.grad_norm);
    let mut checked = 0;
    for (s, gk) in step.iter().zip(&g) {
        if gk.abs() > 1e-4 {
            assert!((s + gk.signum()).abs() < 0.05, "step {s} for gradient {gk}");
            checked += 1;
        }
    }
    assert!(checked > 1000, "{checked} parameters checked");

    // Standard cadence: one step per minibatch; the norm logged sums each step's.
    let cfg = ppo_config(&["ppo.step_per_minibatch=true"]);
    let (mut agent, mut twin) = (ppo_agent(&cfg), ppo_agent(&cfg));
    let mut want = 0.0;
    for b in &batches {
        let grads = twin.minibatch_loss(b, &cfg.agent).unwrap().0.backward().unwrap();
        want += clip_grad_norm(&grads, twin.params(), cfg.agent.max_grad_norm).unwrap().0;
        twin.epoch_step(std::slice::from_ref(b), &cfg, &mut ppo::Sums::default()).unwrap();
    }
    let mut sums = ppo::Sums::default();
    agent.epoch_step(&batches, &cfg, &mut sums).unwrap();
    assert_eq!((sums.count, sums.steps), (3, 3));
    assert!((sums.m.grad_norm - want).abs() < 1e-4 * want, "grad_norm {} vs Σ‖g_k‖ {want}", sums.m.grad_norm);
}

/// A rollout of `n` steps from the agent's own policy (random observations,
/// rewards and values; one episode end in the middle), GAE done and the
/// advantages normalised, as `update` gets it.
fn rollout(agent: &mut ppo::Agent, n: usize, rng: &mut ChaCha8Rng) -> RolloutBuffer {
    let b = rollout_batch(agent, n, rng);
    let (obs, act, logp) = (vals(&b.obs), vals(&b.act), vals(&b.log_prob));
    let mut roll = RolloutBuffer::new(39, 4, n);
    for k in 0..n {
        roll.push(RolloutStep {
            obs: &obs[k * 39..(k + 1) * 39],
            act: &act[k * 4..(k + 1) * 4],
            log_prob: logp[k],
            rew: rng.gen_range(0.0..1.0),
            value: rng.gen_range(-1.0..1.0),
            next_value: rng.gen_range(-1.0..1.0),
            terminal: false,
            episode_end: k == n / 2,
        })
        .unwrap();
    }
    roll.finish(0.99, 0.95);
    roll.normalize_advantages();
    roll
}

/// `Agent::update` runs `ppo_epochs` epochs of minibatches and returns the
/// means of their metrics, `grad_norm` the mean over its optimiser steps. At
/// the course cadence an epoch scores all its minibatches before its one step
/// on their summed gradient, so an epoch of two half-rollout minibatches
/// scores and steps as an epoch of the whole rollout twice does, whatever the
/// shuffle: the reference here (up to the rounding of the sums).
#[test]
fn ppo_update_returns_the_means_over_its_minibatches_and_steps() {
    for epochs in [1, 2] {
        let cfg = ppo_config(&["rollout_length=64", "batch_size=32", &format!("agent.ppo_epochs={epochs}")]);
        let (mut agent, mut twin) = (ppo_agent(&cfg), ppo_agent(&cfg));
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let roll = rollout(&mut agent, 64, &mut rng);
        let whole = || roll.minibatches(64, &mut ChaCha8Rng::seed_from_u64(0), &Device::Cpu).unwrap().remove(0);
        let mut sums = ppo::Sums::default();
        for _ in 0..epochs {
            twin.epoch_step(&[whole(), whole()], &cfg, &mut sums).unwrap();
        }
        assert_eq!((sums.count, sums.steps), (2 * epochs, epochs));
        let n = sums.count as f64;
        let want = [
            sums.m.policy_loss / n,
            sums.m.value_loss / n,
            sums.m.entropy / n,
            sums.m.reverse_kl / n,
            sums.m.grad_norm / epochs as f64,
        ];

        let before = param_values(&agent);
        let m = agent.update(&roll, &cfg).unwrap();
        assert_ne!(param_values(&agent), before, "the update moves the networks");
        let got = [m.policy_loss, m.value_loss, m.entropy, m.reverse_kl, m.grad_norm];
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g - w).abs() <= 1e-3 * (1.0 + w.abs()),
                "epochs {epochs}: update's {got:?}, the whole rollout's {want:?}"
            );
        }
        assert!(want[4] > 1.0, "a norm whose mean and its remainder differ ({})", want[4]);
    }
}
