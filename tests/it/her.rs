//! DDPG + HER: relabelling (strategies, indices, rewards, proportions), the
//! running normaliser, the clipped target, the agent's checkpoint, and a short
//! run of the job end to end.

use crate::common::{bin, tmp};
use hammerlab::algos::ddpg_her::{Agent, HerJobConfig};
use hammerlab::buffers::her::{Episode, HerBuffer, HerConfig, HerStrategy};
use hammerlab::config;
use hammerlab::envs::fetch::compute_reward;
use hammerlab::nets::normalizer::Normalizer;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const T: usize = 10;

/// An episode whose achieved goal at step s is (ep, s, 0) and desired goal (ep, 100 + s, 0):
/// every goal in a batch says where it came from.
fn episode(ep: usize, obs_dim: usize) -> Episode {
    let mut e = Episode::default();
    for s in 0..=T {
        e.obs.extend((0..obs_dim).map(|i| (1000 * ep + 10 * s + i) as f32));
        e.ag.extend([ep as f32, s as f32, 0.0]);
        if s < T {
            e.g.extend([ep as f32, 100.0 + s as f32, 0.0]);
            e.u.extend([s as f32, 0.0, 0.0, 0.0]);
        }
    }
    e
}

fn buffer(episodes: usize) -> HerBuffer {
    let mut b = HerBuffer::new(2, 4, T, 1000);
    for ep in 0..episodes {
        b.store(&episode(ep, 2));
    }
    b
}

/// Reward 0 exactly when the goal equals the achieved goal (threshold 0.5 on unit-spaced points).
fn reward(ag: &[f32], g: &[f32]) -> f32 {
    compute_reward(ag, g, 0.5)
}

#[test]
fn future_relabels_with_a_later_step_of_the_same_episode() {
    let b = buffer(5);
    let her = HerConfig { strategy: HerStrategy::Future, k: 4 };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let n = 20_000;
    let s = b.sample(n, &her, None, &mut rng, reward);
    let mut relabelled = 0;
    let mut offsets = vec![0usize; T + 1];
    // by_t[t][src]: how often step t was relabelled with the achieved goal of step src.
    let mut by_t = vec![vec![0usize; T + 1]; T];
    for i in 0..n {
        let (ep, t) = (s.episode[i], s.t[i]);
        // The transition itself is step t of episode ep.
        assert_eq!(s.obs[2 * i], (1000 * ep + 10 * t) as f32);
        assert_eq!(s.next_obs[2 * i], (1000 * ep + 10 * (t + 1)) as f32);
        assert_eq!(s.act[4 * i], t as f32);
        let goal = &s.goal[3 * i..3 * i + 3];
        assert_eq!(goal[0], ep as f32, "goal from another episode");
        match s.source[i] {
            Some(src) => {
                relabelled += 1;
                assert!(src > t && src <= T, "future step {src} for t = {t}");
                assert_eq!(goal[1], src as f32);
                offsets[src - t] += 1;
                by_t[t][src] += 1;
                // The reward is recomputed: 0 exactly when the goal is the next achieved goal.
                assert_eq!(s.reward[i], if src == t + 1 { 0.0 } else { -1.0 });
            }
            None => {
                assert_eq!(goal[1], 100.0 + t as f32, "an original goal");
                assert_eq!(s.reward[i], -1.0);
            }
        }
    }
    let p = relabelled as f64 / n as f64;
    assert!((p - 0.8).abs() < 0.015, "relabelled share {p}, k/(k+1) = 0.8");
    // Offsets 1..T all occur; 1 most often (every t can reach t + 1, only t = 0 reaches T).
    assert!(offsets[1..].iter().all(|&c| c > 0), "{offsets:?}");
    assert!(offsets[1] > offsets[T] * 5, "{offsets:?}");
    // For each t the future step is uniform over t + 1..=T (baselines'
    // t + 1 + ⌊U·(T − t)⌋): each of the T − t steps gets its share.
    for (t, counts) in by_t.iter().enumerate() {
        let total: usize = counts.iter().sum();
        for (src, &c) in counts.iter().enumerate().skip(t + 1) {
            let share = c as f64 / total as f64;
            let want = 1.0 / (T - t) as f64;
            assert!((share - want).abs() < 0.05, "t = {t}: step {src} drawn {share:.3} of the time, uniform {want:.3}");
        }
    }
}

#[test]
fn final_episode_and_none_strategies() {
    let b = buffer(3);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let fin = b.sample(3000, &HerConfig { strategy: HerStrategy::Final, k: 1 }, None, &mut rng, reward);
    let mut n_rel = 0;
    for (i, src) in fin.source.iter().enumerate() {
        if let Some(src) = src {
            assert_eq!(*src, T);
            assert_eq!(fin.goal[3 * i + 1], T as f32);
            n_rel += 1;
        }
    }
    let p = n_rel as f64 / 3000.0;
    assert!((p - 0.5).abs() < 0.04, "k = 1: half relabelled, got {p}");
    let ep = b.sample(5000, &HerConfig { strategy: HerStrategy::Episode, k: 4 }, None, &mut rng, reward);
    let earlier = ep.source.iter().zip(&ep.t).filter(|(s, t)| matches!(s, Some(s) if *s <= **t)).count();
    assert!(earlier > 500, "episode strategy also draws steps at or before t ({earlier})");
    let none = b.sample(2000, &HerConfig { strategy: HerStrategy::None, k: 4 }, None, &mut rng, reward);
    assert!(none.source.iter().all(Option::is_none));
    assert!(none.reward.iter().all(|&r| r == -1.0));
}

#[test]
fn sampling_one_episode_and_the_ring_overwrite() {
    let mut b = HerBuffer::new(2, 4, T, 3 * T); // room for 3 episodes
    for ep in 0..5 {
        b.store(&episode(ep, 2));
    }
    assert_eq!((b.len(), b.transitions()), (3, 3 * T));
    let newest = b.newest().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let s = b.sample(200, &HerConfig { strategy: HerStrategy::Future, k: 4 }, Some(newest), &mut rng, reward);
    assert!(s.goal.chunks(3).all(|g| g[0] == 4.0), "only the newest episode (4)");
    let all = b.sample(3000, &HerConfig { strategy: HerStrategy::None, k: 4 }, None, &mut rng, reward);
    let mut seen: Vec<f32> = all.goal.chunks(3).map(|g| g[0]).collect();
    seen.sort_by(f32::total_cmp);
    seen.dedup();
    assert_eq!(seen, vec![2.0, 3.0, 4.0], "episodes 0 and 1 were overwritten");
}

#[test]
fn the_normaliser_keeps_running_statistics() {
    let mut n = Normalizer::new(2, 0.01, 5.0);
    n.update(&[1.0, 10.0, 3.0, 10.0]);
    n.update(&[5.0, 10.0]);
    n.recompute();
    assert_eq!(n.count, 3.0);
    assert!((n.mean[0] - 3.0).abs() < 1e-12 && (n.mean[1] - 10.0).abs() < 1e-12);
    // Population std of (1, 3, 5) = √(8/3); a constant column gets eps.
    assert!((n.std[0] - (8.0f64 / 3.0).sqrt()).abs() < 1e-9, "{}", n.std[0]);
    assert!((n.std[1] - 0.01).abs() < 1e-12, "{}", n.std[1]);
    let mut x = [3.0 + (8.0f32 / 3.0).sqrt(), 10.0, 1000.0, 9.0];
    n.normalize(&mut x);
    assert!((x[0] - 1.0).abs() < 1e-5, "{x:?}");
    assert_eq!(x[1], 0.0);
    assert_eq!(x[2], 5.0, "clipped at +5");
    assert_eq!(x[3], -5.0, "(9 − 10)/0.01 = −100, clipped at −5");
}

pub(crate) fn her_cfg(overrides: &[&str]) -> HerJobConfig {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let composed = config::compose(&config::cfgs_dir(), "her", &o).unwrap();
    composed.typed().unwrap()
}

#[test]
fn targets_are_clipped_to_the_return_range() {
    let cfg = her_cfg(&["gamma=0.5"]);
    let agent = Agent::new(&cfg).unwrap();
    let n = 4;
    let x2 = agent.inputs(&vec![0.1f32; n * cfg.obs_dim()], &vec![0.0f32; n * 3]).unwrap();
    // Rewards far outside [−1/(1 − γ), 0] = [−2, 0] are clipped; one inside is not (Q ≈ 0 at init).
    let r = candle_core::Tensor::from_slice(&[5.0f32, -100.0, -1.0, 0.0], (n, 1), &candle_core::Device::Cpu).unwrap();
    let (y, share) = agent.td_target(&x2, &r).unwrap();
    let y = y.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert_eq!(y[0], 0.0);
    assert_eq!(y[1], -2.0);
    assert!((y[2] + 1.0).abs() < 0.5, "{y:?}");
    assert!(share >= 0.5, "{share}");
    let unclipped = Agent::new(&her_cfg(&["gamma=0.5", "clip_return=false"])).unwrap();
    let (y, share) = unclipped.td_target(&x2, &r).unwrap();
    assert_eq!(share, 0.0);
    assert!(y.flatten_all().unwrap().to_vec1::<f32>().unwrap()[1] < -90.0);
}

#[test]
fn a_short_run_writes_its_csvs_and_its_checkpoint_evaluates() {
    let dir = tmp("short");
    let out = bin()
        .args(["--config", "her", "n_epochs=2", "n_cycles=2", "batches_per_cycle=5", "batch_size=32"])
        .args(["actor_hidden=[16,16]", "critic_hidden=[16,16]", "num_eval_episodes=2", "seed=4", "save_video=true"])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    assert_eq!(eval.lines().count(), 3, "{eval}");
    let train = std::fs::read_to_string(dir.join("train.csv")).unwrap();
    assert_eq!(train.lines().count(), 1 + 2 * 2 * 2, "2 epochs × 2 cycles × 2 episodes");
    // Each row at its episode's end: frame = step = 50 per episode, the episode count, the epoch.
    for (k, row) in train.lines().skip(1).enumerate() {
        let f: Vec<&str> = row.split(',').collect();
        let (step, episode, epoch) = (50 * (k + 1), k + 1, k / 4);
        assert_eq!(f[..4], [step.to_string(), step.to_string(), episode.to_string(), epoch.to_string()], "{row}");
    }
    let learner = std::fs::read_to_string(dir.join("learner.csv")).unwrap();
    assert!(learner.lines().nth(1).unwrap().starts_with("200,200,1,10,"), "{learner}");
    for epoch in [1, 2] {
        let mp4 = dir.join(format!("videos/epoch_{epoch}.mp4"));
        let len = std::fs::metadata(&mp4).map(|m| m.len()).unwrap_or(0);
        assert!(len > 10_000, "{}: {len} bytes", mp4.display());
    }
    let e = bin().args(["eval", dir.to_str().unwrap()]).output().unwrap();
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    // An override that reshapes the networks: one line naming it and the trained value, exit 2.
    let e = bin().args(["eval", dir.to_str().unwrap(), "critic_hidden=[8]"]).output().unwrap();
    let err = String::from_utf8_lossy(&e.stderr);
    assert_eq!(e.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("critic_hidden: the checkpoint was trained with critic_hidden=[16, 16]"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_her_settings_are_one_line_errors() {
    for (arg, key) in [
        ("her.strategy=later", "her.strategy"),
        ("her.k=0", "her.k"),
        ("gamma=1.0", "gamma"),
        ("actor_hidden=[]", "actor_hidden"),
        ("env.distance_threshold=0", "env.distance_threshold"),
        ("buffer_size=10", "buffer_size"),
    ] {
        let dir = tmp("bad");
        let out = bin().args(["--config", "her", arg]).arg(format!("run_dir={}", dir.display())).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{arg}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{arg}: {err}");
        assert!(err.contains(key), "{arg}: {err}");
        assert!(!dir.exists(), "{arg}: a run dir was made");
    }
}

#[test]
fn one_or_two_learner_threads_give_the_same_run() {
    let run = |threads: &str| {
        let dir = tmp(&format!("threads{threads}"));
        let out = bin()
            .args(["--config", "her", "n_epochs=2", "n_cycles=2", "batches_per_cycle=6", "batch_size=64"])
            .args(["actor_hidden=[32,32]", "critic_hidden=[32,32]", "num_eval_episodes=3", "seed=6"])
            .arg(format!("learner_threads={threads}"))
            .arg(format!("run_dir={}", dir.display()))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        // Everything but the wall-clock columns.
        let keep = |f: &str, drop: &[&str]| {
            let text = std::fs::read_to_string(dir.join(f)).unwrap();
            let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
            text.lines()
                .map(|l| {
                    l.split(',')
                        .zip(&header)
                        .filter(|(_, h)| !drop.contains(h))
                        .map(|(v, _)| v.to_string())
                        .collect::<Vec<_>>()
                        .join(",")
                })
                .collect::<Vec<_>>()
        };
        let r = (
            keep("eval.csv", &["total_time", "eval_time"]),
            keep("learner.csv", &["env_steps_per_s", "updates_per_s"]),
            keep("train.csv", &["total_time"]),
        );
        let _ = std::fs::remove_dir_all(&dir);
        r
    };
    let (one, two) = (run("1"), run("2"));
    assert_eq!(one.1.len(), 3);
    assert_eq!(one, two);
}

/// A random HER minibatch of `n` rows for `obs_dim` observations.
pub(crate) fn random_batch(n: usize, obs_dim: usize, rng: &mut ChaCha8Rng) -> hammerlab::buffers::her::HerBatch {
    use rand::Rng;
    let mut v = |len: usize, scale: f32| -> Vec<f32> { (0..len).map(|_| rng.gen_range(-scale..scale)).collect() };
    let (obs, next_obs, goal, act) = (v(n * obs_dim, 2.0), v(n * obs_dim, 2.0), v(n * 3, 1.0), v(n * 4, 1.0));
    let reward = v(n, 1.0).iter().map(|&r| if r < 0.0 { -1.0 } else { 0.0 }).collect();
    hammerlab::buffers::her::HerBatch {
        obs,
        next_obs,
        goal,
        act,
        reward,
        t: vec![0; n],
        source: vec![None; n],
        episode: vec![0; n],
    }
}

fn bits_of(nets: &[&hammerlab::nets::mlp::Mlp]) -> Vec<u32> {
    nets.iter()
        .flat_map(|m| m.vars())
        .flat_map(|v| v.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap())
        .map(f32::to_bits)
        .collect()
}

#[test]
fn taped_critic_passes_are_bitwise_the_autograd_update() {
    for (threads, extra, n) in
        [(1, "critic_layer_norm=false", 256), (2, "critic_layer_norm=false", 37), (2, "critic_layer_norm=true", 64)]
    {
        let cfg = her_cfg(&[&format!("learner_threads={threads}"), extra]);
        let (mut taped, mut graph) = (Agent::new(&cfg).unwrap(), Agent::new(&cfg).unwrap());
        graph.set_backward(hammerlab::nets::Backward::Graph);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let before = bits_of(&[&taped.actor, &taped.critic]);
        for step in 0..4 {
            let b = random_batch(n, cfg.obs_dim(), &mut rng);
            taped.update_normalizers(&b);
            graph.update_normalizers(&b);
            let (i, j) = (taped.update(&b).unwrap(), graph.update(&b).unwrap());
            let f = |u: &hammerlab::algos::ddpg_her::UpdateInfo| {
                [u.critic_loss, u.actor_loss, u.q_mean, u.target_mean, u.clipped].map(f64::to_bits)
            };
            assert_eq!(f(&i), f(&j), "{threads} threads, {extra}, batch {n}, update {step}: losses");
            let (a, c) = (bits_of(&[&taped.actor, &taped.critic]), bits_of(&[&graph.actor, &graph.critic]));
            assert!(a == c, "{threads} threads, {extra}, batch {n}, update {step}: parameters differ");
            taped.update_targets().unwrap();
            graph.update_targets().unwrap();
        }
        let after = bits_of(&[&taped.actor, &taped.critic]);
        let moved = before.iter().zip(&after).filter(|(x, y)| x != y).count();
        assert!(moved > after.len() / 2, "the updates moved only {moved} of {} parameters", after.len());
        assert_eq!(
            bits_of(&[&taped.actor_target, &taped.critic_target]),
            bits_of(&[&graph.actor_target, &graph.critic_target])
        );
    }
}

/// y = r + γ·Q̄(o′, g, π̄(o′, g)) row by row (unclipped): the target critic at
/// the target actor's action, added to the reward, not subtracted.
#[test]
fn the_target_is_the_reward_plus_the_discounted_target_q() {
    use hammerlab::nets::Grad;
    let cfg = her_cfg(&["gamma=0.5", "clip_return=false"]);
    let agent = Agent::new(&cfg).unwrap();
    let n = 5;
    let obs: Vec<f32> = (0..n * cfg.obs_dim()).map(|i| ((i % 7) as f32 - 3.0) * 0.4).collect();
    let goals: Vec<f32> = (0..n * 3).map(|i| ((i % 5) as f32 - 2.0) * 0.3).collect();
    let x2 = agent.inputs(&obs, &goals).unwrap();
    let r =
        candle_core::Tensor::from_slice(&[-1.0f32, 0.0, -1.0, 0.0, -1.0], (n, 1), &candle_core::Device::Cpu).unwrap();
    let a2 = Agent::pi(&agent.actor_target, &x2, Grad::Frozen).unwrap();
    let q2 = Agent::q(&agent.critic_target, &x2, &a2, Grad::Frozen)
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1::<f32>()
        .unwrap();
    assert!(q2.iter().any(|q| q.abs() > 1e-3), "the check needs a target Q away from 0: {q2:?}");
    let (y, _) = agent.td_target(&x2, &r).unwrap();
    let y = y.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let r = r.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    for i in 0..n {
        assert!((y[i] - (r[i] + 0.5 * q2[i])).abs() < 1e-6, "row {i}: y {} vs r + γQ̄ {}", y[i], r[i] + 0.5 * q2[i]);
    }
}
