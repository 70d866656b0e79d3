//! DDPG + HER: properties of one update (the actor's step raises Q under the
//! critic it was taken against, the critic's lowers its loss, in both the taped
//! and the autograd path), of the target update (exactly 1 − polyak of the
//! way), of the normaliser's input (the relabelled goals), of exploration (the
//! rates of `random_eps` and `noise_eps`) and of evaluation (the deterministic
//! actor), and the per-step update cadence end to end.

use crate::common::{bin, tmp};
use crate::her::{her_cfg, random_batch};
use hammerlab::algos::ddpg_her::{evaluate, explore, store_episode, Agent};
use hammerlab::buffers::her::{Episode, HerBatch, HerBuffer};
use hammerlab::envs::fetch::{compute_reward, FetchEnv, ACT_DIM};
use hammerlab::nets::mlp::Mlp;
use hammerlab::nets::normalizer::Normalizer;
use hammerlab::nets::Grad;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn flat(t: &candle_core::Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1::<f32>().unwrap()
}

/// mean Q(o, g, π(o, g)) of `critic` and `actor` on the batch's (normalised) inputs.
fn q_of_pi(agent: &Agent, critic: &Mlp, actor: &Mlp, b: &HerBatch) -> f64 {
    let x = agent.inputs(&b.obs, &b.goal).unwrap();
    let pi = Agent::pi(actor, &x, Grad::Frozen).unwrap();
    let q = flat(&Agent::q(critic, &x, &pi, Grad::Frozen).unwrap());
    q.iter().map(|&v| f64::from(v)).sum::<f64>() / q.len() as f64
}

/// mean π² of `actor` on the batch.
fn pi_sq(agent: &Agent, actor: &Mlp, b: &HerBatch) -> f64 {
    let x = agent.inputs(&b.obs, &b.goal).unwrap();
    let pi = flat(&Agent::pi(actor, &x, Grad::Frozen).unwrap());
    pi.iter().map(|&v| f64::from(v * v)).sum::<f64>() / pi.len() as f64
}

/// mean (Q(o, g, u) − y)² of `critic` for the targets `y` of the agent's (unchanged) target nets.
fn critic_loss(agent: &Agent, critic: &Mlp, b: &HerBatch) -> f64 {
    let n = b.reward.len();
    let x = agent.inputs(&b.obs, &b.goal).unwrap();
    let x2 = agent.inputs(&b.next_obs, &b.goal).unwrap();
    let dev = candle_core::Device::Cpu;
    let u = candle_core::Tensor::from_slice(&b.act, (n, ACT_DIM), &dev).unwrap();
    let r = candle_core::Tensor::from_slice(&b.reward, (n, 1), &dev).unwrap();
    let y = flat(&agent.td_target(&x2, &r).unwrap().0);
    let q = flat(&Agent::q(critic, &x, &u, Grad::Frozen).unwrap());
    q.iter().zip(&y).map(|(&q, &y)| f64::from(q - y).powi(2)).sum::<f64>() / n as f64
}

/// On a fixed batch, one update (small learning rates) raises mean Q(o, g, π)
/// under the critic as it was before the update (action_l2 = 0), lowers the
/// actor's loss −Q + action_l2·π² with action_l2 = 1, and lowers the critic's
/// loss against the same targets; both update paths.
#[test]
fn one_update_climbs_q_and_descends_the_critic_loss() {
    for autograd in [false, true] {
        for l2 in ["0.0", "1.0"] {
            let cfg = her_cfg(&["actor_lr=0.0001", "critic_lr=0.0001", &format!("action_l2={l2}")]);
            let mut agent = Agent::new(&cfg).unwrap();
            if autograd {
                agent.set_backward(hammerlab::nets::Backward::Graph);
            }
            let mut rng = ChaCha8Rng::seed_from_u64(21);
            let b = random_batch(256, cfg.obs_dim(), &mut rng);
            agent.update_normalizers(&b);
            let (critic0, actor0) = (agent.critic.deep_clone().unwrap(), agent.actor.deep_clone().unwrap());
            let (q0, p0, c0) =
                (q_of_pi(&agent, &critic0, &actor0, &b), pi_sq(&agent, &actor0, &b), critic_loss(&agent, &critic0, &b));
            let info = agent.update(&b).unwrap();
            let what = format!("autograd {autograd}, action_l2 {l2}");
            let l2: f64 = l2.parse().unwrap();
            let (q1, p1) = (q_of_pi(&agent, &critic0, &agent.actor, &b), pi_sq(&agent, &agent.actor, &b));
            if l2 == 0.0 {
                assert!(q1 > q0 + 1e-6, "{what}: the actor step moved mean Q(o, g, π) from {q0} to {q1}");
            }
            let (before, after) = (-q0 + l2 * p0, -q1 + l2 * p1);
            assert!(after < before, "{what}: the actor step moved its loss from {before} to {after}");
            let c1 = critic_loss(&agent, &agent.critic, &b);
            assert!(c1 < c0 * (1.0 - 1e-4), "{what}: the critic step moved its loss from {c0} to {c1}");
            // The reported losses are the pre-update ones.
            assert!(
                (info.actor_loss - (-q0 + l2 * p0)).abs() < 1e-5,
                "{what}: {} vs {}",
                info.actor_loss,
                -q0 + l2 * p0
            );
            assert!((info.critic_loss - c0).abs() < 1e-5 * c0.max(1.0), "{what}: {} vs {c0}", info.critic_loss);
        }
    }
}

fn params(m: &Mlp) -> Vec<f32> {
    m.vars().iter().flat_map(|v| flat(v.as_tensor())).collect()
}

/// θ̄′ − θ̄ = (1 − polyak)(θ − θ̄) element-wise, to f32 rounding.
#[test]
fn a_target_update_moves_one_minus_polyak_of_the_way() {
    for polyak in ["0.95", "0.6"] {
        let cfg = her_cfg(&[&format!("polyak={polyak}")]);
        let p: f64 = polyak.parse().unwrap();
        let mut agent = Agent::new(&cfg).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..3 {
            let b = random_batch(64, cfg.obs_dim(), &mut rng);
            agent.update_normalizers(&b);
            agent.update(&b).unwrap();
        }
        let pairs = [
            (params(&agent.actor), params(&agent.actor_target)),
            (params(&agent.critic), params(&agent.critic_target)),
        ];
        agent.update_targets().unwrap();
        let after = [params(&agent.actor_target), params(&agent.critic_target)];
        let mut moved = 0;
        for ((online, target), new) in pairs.iter().zip(&after) {
            for ((&o, &t), &n) in online.iter().zip(target).zip(new) {
                let (o, t, n) = (f64::from(o), f64::from(t), f64::from(n));
                let want = (1.0 - p) * (o - t);
                let tol = 4.0 * f64::from(f32::EPSILON) * (o.abs() + t.abs()) + 1e-30;
                assert!((n - t - want).abs() <= tol, "polyak {p}: target {t}, online {o}: moved {} not {want}", n - t);
                moved += usize::from(o != t);
            }
        }
        assert!(moved > 1000, "polyak {p}: only {moved} parameters differed from their targets");
    }
}

/// An episode (T = the env's horizon) whose desired goals sit far from its achieved goals.
fn far_goal_episode(t: usize, obs_dim: usize, rng: &mut ChaCha8Rng) -> Episode {
    use rand::Rng;
    let mut e = Episode::default();
    for s in 0..=t {
        e.obs.extend((0..obs_dim).map(|_| rng.gen_range(-1.0f32..1.0)));
        e.ag.extend([1.0 + 0.01 * s as f32, 0.5, 0.4]);
        if s < t {
            e.g.extend([5.0, -3.0 + 0.1 * s as f32, 2.0]);
            e.u.extend((0..ACT_DIM).map(|_| rng.gen_range(-1.0f32..1.0)));
        }
    }
    e
}

fn stats(dim: usize, x: &[f32]) -> Normalizer {
    let mut n = Normalizer::new(dim, 0.01, 5.0);
    n.update(x);
    n.recompute();
    n
}

/// The normalisers see the HER sampler's batch of the new episode: the goal
/// statistics are those of the relabelled goals, not of the stored desired ones.
#[test]
fn the_normaliser_sees_the_relabelled_goals() {
    let cfg = her_cfg(&[]);
    let t = cfg.env.max_episode_steps;
    let mut agent = Agent::new(&cfg).unwrap();
    let mut buffer = HerBuffer::new(cfg.obs_dim(), ACT_DIM, t, cfg.buffer_size);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let ep = far_goal_episode(t, cfg.obs_dim(), &mut rng);
    let reward = |ag: &[f32], g: &[f32]| compute_reward(ag, g, 0.05);
    let mut sample_rng = ChaCha8Rng::seed_from_u64(13);
    let mut replay = sample_rng.clone();
    store_episode(&mut agent, &mut buffer, &ep, &cfg.her, &mut sample_rng, reward);
    // The same draws on the same buffer: the batch the normalisers were given.
    let b = buffer.sample(t, &cfg.her, buffer.newest(), &mut replay, reward);
    let relabelled = b.source.iter().filter(|s| s.is_some()).count();
    assert!(relabelled > t / 2 && relabelled < t, "{relabelled} of {t} relabelled (future, k = 4)");
    let (g, o) = (stats(3, &b.goal), stats(cfg.obs_dim(), &b.obs));
    assert_eq!((&agent.g_norm.mean, &agent.g_norm.std), (&g.mean, &g.std), "goal statistics");
    assert_eq!((&agent.o_norm.mean, &agent.o_norm.std), (&o.mean, &o.std), "observation statistics");
    assert_eq!(agent.g_norm.count, t as f64);
    // The stored desired goals alone would give other statistics (x = 5 everywhere).
    let desired = stats(3, &ep.g);
    assert!((desired.mean[0] - agent.g_norm.mean[0]).abs() > 1.0, "{:?} vs {:?}", desired.mean, agent.g_norm.mean);
}

/// With π = 0.3, −0.3, 0, 0: the share of uniform actions (the draws beyond
/// ±0.9, 4.5 σ of the noise, are uniform ones: 1 − 0.9⁴ of those) is
/// random_eps, the mean is (1 − random_eps)·π, and the spread of the rest is
/// noise_eps (max_u = 1).
#[test]
fn exploration_draws_random_and_noisy_actions_at_their_rates() {
    let cfg = her_cfg(&[]);
    let (re, ne) = (cfg.random_eps, cfg.noise_eps);
    assert_eq!((re, ne), (0.3, 0.2), "cfgs/her.yaml's rates");
    let pi = [0.0f32; ACT_DIM];
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let n = 100_000;
    let draws: Vec<[f32; ACT_DIM]> = (0..n).map(|_| explore(pi, re, ne, &mut rng)).collect();
    let far = draws.iter().filter(|a| a.iter().any(|v| v.abs() > 0.9)).count() as f64 / n as f64;
    let random_share = far / (1.0 - 0.9f64.powi(4));
    assert!((random_share - re).abs() < 0.02, "uniform share {random_share}, random_eps {re}");
    // E a² = random_eps/3 + (1 − random_eps)·σ² per dimension.
    let m2 = draws.iter().flatten().map(|&v| f64::from(v).powi(2)).sum::<f64>() / (n * ACT_DIM) as f64;
    let sigma = ((m2 - re / 3.0) / (1.0 - re)).sqrt();
    assert!((sigma - ne).abs() < 0.015, "noise σ {sigma}, noise_eps {ne}");
    // Noise around π, not instead of it.
    let pi = [0.3f32, -0.3, 0.0, 0.0];
    let draws: Vec<[f32; ACT_DIM]> = (0..n).map(|_| explore(pi, re, ne, &mut rng)).collect();
    for (d, &p) in pi.iter().enumerate() {
        let mean = draws.iter().map(|a| f64::from(a[d])).sum::<f64>() / n as f64;
        let want = (1.0 - re) * f64::from(p);
        assert!((mean - want).abs() < 0.01, "dimension {d}: mean {mean}, (1 − random_eps)·π = {want}");
    }
    // No exploration: π itself.
    assert_eq!(explore(pi, 0.0, 0.0, &mut rng), pi);
}

/// What `evaluate` reports for episodes of the deterministic actor, stepped by hand.
fn by_hand(agent: &Agent, env: &mut FetchEnv, n: usize, noise: Option<&mut ChaCha8Rng>) -> [f64; 4] {
    let mut noise = noise;
    let (mut succ, mut any, mut ret, mut dist) = (0.0, 0.0, 0.0, 0.0);
    for _ in 0..n {
        let mut obs = env.reset().unwrap();
        let mut hit = false;
        loop {
            let mut u = agent.act(&obs).unwrap();
            if let Some(rng) = noise.as_deref_mut() {
                u = explore(u, 0.3, 0.2, rng);
            }
            let s = env.step(&u).unwrap();
            ret += f64::from(s.reward);
            hit |= s.success;
            obs = s.obs;
            if s.truncated {
                succ += f64::from(u8::from(s.success));
                any += f64::from(u8::from(hit));
                dist += f64::from(hammerlab::envs::fetch::goal_distance(&obs.achieved_goal, &obs.desired_goal));
                break;
            }
        }
    }
    let nf = n as f64;
    [succ / nf, any / nf, ret / nf, dist / nf]
}

/// Evaluation episodes take π(o, g) exactly: `evaluate` gives bit for bit what
/// stepping the env with `Agent::act` gives, and with exploration's noise the
/// same episodes end elsewhere.
#[test]
fn evaluation_uses_the_deterministic_actor() {
    let cfg = her_cfg(&["seed=3"]);
    let mut agent = Agent::new(&cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let b = random_batch(256, cfg.obs_dim(), &mut rng);
    agent.update_normalizers(&b);
    let mut env = FetchEnv::new(&cfg.env, 77).unwrap();
    let out = evaluate(&agent, &mut env, 3, None).unwrap();
    let got = [out.success, out.any_success, out.reward, out.final_distance].map(f64::to_bits);
    let want = by_hand(&agent, &mut FetchEnv::new(&cfg.env, 77).unwrap(), 3, None).map(f64::to_bits);
    assert_eq!(got, want, "evaluate vs Agent::act by hand");
    let noisy = by_hand(&agent, &mut FetchEnv::new(&cfg.env, 77).unwrap(), 3, Some(&mut rng));
    assert_ne!(noisy[3].to_bits(), want[3], "exploring episodes end where the deterministic ones do");
    // The same with goals that count as reached further away, so that some
    // episodes succeed at the end and some only on the way: the success
    // rates then have something to count.
    let (mut mixed, mut on_the_way) = (false, false);
    for threshold in ["0.15", "0.2"] {
        let cfg = her_cfg(&["seed=3", &format!("env.distance_threshold={threshold}")]);
        let mut env = FetchEnv::new(&cfg.env, 77).unwrap();
        let out = evaluate(&agent, &mut env, 8, None).unwrap();
        let got = [out.success, out.any_success, out.reward, out.final_distance];
        let want = by_hand(&agent, &mut FetchEnv::new(&cfg.env, 77).unwrap(), 8, None);
        assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "threshold {threshold}: {got:?} vs {want:?}");
        mixed |= got[0] > 0.0 && got[0] < 1.0;
        on_the_way |= got[1] > got[0];
    }
    assert!(
        mixed && on_the_way,
        "no threshold gave a mix of successes ({mixed}) or one on the way only ({on_the_way})"
    );
    // A filmed evaluation films its first episode only: the reset and each step.
    let mut frames = 0;
    let mut film = |_: &mut FetchEnv| -> anyhow::Result<()> {
        frames += 1;
        Ok(())
    };
    evaluate(&agent, &mut FetchEnv::new(&cfg.env, 77).unwrap(), 3, Some(&mut film)).unwrap();
    assert_eq!(frames, 1 + cfg.env.max_episode_steps, "frames of a filmed evaluation");
}

/// `update_every: step`: one update per env step once the buffer holds more
/// than `batch_size` transitions (the first episode is in the buffer only when
/// it ends), none after the cycles.
#[test]
fn per_step_updates_count_one_per_env_step() {
    let dir = tmp("per_step");
    let out = bin()
        .args(["--config", "her", "n_epochs=2", "n_cycles=2", "rollouts_per_cycle=1", "batch_size=32"])
        .args(["update_every=step", "actor_hidden=[16]", "critic_hidden=[16]", "num_eval_episodes=1", "seed=2"])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let learner = std::fs::read_to_string(dir.join("learner.csv")).unwrap();
    let updates: Vec<u64> = learner.lines().skip(1).map(|l| l.split(',').nth(3).unwrap().parse().unwrap()).collect();
    // 2 episodes of 50 steps per epoch; the first episode learns nothing.
    assert_eq!(updates, vec![50, 100], "{learner}");
    let _ = std::fs::remove_dir_all(&dir);
    let bad = bin().args(["--config", "her", "update_every=episode"]).output().unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(err.contains("update_every"), "{err}");
}

/// With `update_every: step` and with `cycle`, the target networks follow
/// the online ones: `polyak=1` (targets frozen, what a missing target update
/// would give) and `polyak=0` (a copy after each target update) must give
/// other targets, so other `target_mean`s in learner.csv.
#[test]
fn the_targets_move_in_both_update_modes() {
    for mode in ["step", "cycle"] {
        let target_means = |polyak: &str| -> Vec<String> {
            let dir = tmp(&format!("targets-{mode}-{polyak}"));
            let out = bin()
                .args(["--config", "her", "n_epochs=2", "n_cycles=2", "rollouts_per_cycle=1", "batch_size=32"])
                .args(["actor_hidden=[16]", "critic_hidden=[16]", "num_eval_episodes=1", "seed=2"])
                .arg(format!("update_every={mode}"))
                .arg(format!("polyak={polyak}"))
                .arg(format!("run_dir={}", dir.display()))
                .output()
                .unwrap();
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            let learner = std::fs::read_to_string(dir.join("learner.csv")).unwrap();
            let header: Vec<&str> = learner.lines().next().unwrap().split(',').collect();
            let col = header.iter().position(|h| *h == "target_mean").expect("target_mean column");
            let _ = std::fs::remove_dir_all(&dir);
            learner.lines().skip(1).map(|l| l.split(',').nth(col).unwrap().to_string()).collect()
        };
        let (frozen, copied) = (target_means("1"), target_means("0"));
        assert_eq!(frozen.len(), 2);
        assert_ne!(frozen.last(), copied.last(), "{mode}: the targets never moved ({frozen:?} vs {copied:?})");
    }
}
