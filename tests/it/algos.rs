//! The learning algorithms' own pieces and end-to-end smoke runs of the jobs
//! (tiny step counts; the learning results live in results/).

use crate::common::{bin, tmp};

use candle_core::{Device, Tensor, D};
use hammerlab::algos::{ac, ppo};
use hammerlab::buffers::replay::Batch;
use hammerlab::harness::logs::{EvalRow, TrainRow};
use hammerlab::logging::Row;
use hammerlab::nets::{Grad, Params};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::process::Command;

fn randn(rows: usize, cols: usize, rng: &mut ChaCha8Rng) -> Tensor {
    let v: Vec<f32> = (0..rows * cols).map(|_| rng.gen_range(-1.0f32..1.0)).collect();
    Tensor::from_vec(v, (rows, cols), &Device::Cpu).unwrap()
}

fn batch(b: usize, seed: u64) -> Batch {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Batch {
        obs: randn(b, 39, &mut rng),
        act: randn(b, 4, &mut rng),
        rew: randn(b, 1, &mut rng),
        next_obs: randn(b, 39, &mut rng),
        discount: Tensor::full(0.99f32.powi(3), (b, 1), &Device::Cpu).unwrap(),
    }
}

fn ac_cfg(n: usize) -> ac::AgentConfig {
    ac::AgentConfig {
        lr: 1e-4,
        hidden_dim: 32,
        num_critics: n,
        critic_target_tau: 0.005,
        stddev: 0.1,
        stddev_clip: 0.3,
        learner_threads: 1,
    }
}

fn flat(net: &dyn Params) -> Vec<f32> {
    net.vars().iter().flat_map(|v| v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap()).collect()
}

#[test]
fn critic_update_uses_two_distinct_targets_and_moves_every_critic() {
    let mut agent = ac::Agent::new(&ac_cfg(5), 3).unwrap();
    let before: Vec<Vec<f32>> = (0..5)
        .map(|i| {
            agent
                .critics
                .member_vars(i)
                .iter()
                .flat_map(|v| v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap())
                .collect()
        })
        .collect();
    let targets_before = flat(&agent.targets);
    let mut pairs = std::collections::HashSet::new();
    for k in 0..40 {
        let m = agent.update_critic(&batch(16, k)).unwrap();
        assert_ne!(m.pair.0, m.pair.1, "the min is over two distinct critics");
        assert!(m.pair.0 < 5 && m.pair.1 < 5);
        pairs.insert((m.pair.0.min(m.pair.1), m.pair.0.max(m.pair.1)));
        assert!(m.critic_loss.is_finite());
    }
    assert!(pairs.len() > 3, "pairs are drawn at random: {pairs:?}");
    for (i, b) in before.iter().enumerate() {
        let after: Vec<f32> = agent
            .critics
            .member_vars(i)
            .iter()
            .flat_map(|v| v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap())
            .collect();
        assert_ne!(b, &after, "critic {i} did not change");
    }
    // Targets move, but slowly (EMA τ = 0.005).
    let online = flat(&agent.critics);
    let targets = flat(&agent.targets);
    assert_ne!(targets, targets_before);
    let d_online: f32 = online.iter().zip(&targets_before).map(|(a, b)| (a - b).abs()).sum();
    let d_target: f32 = targets.iter().zip(&targets_before).map(|(a, b)| (a - b).abs()).sum();
    assert!(d_target < 0.5 * d_online, "targets {d_target} vs online {d_online}");
}

#[test]
fn critic_metrics_are_the_sums_and_means_they_name_on_one_or_two_threads() {
    // critic_loss = Σ_i mean_b (Q_i(s, a) − y)² and critic_q_mean = mean_i mean_b Q_i(s, a),
    // both of the critics before the step; y from an agent in the same state
    // (its td_target draws what the update's draws).
    use hammerlab::nets::CriticEnsemble;
    let n = 5;
    for threads in [1, 2] {
        let cfg = ac::AgentConfig { learner_threads: threads, ..ac_cfg(n) };
        let (mut probe, mut agent) = (ac::Agent::new(&cfg, 8).unwrap(), ac::Agent::new(&cfg, 8).unwrap());
        let b = batch(16, 21);
        let y = probe.td_target(&b).unwrap().y;
        let x = CriticEnsemble::input(&b.obs, &b.act).unwrap();
        let (mut loss, mut q_mean) = (0.0f64, 0.0f64);
        for i in 0..n {
            let q = probe.critics.forward_member(i, &x, Grad::Frozen).unwrap();
            q_mean += q.mean_all().unwrap().to_scalar::<f32>().unwrap() as f64 / n as f64;
            loss += (&q - &y).unwrap().sqr().unwrap().mean_all().unwrap().to_scalar::<f32>().unwrap() as f64;
        }
        let m = agent.update_critic(&b).unwrap();
        assert!(
            (m.critic_loss - loss).abs() < 1e-5 * loss.abs().max(1.0),
            "threads {threads}: {} vs {loss}",
            m.critic_loss
        );
        assert!((m.critic_q_mean - q_mean).abs() < 1e-6, "threads {threads}: {} vs {q_mean}", m.critic_q_mean);
    }
}

#[test]
fn actor_update_leaves_critics_alone_and_bc_lowers_its_loss() {
    let mut agent = ac::Agent::new(&ac_cfg(2), 4).unwrap();
    let critics = flat(&agent.critics);
    let actor = flat(&agent.actor);
    agent.update_actor(&batch(32, 1).obs).unwrap();
    assert_eq!(flat(&agent.critics), critics, "policy step only");
    assert_ne!(flat(&agent.actor), actor);
    let b = batch(64, 2);
    let first = agent.bc(&b).unwrap();
    let mut last = first;
    for _ in 0..50 {
        last = agent.bc(&b).unwrap();
    }
    assert!(last < first, "bc loss {first} → {last}");
}

#[test]
fn reverse_kl_is_zero_at_the_reference_and_positive_after_a_change() {
    let cfg = ppo::AgentConfig {
        lr: 1e-2,
        hidden_dim: 16,
        clip_eps: 0.1,
        ppo_epochs: 1,
        value_coef: 0.5,
        entropy_coef: 0.0,
        reverse_kl_coef: 0.01,
        gae_lambda: 0.95,
        gamma: 0.99,
        max_grad_norm: 1.0,
        min_std: 1e-5,
        max_std: 1.0,
        soft_std_bounds: false,
        kl_estimator: ppo::KlEstimator::Sampled,
        std_straight_through: false,
    };
    let mut agent = ppo::Agent::new(&cfg, 5).unwrap();
    agent.freeze_reference().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let obs = randn(2048, 39, &mut rng);
    // Actions from the reference (the old policy here), with their log-probs.
    let ref_dist = agent.reference.dist_with(&obs, None, Grad::Frozen).unwrap();
    let act = ref_dist.sample(None, &mut rng).unwrap();
    let old = ref_dist.log_prob(&act).unwrap().sum_keepdim(D::Minus1).unwrap();
    let kl_now = |agent: &ppo::Agent| -> f32 {
        let logp = agent
            .actor
            .dist_with(&obs, None, Grad::Frozen)
            .unwrap()
            .log_prob(&act)
            .unwrap()
            .sum_keepdim(D::Minus1)
            .unwrap();
        let ratio = (&logp - &old).unwrap().exp().unwrap();
        ppo::reverse_kl(&ratio, &logp, &old).unwrap().to_scalar::<f32>().unwrap()
    };
    assert_eq!(kl_now(&agent), 0.0);
    // Move the actor: BC towards other actions.
    let target = randn(2048, 4, &mut rng).affine(0.5, 0.3).unwrap();
    for _ in 0..30 {
        agent.bc(&obs, &target).unwrap();
    }
    let kl = kl_now(&agent);
    assert!(kl > 1e-3, "reverse KL after a change: {kl}");
}

#[test]
fn fill_stops_gae_at_each_envs_stream_end_and_masks_terminals_by_the_time_limit_switch() {
    // Two envs' segments: env 0 ends an episode on its 2nd step and starts another,
    // env 1 runs on. GAE must stop at the episode end and at each stream's end (env
    // 0's last step must not reach into env 1's first), and a `done` cuts the
    // bootstrap only when time limits are not bootstrapped.
    use hammerlab::buffers::rollout::RolloutBuffer;
    use hammerlab::envs::hammer::{ACT, OBS};
    let row = |r: f32, done: bool| ([r; OBS], [0.5; ACT], -1.0f32, r, done);
    let segments = [
        ppo::Segment { rows: vec![row(1.0, false), row(2.0, true), row(3.0, false)], next_obs: vec![] },
        ppo::Segment { rows: vec![row(-1.0, false), row(0.5, false)], next_obs: vec![] },
    ];
    let v = [0.5f32, 0.25, -0.5, 0.1, 0.2];
    let nv = [0.75f32, 4.0, 1.5, 0.3, 2.0];
    let (g, l) = (0.9f32, 0.8f32);
    for bootstrap_time_limit in [false, true] {
        let mut roll = RolloutBuffer::new(OBS, ACT, 5);
        ppo::fill(&mut roll, &segments, &v, &nv, bootstrap_time_limit).unwrap();
        let adv = roll.finish(g, l).to_vec();
        // env 0: row 2 ends the stream (bootstraps from V(s′), no recursion);
        // row 1 ends the episode (V(s′) only when time limits bootstrap).
        let a2 = 3.0 + g * 1.5 + 0.5;
        let a1 = 2.0 + if bootstrap_time_limit { g * 4.0 } else { 0.0 } - 0.25;
        let a0 = 1.0 + g * 0.75 - 0.5 + g * l * a1;
        // env 1: its own recursion from its last step.
        let b1 = 0.5 + g * 2.0 - 0.2;
        let b0 = -1.0 + g * 0.3 - 0.1 + g * l * b1;
        let want = [a0, a1, a2, b0, b1];
        for (k, (got, want)) in adv.iter().zip(want).enumerate() {
            assert!((got - want).abs() < 1e-5, "bootstrap_time_limit={bootstrap_time_limit}, row {k}: {got} vs {want}");
        }
        assert_eq!(roll.rewards(), &[1.0, 2.0, 3.0, -1.0, 0.5]);
    }
}

// ---- end-to-end smoke runs of the binary ----

fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(String::from).collect()).collect();
    for r in &rows {
        assert_eq!(r.len(), header.len(), "{}: ragged row {r:?}", path.display());
        for c in r {
            assert!(c.is_empty() || c.parse::<f64>().is_ok(), "{}: non-numeric {c}", path.display());
        }
    }
    (header, rows)
}

#[test]
fn off_policy_smoke_run_then_eval() {
    let dir = tmp("ac");
    let out = bin()
        .args([
            "--config",
            "off_policy",
            "num_train_frames=200",
            "eval_every_frames=100",
            "num_eval_episodes=2",
            "pretrain_steps=5",
            "warmup=100",
            "batch_size=32",
            "agent.hidden_dim=32",
            "log_every_frames=50",
            "agent.num_critics=3",
            "utd=2",
            "bc_freq=1",
        ])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (h, rows) = csv(&dir.join("eval.csv"));
    assert_eq!(h, EvalRow::COLUMNS);
    assert_eq!(rows.len(), 3, "evals at frames 0, 100, 200");
    let (h, rows) = csv(&dir.join("train.csv"));
    assert_eq!(h, TrainRow::COLUMNS);
    assert_eq!(rows.len(), 2, "two 100-frame episodes");
    let (h, rows) = csv(&dir.join("learner.csv"));
    assert_eq!(h, ac::LearnerRow::COLUMNS);
    assert_eq!(rows.len(), 4);
    // A row every log_every_frames, at that frame (agent steps: frames / action_repeat 2).
    let at: Vec<(&str, &str)> = rows.iter().map(|r| (r[0].as_str(), r[1].as_str())).collect();
    assert_eq!(at, [("50", "25"), ("100", "50"), ("150", "75"), ("200", "100")]);
    assert!(rows[3][5].parse::<f64>().is_ok(), "actor updates after warmup");
    assert!(rows[0][5].is_empty(), "no actor update before warmup");
    // bc_freq 1: a BC step beside every actor update (the rows after frame 100,
    // the warmup), none before.
    let has = |name: &str| -> Vec<bool> {
        let c = h.iter().position(|c| c == name).unwrap();
        rows.iter().map(|r| r[c].parse::<f64>().is_ok_and(f64::is_finite)).collect()
    };
    assert_eq!(has("actor_loss"), [false, false, true, true], "actor_loss per row");
    assert_eq!(has("bc_loss"), has("actor_loss"), "bc_loss per row");
    assert!(dir.join("checkpoint.safetensors").is_file());
    let out = bin().args(["eval", dir.to_str().unwrap(), "num_eval_episodes=2"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("2 episodes, success"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn on_policy_smoke_run_then_eval() {
    let dir = tmp("ppo");
    let out = bin()
        .args([
            "--config",
            "on_policy",
            "num_train_frames=400",
            "rollout_length=100",
            "eval_every_frames=200",
            "num_eval_episodes=2",
            "pretrain_steps=5",
            "batch_size=32",
            "agent.min_std=0.2",
            "agent.max_std=0.5",
        ])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (h, rows) = csv(&dir.join("ppo.csv"));
    assert_eq!(h, ppo::PpoRow::COLUMNS);
    assert_eq!(rows.len(), 2);
    let (_, rows) = csv(&dir.join("eval.csv"));
    assert_eq!(rows.len(), 3);
    assert!(String::from_utf8_lossy(&out.stdout).contains("BC-only policy (frame 0)"));
    let out = bin().args(["eval", dir.to_str().unwrap(), "num_eval_episodes=2"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // σ per dimension of both actors, median and min, within the run's own
    // bounds [0.2, 0.5] (eval rebuilds the actor from the run's config; with the
    // defaults [0.1, 1] an untrained head's σ ≈ 1 would fall outside).
    let stdout = String::from_utf8_lossy(&out.stdout);
    for who in ["policy", "reference"] {
        let line = stdout.lines().find(|l| l.starts_with(&format!("{who} σ"))).unwrap_or_else(|| panic!("{stdout}"));
        for d in [": x ", ", y ", ", z ", ", grip "] {
            let rest = &line[line.find(d).unwrap() + d.len()..];
            let median: f64 = rest.split_whitespace().next().unwrap().parse().unwrap();
            let min: f64 = rest.split("(min ").nth(1).unwrap().split(')').next().unwrap().parse().unwrap();
            assert!(min <= median && (0.2..=0.5).contains(&min) && (0.2..=0.5).contains(&median), "{line}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_diverging_loss_stops_with_one_line_and_valid_rows() {
    let dir = tmp("nan");
    let out = bin()
        .args([
            "--config",
            "off_policy",
            "num_train_frames=2000",
            "eval_every_frames=100000",
            "num_eval_episodes=1",
            "pretrain_steps=3",
            "agent.lr=1e30",
            "batch_size=16",
            "agent.hidden_dim=16",
            "warmup=0",
        ])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("loss") && (err.contains("NaN") || err.contains("inf")), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    csv(&dir.join("train.csv"));
    csv(&dir.join("eval.csv"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn missing_demos_is_a_clear_error() {
    let dir = tmp("nodemos");
    let out = bin()
        .args(["--config", "off_policy", "demos=/nonexistent/demos", "num_train_frames=10"])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    // Refused by the pre-run check: a config error, before any run directory exists.
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("/nonexistent/demos"), "{err}");
    assert!(!dir.exists(), "no run directory for a refused run");
}

#[test]
fn taped_critic_and_actor_updates_are_bitwise_the_autograd_ones() {
    // 3 critics at hidden 64 (uneven halves on two threads) with batches of 40,
    // 17 and 1 on the same tapes (1/40 and 1/17 are inexact in f32, so the loss
    // gradients' rounding is exercised); and the default shape: 2 critics
    // (one per thread), hidden 256, batch 256.
    let cases = [(3, 64, 1, [40, 17, 40, 1]), (3, 64, 2, [40, 17, 40, 1]), (2, 256, 2, [256; 4])];
    for (n, hidden, threads, batches) in cases {
        let cfg = ac::AgentConfig { hidden_dim: hidden, learner_threads: threads, ..ac_cfg(n) };
        let mut taped = ac::Agent::new(&cfg, 21).unwrap();
        let mut graph = ac::Agent::new(&cfg, 21).unwrap();
        graph.set_backward(hammerlab::nets::Backward::Graph);
        for (k, &bsz) in batches.iter().enumerate() {
            let b = batch(bsz, 200 + k as u64);
            let (m1, m2) = (taped.update_critic(&b).unwrap(), graph.update_critic(&b).unwrap());
            assert_eq!(m1.pair, m2.pair);
            assert_eq!(m1.critic_loss.to_bits(), m2.critic_loss.to_bits(), "loss at update {k}");
            assert_eq!(m1.critic_q_mean.to_bits(), m2.critic_q_mean.to_bits());
            let (l1, l2) = (taped.update_actor(&b.obs).unwrap(), graph.update_actor(&b.obs).unwrap());
            assert_eq!(l1.to_bits(), l2.to_bits(), "actor loss at update {k}: {l1} vs {l2}");
        }
        let fresh = ac::Agent::new(&cfg, 21).unwrap();
        for (what, a, b, before) in [
            ("critics", flat(&taped.critics), flat(&graph.critics), flat(&fresh.critics)),
            ("targets", flat(&taped.targets), flat(&graph.targets), flat(&fresh.targets)),
            ("actor", flat(&taped.actor), flat(&graph.actor), flat(&fresh.actor)),
        ] {
            let differ = a.iter().zip(&b).filter(|(x, y)| x.to_bits() != y.to_bits()).count();
            assert_eq!(differ, 0, "{what}: {differ} of {} parameters differ (N={n}, {threads} threads)", a.len());
            assert_ne!(a, before, "{what}: the updates moved them");
        }
    }
}

#[test]
fn two_learner_threads_match_one() {
    let mut one = ac::Agent::new(&ac_cfg(4), 11).unwrap();
    let mut two = ac::Agent::new(&ac::AgentConfig { learner_threads: 2, ..ac_cfg(4) }, 11).unwrap();
    for k in 0..5 {
        let b = batch(32, 100 + k);
        let m1 = one.update_critic(&b).unwrap();
        let m2 = two.update_critic(&b).unwrap();
        assert_eq!(m1.pair, m2.pair);
        assert!((m1.critic_loss - m2.critic_loss).abs() < 1e-5 * m1.critic_loss.abs().max(1.0));
        let l1 = one.update_actor(&b.obs).unwrap();
        let l2 = two.update_actor(&b.obs).unwrap();
        assert!((l1 - l2).abs() < 1e-5 * l1.abs().max(1.0), "{l1} vs {l2}");
    }
    for (a, b) in [
        (flat(&one.actor), flat(&two.actor)),
        (flat(&one.critics), flat(&two.critics)),
        (flat(&one.targets), flat(&two.targets)),
    ] {
        let d = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
        assert!(d < 1e-5, "parameters differ by {d}");
    }
}

#[test]
fn ctrl_c_stops_with_130_and_valid_rows() {
    let dir = tmp("sigint");
    let mut child = bin()
        .args([
            "--config",
            "off_policy",
            "num_eval_episodes=1",
            "pretrain_steps=2",
            "batch_size=16",
            "agent.hidden_dim=16",
            "eval_every_frames=100000",
        ])
        .arg(format!("run_dir={}", dir.display()))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until training has written a few episodes, then interrupt.
    let t0 = std::time::Instant::now();
    while csv_rows(&dir.join("train.csv")) < 3 {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
            panic!("the run ended ({status}) before 3 training rows:\n{err}");
        }
        assert!(t0.elapsed().as_secs() < 120, "no training rows after 120 s");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let status = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("interrupted"), "{err}");
    let (_, rows) = csv(&dir.join("train.csv"));
    assert!(rows.len() >= 3);
    csv(&dir.join("eval.csv"));
    csv(&dir.join("learner.csv"));
    assert!(!dir.join("done").exists(), "an interrupted run is not marked done");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn csv_rows(path: &Path) -> usize {
    std::fs::read_to_string(path).map(|t| t.lines().count().saturating_sub(1)).unwrap_or(0)
}

#[test]
fn ppo_evaluates_where_its_start_note_says() {
    use hammerlab::algos::ppo::eval_frames;
    // The defaults: rollouts of 4096 agent steps × action_repeat 2 against eval_every_frames 20000.
    assert_eq!(eval_frames(8192, 20000, 1_000_000, 4), vec![0, 24576, 49152, 73728]);
    // A short run: its eval.csv frames are those, and its log says so.
    let dir = crate::common::tmp("ppo-evals");
    let out = crate::common::bin()
        .args(["--config", "on_policy", "seed=2", "num_train_frames=1200", "rollout_length=70", "batch_size=32"])
        .args(["pretrain_steps=5", "eval_every_frames=200", "num_eval_episodes=1", "agent.hidden_dim=16"])
        .args(["agent.ppo_epochs=1", "eval_workers=1", &format!("run_dir={}", dir.display())])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let want = eval_frames(140, 200, 1200, 100);
    assert_eq!(want, vec![0, 280, 560, 840, 1120, 1200]);
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let got: Vec<u64> = eval.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    assert_eq!(got, want);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("not a multiple of a rollout (140 frames)") && stdout.contains("frames 0, 280, 560, 840, …"),
        "{stdout}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ppo_with_the_analytic_kl_logs_the_closed_form() {
    // The course's σ floor, where the sampled estimate is largest: the analytic
    // KL is logged instead, finite, ≥ 0, and 0 at the first minibatch of the
    // first update (the policy still is its reference).
    let dir = crate::common::tmp("ppo-analytic-kl");
    let out = crate::common::bin()
        .args(["--config", "on_policy", "seed=2", "num_train_frames=560", "rollout_length=70", "batch_size=70"])
        .args(["pretrain_steps=50", "eval_every_frames=560", "num_eval_episodes=1", "agent.hidden_dim=16"])
        .args(["agent.ppo_epochs=1", "eval_workers=1", "agent.min_std=0.00001", "agent.kl_estimator=analytic"])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(dir.join("ppo.csv")).unwrap();
    let mut lines = text.lines();
    let col = lines.next().unwrap().split(',').position(|c| c == "reverse_kl").unwrap();
    let kl: Vec<f64> = lines.map(|l| l.split(',').nth(col).unwrap().parse().unwrap()).collect();
    assert_eq!(kl.len(), 4);
    assert!(kl[0].abs() < 1e-6, "{kl:?}");
    assert!(kl.iter().all(|v| v.is_finite() && *v >= -1e-6), "{kl:?}");
    assert!(std::fs::read_to_string(dir.join("config.yaml")).unwrap().contains("kl_estimator: analytic"));
    let _ = std::fs::remove_dir_all(&dir);
}
