//! Networks: init, gradients reach every parameter, EMA, Adam, ensemble updates,
//! target pair, checkpoints.

use candle_core::{DType, Device, Tensor, Var, D};
use hammerlab::algos::ac::{Agent, AgentConfig};

/// The off-policy agent the training loop runs (the CS224R HW2 starter code's hyperparameters).
fn learner(n: usize, hidden: usize, seed: u64, split: bool) -> Agent {
    let cfg = AgentConfig {
        lr: 1e-4,
        hidden_dim: hidden,
        num_critics: n,
        critic_target_tau: 0.005,
        stddev: 0.1,
        stddev_clip: 0.3,
        learner_threads: if split { 2 } else { 1 },
    };
    Agent::new(&cfg, seed).unwrap()
}
use hammerlab::buffers::Batch;
use hammerlab::nets::linear::orthogonal;
use hammerlab::nets::{
    load_checkpoint, save_checkpoint, soft_update, Actor, ActorConfig, Adam, AdamConfig, CriticConfig, CriticEnsemble,
    Grad, Params, ValueNet,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn randn(shape: (usize, usize), seed: u64) -> Tensor {
    hammerlab::nets::dist::standard_normal(&[shape.0, shape.1], &Device::Cpu, &mut rng(seed)).unwrap()
}

fn values(t: &Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1().unwrap()
}

#[test]
fn orthogonal_init_is_orthogonal() {
    for (rows, cols) in [(256, 43), (4, 256), (64, 64)] {
        let w = orthogonal(rows, cols, 1.0, &mut rng(7));
        let w = Tensor::from_vec(w, (rows, cols), &Device::Cpu).unwrap();
        // The smaller Gram matrix is the identity.
        let g = if rows >= cols { w.t().unwrap().matmul(&w).unwrap() } else { w.matmul(&w.t().unwrap()).unwrap() };
        let k = rows.min(cols);
        let eye = Tensor::eye(k, DType::F32, &Device::Cpu).unwrap();
        let err = (g - eye).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
        assert!(err < 1e-4, "{rows}x{cols}: max |WᵀW − I| = {err}");
    }
    // Seeded: the same seed gives the same matrix, another seed another.
    assert_eq!(orthogonal(8, 8, 1.0, &mut rng(1)), orthogonal(8, 8, 1.0, &mut rng(1)));
    assert_ne!(orthogonal(8, 8, 1.0, &mut rng(1)), orthogonal(8, 8, 1.0, &mut rng(2)));
    // Networks start with zero biases.
    let a = Actor::new(&ActorConfig::off_policy(39, 4), &Device::Cpu, &mut rng(0)).unwrap();
    for (name, v) in a.named_vars() {
        if name.ends_with("bias") {
            assert!(values(v.as_tensor()).iter().all(|&x| x == 0.0), "{name} not zero");
        }
    }
}

fn assert_all_grads_nonzero(net: &dyn Params, grads: &candle_core::backprop::GradStore, what: &str) {
    for (name, v) in net.named_vars() {
        let g = grads.get(v.as_tensor()).unwrap_or_else(|| panic!("{what}: {name} has no gradient"));
        let norm = g.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap();
        assert!(norm > 0.0, "{what}: {name} has a zero gradient");
    }
}

#[test]
fn every_parameter_gets_a_gradient() {
    let dev = Device::Cpu;
    let obs = randn((32, 39), 1);
    let act = randn((32, 4), 2).tanh().unwrap();

    let actor = Actor::new(&ActorConfig::off_policy(39, 4), &dev, &mut rng(0)).unwrap();
    let lp = actor.dist(&obs, Some(0.1)).unwrap().log_prob(&act).unwrap();
    assert_all_grads_nonzero(&actor, &lp.mean_all().unwrap().backward().unwrap(), "actor (BC)");
    let a = actor.dist(&obs, Some(0.1)).unwrap().sample(Some(0.3), &mut rng(3)).unwrap();
    assert_all_grads_nonzero(&actor, &a.sqr().unwrap().mean_all().unwrap().backward().unwrap(), "actor (sample)");

    let ppo = Actor::new(&ActorConfig::ppo(39, 4), &dev, &mut rng(0)).unwrap();
    let d = ppo.dist(&obs, None).unwrap();
    let loss = (d.log_prob(&act).unwrap().mean_all().unwrap() + d.entropy().unwrap().mean_all().unwrap()).unwrap();
    assert_all_grads_nonzero(&ppo, &loss.backward().unwrap(), "ppo actor");

    let critic =
        CriticEnsemble::new(&CriticConfig { obs_dim: 39, act_dim: 4, hidden: 256, num_critics: 3 }, &dev, &mut rng(4))
            .unwrap();
    let q = critic.forward(&obs, &act).unwrap();
    assert_eq!(q.dims(), &[3, 32, 1]);
    let loss = q.broadcast_sub(&randn((32, 1), 9).unsqueeze(0).unwrap()).unwrap().sqr().unwrap().mean_all().unwrap();
    assert_all_grads_nonzero(&critic, &loss.backward().unwrap(), "critic ensemble");

    let value = ValueNet::new(39, 64, &dev, &mut rng(5)).unwrap();
    let v = value.forward(&obs, Grad::Track).unwrap();
    let loss = (v - randn((32, 1), 10)).unwrap().sqr().unwrap().mean_all().unwrap();
    assert_all_grads_nonzero(&value, &loss.backward().unwrap(), "value net");

    // Frozen critics pass gradient to the actor only.
    let a = actor.dist(&obs, Some(0.1)).unwrap().sample(Some(0.3), &mut rng(6)).unwrap();
    let q = critic.forward_members(&obs, &a, &[0, 1, 2], Grad::Frozen).unwrap();
    let grads = q.mean_all().unwrap().backward().unwrap();
    assert_all_grads_nonzero(&actor, &grads, "actor through frozen critic");
    assert!(critic.vars().iter().all(|v| grads.get(v.as_tensor()).is_none()), "frozen critic got gradients");
}

#[test]
fn ema_update_math() {
    let dev = Device::Cpu;
    let online = Var::new(&[1.0f32, 2.0, -4.0], &dev).unwrap();
    let target = Var::new(&[0.0f32, 10.0, 4.0], &dev).unwrap();
    soft_update(std::slice::from_ref(&online), std::slice::from_ref(&target), 0.25).unwrap();
    assert_eq!(values(target.as_tensor()), vec![0.25, 8.0, 2.0]);
    assert_eq!(values(online.as_tensor()), vec![1.0, 2.0, -4.0]);
    soft_update(std::slice::from_ref(&online), std::slice::from_ref(&target), 1.0).unwrap();
    assert_eq!(values(target.as_tensor()), vec![1.0, 2.0, -4.0]);
}

#[test]
fn adam_first_steps_match_pytorch() {
    // torch.optim.Adam, lr 0.1: step 1 moves every coordinate by lr·sign(g) (m̂/√v̂ = ±1).
    let dev = Device::Cpu;
    let p = Var::new(&[1.0f32, -2.0, 3.0], &dev).unwrap();
    let mut opt = Adam::new(vec![p.clone()], AdamConfig::new(0.1));
    let loss = (p.as_tensor() * Tensor::new(&[2.0f32, -0.5, 0.0], &dev).unwrap()).unwrap().sum_all().unwrap();
    opt.step(&loss.backward().unwrap()).unwrap();
    let v = values(p.as_tensor());
    assert!((v[0] - 0.9).abs() < 1e-6 && (v[1] + 1.9).abs() < 1e-6 && v[2] == 3.0, "{v:?}");
    // Step 2 with gradient g2 = 1 on a 1-D parameter, lr 1, after g1 = 2:
    // m = .1·(.9·2)+... computed in f64 here.
    let q = Var::new(&[0.0f32], &dev).unwrap();
    let mut opt = Adam::new(vec![q.clone()], AdamConfig::new(1.0));
    for g in [2.0f32, 1.0] {
        let loss = (q.as_tensor() * g as f64).unwrap().sum_all().unwrap();
        opt.step(&loss.backward().unwrap()).unwrap();
    }
    let (m1, v1) = (0.1 * 2.0, 0.001 * 4.0);
    let (m2, v2) = (0.9 * m1 + 0.1 * 1.0, 0.999 * v1 + 0.001 * 1.0);
    let step2 = (m2 / (1.0 - 0.81)) / ((v2 / (1.0 - 0.999f64.powi(2))).sqrt() + 1e-8);
    let want = -1.0 - step2;
    let got = values(q.as_tensor())[0] as f64;
    assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    // A gradient of eps's size (1e-8): the first step is lr·g/(|g| + eps) = lr/2.
    let r = Var::new(&[0.0f32], &dev).unwrap();
    let mut opt = Adam::new(vec![r.clone()], AdamConfig::new(0.1));
    let loss = (r.as_tensor() * Tensor::new(&[1e-8f32], &dev).unwrap()).unwrap().sum_all().unwrap();
    opt.step(&loss.backward().unwrap()).unwrap();
    let got = values(r.as_tensor())[0];
    assert!((got + 0.05).abs() < 1e-4, "a step of lr/2 at |g| = eps: {got}");
}

/// `weight_decay` adds wd·θ to the gradient before the moments
/// (`torch.optim.Adam`'s L2 penalty, not AdamW's decoupled decay): with a zero
/// loss gradient the first step moves θ by lr·sign(wd·θ), toward 0.
#[test]
fn adam_weight_decay_adds_the_l2_penalty_to_the_gradient() {
    let dev = Device::Cpu;
    let p = Var::new(&[1.0f32, -2.0], &dev).unwrap();
    let mut opt = Adam::new(vec![p.clone()], AdamConfig { weight_decay: 0.5, ..AdamConfig::new(0.1) });
    let zero = Tensor::zeros(2, candle_core::DType::F32, &dev).unwrap();
    let loss = (p.as_tensor() * zero).unwrap().sum_all().unwrap();
    opt.step(&loss.backward().unwrap()).unwrap();
    let v = values(p.as_tensor());
    assert!((v[0] - 0.9).abs() < 1e-6 && (v[1] + 1.9).abs() < 1e-6, "{v:?}");
}

/// `step_scaled(grads, s)` is a step on the gradients times s (the clip factor
/// of `clip_grad_norm`): two steps with factors 1 and 0.1 land where plain
/// steps on gradients 1·g and 0.1·g land (one factor alone would not show it:
/// Adam's m̂/√v̂ cancels a constant scale).
#[test]
fn adam_step_scaled_multiplies_the_gradient() {
    let dev = Device::Cpu;
    let (p, q) = (Var::new(&[0.5f32, -1.0], &dev).unwrap(), Var::new(&[0.5f32, -1.0], &dev).unwrap());
    let (mut a, mut b) =
        (Adam::new(vec![p.clone()], AdamConfig::new(0.1)), Adam::new(vec![q.clone()], AdamConfig::new(0.1)));
    let g = Tensor::new(&[2.0f32, -3.0], &dev).unwrap();
    for s in [1.0f64, 0.1] {
        let gp = (p.as_tensor() * &g).unwrap().sum_all().unwrap().backward().unwrap();
        a.step_scaled(&[&gp], s).unwrap();
        let gq = (q.as_tensor() * (&g * s).unwrap()).unwrap().sum_all().unwrap().backward().unwrap();
        b.step(&gq).unwrap();
    }
    let (vp, vq) = (values(p.as_tensor()), values(q.as_tensor()));
    assert!(vp.iter().zip(&vq).all(|(x, y)| (x - y).abs() < 1e-6), "{vp:?} vs {vq:?}");
    assert!(vp.iter().zip([0.5f32, -1.0]).all(|(x, y)| (x - y).abs() > 0.1), "the steps moved θ: {vp:?}");
}

fn batch(seed: u64) -> Batch {
    Batch {
        obs: randn((256, 39), seed),
        act: randn((256, 4), seed + 1).tanh().unwrap(),
        rew: randn((256, 1), seed + 2),
        next_obs: randn((256, 39), seed + 3),
        discount: Tensor::full(0.99f32.powi(3), (256, 1), &Device::Cpu).unwrap(),
    }
}

#[test]
fn one_critic_update_changes_all_critics_and_tracks_targets() {
    for split in [false, true] {
        let mut l = learner(4, 32, 0, split);
        let before: Vec<Vec<f32>> = l.critics.vars().iter().map(|v| values(v.as_tensor())).collect();
        let target_before: Vec<Vec<f32>> = l.targets.vars().iter().map(|v| values(v.as_tensor())).collect();
        assert_eq!(before, target_before, "target starts as a copy");
        l.update_critic(&batch(11)).unwrap();
        for m in 0..4 {
            let changed = l.critics.member_vars(m).iter().any(|v| {
                let i = l.critics.vars().iter().position(|w| w.id() == v.id()).unwrap();
                values(v.as_tensor()) != before[i]
            });
            assert!(changed, "critic {m} did not change (split={split})");
        }
        // EMA: θ̄ = .995 θ̄₀ + .005 θ for every parameter.
        for ((t, o), t0) in l.targets.vars().iter().zip(l.critics.vars()).zip(&target_before) {
            let (t, o) = (values(t.as_tensor()), values(o.as_tensor()));
            for k in 0..t.len() {
                assert!((t[k] - (0.995 * t0[k] + 0.005 * o[k])).abs() < 1e-6);
            }
        }
    }
}

#[test]
fn split_and_single_thread_updates_agree() {
    let (mut a, mut b) = (learner(4, 32, 0, false), learner(4, 32, 0, true));
    for s in 0..3 {
        let (la, lb) = (
            a.update_critic(&batch(20 + s)).unwrap().critic_loss,
            b.update_critic(&batch(20 + s)).unwrap().critic_loss,
        );
        assert!((la - lb).abs() < 1e-4 * la.abs().max(1.0), "{la} vs {lb}");
    }
    for (x, y) in a.critics.vars().iter().zip(b.critics.vars()) {
        let d = (x.as_tensor() - y.as_tensor()).unwrap().abs().unwrap().max_all().unwrap();
        assert!(d.to_scalar::<f32>().unwrap() < 1e-5);
    }
}

#[test]
fn split_actor_update_matches_single_thread() {
    let (mut a, mut b) = (learner(4, 32, 0, false), learner(4, 32, 0, true));
    for s in 0..3 {
        let obs = batch(40 + s).obs;
        let (la, lb) = (a.update_actor(&obs).unwrap(), b.update_actor(&obs).unwrap());
        assert!((la - lb).abs() < 1e-4 * la.abs().max(1.0), "{la} vs {lb}");
    }
    for (x, y) in a.actor.vars().iter().zip(b.actor.vars()) {
        let d = (x.as_tensor() - y.as_tensor()).unwrap().abs().unwrap().max_all().unwrap();
        assert!(d.to_scalar::<f32>().unwrap() < 1e-5);
    }
}

/// The first `rows` rows of every field of `b`.
fn rows_of(b: &Batch, rows: usize) -> Batch {
    let n = |t: &Tensor| t.narrow(0, 0, rows).unwrap();
    Batch { obs: n(&b.obs), act: n(&b.act), rew: n(&b.rew), next_obs: n(&b.next_obs), discount: n(&b.discount) }
}

fn bits(t: &Tensor) -> Vec<u32> {
    values(t).iter().map(|v| v.to_bits()).collect()
}

/// With two learner threads the TD target's a′ ~ π(s′) runs the actor on the
/// two halves of the batch at once: a′, the pair and y are bitwise those of
/// one thread (hidden 256: the real layers' gemm shapes; odd and one-row batches).
#[test]
fn td_target_with_the_actor_rows_split_is_bitwise_the_one_thread_target() {
    let (mut a, mut b) = (learner(3, 256, 5, false), learner(3, 256, 5, true));
    for (s, rows) in [(0, 256), (1, 37), (2, 1), (3, 256)] {
        let bt = rows_of(&batch(60 + s), rows);
        let (ta, tb) = (a.td_target(&bt).unwrap(), b.td_target(&bt).unwrap());
        assert_eq!(bits(&ta.next_act), bits(&tb.next_act), "a' ({rows} rows)");
        assert_eq!(ta.pair, tb.pair);
        assert_eq!(bits(&ta.y), bits(&tb.y), "y ({rows} rows)");
    }
    let obs = randn((256, 39), 9);
    let whole = a.actor.dist_with(&obs, Some(0.1), Grad::Frozen).unwrap();
    let split = a.actor.dist_frozen_split(&obs, Some(0.1)).unwrap();
    assert_eq!(bits(whole.mean()), bits(split.mean()));
    assert!(values(whole.mean()).iter().any(|&v| v != 0.0), "a real forward pass");
}

#[test]
fn target_min_uses_two_distinct_critics() {
    let dev = Device::Cpu;
    let c =
        CriticEnsemble::new(&CriticConfig { obs_dim: 39, act_dim: 4, hidden: 16, num_critics: 5 }, &dev, &mut rng(0))
            .unwrap();
    let (obs, act) = (randn((8, 39), 1), randn((8, 4), 2));
    let all = c.forward_members(&obs, &act, &[0, 1, 2, 3, 4], Grad::Frozen).unwrap();
    let mut r = rng(3);
    let mut seen = std::collections::HashSet::new();
    for _ in 0..200 {
        let (m, [i, j]) = c.min_of_random_pair(&obs, &act, &mut r, false).unwrap();
        assert_ne!(i, j);
        seen.insert((i, j));
        let want = all.get(i).unwrap().minimum(&all.get(j).unwrap()).unwrap();
        assert_eq!(values(&m), values(&want));
    }
    assert_eq!(seen.len(), 20, "every ordered pair of distinct critics is drawn");
    // Two critics: always both.
    let c2 =
        CriticEnsemble::new(&CriticConfig { obs_dim: 39, act_dim: 4, hidden: 16, num_critics: 2 }, &dev, &mut rng(0))
            .unwrap();
    for _ in 0..10 {
        let [i, j] = c2.random_pair(&mut r);
        assert_eq!(i + j, 1);
    }
}

#[test]
fn actor_update_and_bc_step_run() {
    let mut l = learner(2, 32, 0, false);
    let b = batch(30);
    let before = values(l.actor.vars()[0].as_tensor());
    l.update_actor(&b.obs).unwrap();
    l.bc(&b).unwrap();
    assert_ne!(before, values(l.actor.vars()[0].as_tensor()));
    let lp = l.actor.dist(&b.obs, Some(0.1)).unwrap().log_prob(&b.act).unwrap().sum(D::Minus1).unwrap();
    assert_eq!(lp.dims(), &[256]);
}

#[test]
fn checkpoint_round_trip_gives_identical_outputs() {
    let dev = Device::Cpu;
    let dir = std::env::temp_dir().join(format!("hammerlab-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("agent.safetensors");
    let ccfg = CriticConfig { obs_dim: 39, act_dim: 4, hidden: 64, num_critics: 3 };
    let actor = Actor::new(&ActorConfig::ppo(39, 4), &dev, &mut rng(1)).unwrap();
    let critic = CriticEnsemble::new(&ccfg, &dev, &mut rng(2)).unwrap();
    let value = ValueNet::new(39, 64, &dev, &mut rng(3)).unwrap();
    save_checkpoint(&path, &[("actor", &actor), ("critic", &critic), ("value", &value)]).unwrap();
    // Fresh networks from other seeds, then loaded.
    let actor2 = Actor::new(&ActorConfig::ppo(39, 4), &dev, &mut rng(11)).unwrap();
    let critic2 = CriticEnsemble::new(&ccfg, &dev, &mut rng(12)).unwrap();
    let value2 = ValueNet::new(39, 64, &dev, &mut rng(13)).unwrap();
    let (obs, act) = (randn((16, 39), 5), randn((16, 4), 6));
    assert_ne!(values(&critic.forward(&obs, &act).unwrap()), values(&critic2.forward(&obs, &act).unwrap()));
    load_checkpoint(&path, &[("actor", &actor2), ("critic", &critic2), ("value", &value2)]).unwrap();
    let d1 = actor.dist(&obs, None).unwrap();
    let d2 = actor2.dist(&obs, None).unwrap();
    assert_eq!(values(d1.mean()), values(d2.mean()));
    assert_eq!(values(&d1.entropy().unwrap()), values(&d2.entropy().unwrap()));
    assert_eq!(values(&critic.forward(&obs, &act).unwrap()), values(&critic2.forward(&obs, &act).unwrap()));
    assert_eq!(
        values(&value.forward(&obs, Grad::Frozen).unwrap()),
        values(&value2.forward(&obs, Grad::Frozen).unwrap())
    );
    // A mismatched network is refused.
    let wrong = CriticEnsemble::new(&CriticConfig { hidden: 32, ..ccfg }, &dev, &mut rng(2)).unwrap();
    assert!(load_checkpoint(&path, &[("critic", &wrong)]).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn learned_std_bounds_course_clamp_and_soft_sigmoid() {
    use hammerlab::nets::{StdBounds, StdMode};
    let dev = Device::Cpu;
    let heads = [-20.0f32, -3.0, -1.0, 0.0, 0.5, 3.0];
    let head = Var::from_slice(&heads, 6, &dev).unwrap();

    // Course: exp(head).clamp(1e-5, 1); outside the range the clamp passes no gradient.
    let hard = StdBounds::COURSE.apply(head.as_tensor()).unwrap();
    let want: Vec<f32> = heads.iter().map(|h| h.exp().clamp(1e-5, 1.0)).collect();
    for (g, w) in values(&hard).iter().zip(&want) {
        assert!((g - w).abs() <= 1e-6 * w.max(1e-5), "clamp: {g} vs {w}");
    }
    let g = hard.sum_all().unwrap().backward().unwrap();
    let g = values(g.get(head.as_tensor()).unwrap());
    assert_eq!(g[0], 0.0, "below 1e-5 the clamp is flat");
    assert_eq!(g[4], 0.0, "above 1 the clamp is flat");
    assert_eq!(g[5], 0.0, "above 1 the clamp is flat");
    assert!((g[2] - (-1f32).exp()).abs() < 1e-6, "inside, dσ/dh = σ");

    // Soft: exp(ln lo + (ln hi − ln lo)·sigmoid(h)): inside (lo, hi), the geometric
    // mean at h = 0, increasing, and a non-zero gradient at every finite head.
    let soft = StdBounds { min: 0.1, max: 1.0, soft: true, straight_through: false };
    let s = soft.apply(head.as_tensor()).unwrap();
    let sv = values(&s);
    for (h, v) in heads.iter().zip(&sv) {
        let sig = 1.0 / (1.0 + (-(*h as f64)).exp());
        let want = (0.1f64.ln() + (1.0f64.ln() - 0.1f64.ln()) * sig).exp();
        assert!((*v as f64 - want).abs() < 1e-5, "soft σ({h}) = {v}, want {want}");
        assert!(*v >= 0.1 - 1e-6 && *v <= 1.0 + 1e-6);
    }
    assert!((sv[3] - 0.1f32.sqrt()).abs() < 1e-5);
    assert!(sv.windows(2).all(|w| w[0] < w[1]), "soft σ must increase with the head: {sv:?}");
    let g = s.sum_all().unwrap().backward().unwrap();
    let g = values(g.get(head.as_tensor()).unwrap());
    assert!(g[1..].iter().all(|&x| x > 0.0), "soft bound must pass a gradient: {g:?}");
    assert!(g[0].is_finite() && g[0] >= 0.0);

    // Straight-through at the ceiling: the clamp's σ forward, dσ/dh = σ inside
    // and above max (a head that starts above 1 still learns), 0 below min as the course.
    let st = StdBounds::COURSE.with_straight_through(true);
    let t = st.apply(head.as_tensor()).unwrap();
    for (a, b) in values(&t).iter().zip(values(&hard)) {
        assert!((a - b).abs() <= 1e-6 * b, "the same σ as the clamp (up to exp∘ln rounding): {a} vs {b}");
    }
    let g = t.sum_all().unwrap().backward().unwrap();
    let g = values(g.get(head.as_tensor()).unwrap());
    assert_eq!(g[0], 0.0, "below 1e-5 the clamp stays flat: {g:?}");
    for (gi, si) in g.iter().zip(values(&t)).skip(1) {
        assert!((gi - si).abs() < 1e-6 && *gi > 0.0, "dσ/dh = σ: {g:?}");
    }

    // The PPO actor built with a floor never reports σ below it.
    let cfg = ActorConfig {
        std: StdMode::Learned(StdBounds { min: 0.1, max: 1.0, soft: false, straight_through: false }),
        ..ActorConfig::ppo(39, 4)
    };
    let actor = Actor::new(&cfg, &dev, &mut rng(21)).unwrap();
    match actor.dist(&(randn((64, 39), 22) * 30.0).unwrap(), None).unwrap().std() {
        hammerlab::nets::Std::Tensor(t) => assert!(values(t).iter().all(|&v| (0.1 - 1e-6..=1.0).contains(&v))),
        other => panic!("learned σ expected, got {other:?}"),
    }
}

/// Clipping scales a finite gradient to `max_norm` (PyTorch's
/// `clip_grad_norm_`: `max_norm / (norm + 1e-6)`, at most 1) and refuses a
/// NaN or infinite one with an error that names it.
#[test]
fn clip_grad_norm_scales_finite_and_refuses_non_finite_gradients() {
    let v = Var::new(&[1f32, 2.0], &Device::Cpu).unwrap();
    let grads = |g: [f32; 2]| {
        (v.as_tensor() * Tensor::new(&g, &Device::Cpu).unwrap()).unwrap().sum_all().unwrap().backward().unwrap()
    };
    let (norm, scale) = hammerlab::nets::clip_grad_norm(&grads([3.0, 4.0]), &[v.clone()], 1.0).unwrap();
    assert!((norm - 5.0).abs() < 1e-6 && (scale - 1.0 / (5.0 + 1e-6)).abs() < 1e-9, "{norm} {scale}");
    let (norm, scale) = hammerlab::nets::clip_grad_norm(&grads([3.0, 4.0]), &[v.clone()], 10.0).unwrap();
    assert!((norm - 5.0).abs() < 1e-6 && scale == 1.0, "{norm} {scale}");
    assert!((hammerlab::nets::grad_norm(&grads([0.3, 0.4]), &[v.clone()]).unwrap() - 0.5).abs() < 1e-6);
    assert_eq!(hammerlab::nets::clip_grad_norm(&grads([0.3, 0.4]), &[v.clone()], 1.0).unwrap().1, 1.0);
    for bad in [f32::NAN, f32::INFINITY] {
        let err = hammerlab::nets::clip_grad_norm(&grads([bad, 1.0]), &[v.clone()], 1.0).unwrap_err().to_string();
        assert!(err.contains("grad_norm is") && err.contains("diverged"), "{err}");
    }
}
