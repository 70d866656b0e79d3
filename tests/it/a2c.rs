//! A2C on cart-pole: the softmax, the update (one δ from the critic before
//! its step, the actor's step along it, the critic's toward its target, the
//! `a2c.mask_terminal` switch), the failure reward at the time limit, a short
//! run's files, and its checks.

use crate::common::{bin, tmp};
use candle_core::{Device, Tensor};
use hammerlab::algos::a2c::{softmax, A2cConfig, Agent, Transition};
use hammerlab::config::compose;
use hammerlab::nets::Grad;
use rand::{Rng, SeedableRng};

fn config(overrides: &[&str]) -> A2cConfig {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cfgs");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    compose(&dir, "a2c", &o).unwrap().typed().unwrap()
}

/// V(s) of each row's `obs` (`next`: of its `next_obs`) under the agent's critic now.
fn values(agent: &Agent, rows: &[Transition], next: bool) -> Vec<f64> {
    let x: Vec<f32> = rows.iter().flat_map(|r| if next { r.next_obs } else { r.obs }).collect();
    let x = Tensor::from_vec(x, (rows.len(), 4), &Device::Cpu).unwrap();
    let v: Vec<Vec<f32>> = agent.critic.forward(&x, Grad::Frozen).unwrap().to_vec2().unwrap();
    v.into_iter().map(|r| f64::from(r[0])).collect()
}

/// `n` rows from a fixed generator: states near upright, both actions, rewards
/// of both signs, every third row a termination.
fn rows(n: usize) -> Vec<Transition> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    (0..n)
        .map(|k| {
            let obs: [f32; 4] = std::array::from_fn(|_| rng.gen_range(-0.2..0.2));
            let next_obs: [f32; 4] = std::array::from_fn(|_| rng.gen_range(-0.2..0.2));
            let reward = if k % 4 == 3 { -10.0 } else { rng.gen_range(0.0..2.0) };
            Transition { obs, action: k % 2, reward, next_obs, terminated: k % 3 == 2 }
        })
        .collect()
}

/// The update's metrics are those of one δ = r + γ·keep·V(s′) − V(s) taken
/// from the networks as they were before either step: critic loss mean δ²,
/// td_error mean δ, actor loss −mean(log π(a|s)·δ), `keep` 0 only at
/// terminations and only with `a2c.mask_terminal`. A large critic step makes
/// a δ recomputed after it (or a mask that is ignored, or applied everywhere)
/// miss by far more than the rounding.
#[test]
fn one_td_error_from_the_critic_before_its_step() {
    for mask in [false, true] {
        let cfg = config(&["critic_lr=0.01"]);
        let mut agent = Agent::new(&cfg).unwrap();
        let batch = rows(24);
        let (v, v_next) = (values(&agent, &batch, false), values(&agent, &batch, true));
        let delta: Vec<f64> = batch
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let keep = if mask && r.terminated { 0.0 } else { 1.0 };
                f64::from(r.reward) + cfg.gamma * keep * v_next[k] - v[k]
            })
            .collect();
        let logp: Vec<f64> =
            batch.iter().map(|r| f64::from(agent.probs(&r.obs).unwrap()[r.action]).ln()).collect();
        let n = batch.len() as f64;
        let want_critic = delta.iter().map(|d| d * d).sum::<f64>() / n;
        let want_td = delta.iter().sum::<f64>() / n;
        let want_actor = -delta.iter().zip(&logp).map(|(d, l)| d * l).sum::<f64>() / n;
        let m = agent.update(&batch, cfg.gamma, mask).unwrap();
        let close = |got: f64, want: f64| (got - want).abs() <= 1e-5 * want.abs().max(1.0);
        assert!(close(m.critic_loss, want_critic), "mask {mask}: critic loss {} vs {want_critic}", m.critic_loss);
        assert!(close(m.td_error, want_td), "mask {mask}: td_error {} vs {want_td}", m.td_error);
        assert!(close(m.actor_loss, want_actor), "mask {mask}: actor loss {} vs {want_actor}", m.actor_loss);
        // The critic did move (so the check above could tell a recomputed δ).
        let after = values(&agent, &batch, false);
        assert!(v.iter().zip(&after).any(|(a, b)| (a - b).abs() > 1e-3), "the critic step changed V");
    }
}

/// One state, one action, repeated: a positive δ raises π(a|s), a negative
/// one lowers it, and the critic's V(s) moves toward the target r + γV(s′).
#[test]
fn the_actor_follows_the_sign_of_the_td_error_and_the_critic_its_target() {
    let cfg = config(&[]);
    let (s, s2) = ([0.02f32, -0.1, 0.05, 0.1], [0.03f32, -0.05, 0.05, 0.05]);
    for (reward, up) in [(5.0f32, true), (-5.0, false)] {
        for action in [0, 1] {
            let mut agent = Agent::new(&cfg).unwrap();
            let batch = vec![Transition { obs: s, action, reward, next_obs: s2, terminated: false }; 16];
            let p_before = agent.probs(&s).unwrap()[action];
            let (v, v_next) = (values(&agent, &batch[..1], false)[0], values(&agent, &batch[..1], true)[0]);
            let target = f64::from(reward) + cfg.gamma * v_next;
            assert_eq!((target - v > 0.0), up, "δ has the reward's sign here");
            agent.update(&batch, cfg.gamma, false).unwrap();
            let p_after = agent.probs(&s).unwrap()[action];
            assert_eq!(p_after > p_before, up, "reward {reward}, action {action}: π(a|s) {p_before} -> {p_after}");
            let v_after = values(&agent, &batch[..1], false)[0];
            assert!((target - v_after).abs() < (target - v).abs(), "V(s) {v} -> {v_after}, target {target}");
        }
    }
}

/// The notebook's failure reward replaces the last reward only of an episode
/// that ends before `env.max_steps`: a pole that falls on the last allowed
/// step (both flags set, as Gymnasium's TimeLimit reports it) is a success.
/// From θ = 0.2 rad with θ̇ = 0.5 rad/s every first step ends past 12°.
#[test]
fn a_fall_on_the_last_allowed_step_is_not_a_failure() {
    for (max_steps, reward, failed, success) in [(1, 1.0, "0", "1"), (2, -10.0, "1", "0")] {
        let dir = tmp(&format!("a2c-limit-{max_steps}"));
        let out = bin()
            .args(["--config", "a2c", "episodes=3", "batch_size=1", "buffer_size=10", "test_episodes=1"])
            .arg(format!("env.max_steps={max_steps}"))
            .arg("env.init_state=[0.0,0.0,0.2,0.5]")
            .arg(format!("run_dir={}", dir.display()))
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let train = std::fs::read_to_string(dir.join("train.csv")).unwrap();
        assert_eq!(train.lines().count(), 4);
        for l in train.lines().skip(1) {
            let c: Vec<&str> = l.split(',').collect();
            let (ret, len): (f64, f64) = (c[3].parse().unwrap(), c[4].parse().unwrap());
            assert_eq!((ret, len, c[5]), (reward, 1.0, failed), "max_steps {max_steps}: {l}");
        }
        let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
        assert_eq!(eval.lines().count(), 3, "one greedy and one sampled test episode");
        for l in eval.lines().skip(1) {
            assert_eq!(l.rsplit(',').next(), Some(success), "max_steps {max_steps}: success is lasting max_steps: {l}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn softmax_sums_to_one_clips_and_has_a_gradient() {
    let x = candle_core::Var::from_tensor(&Tensor::new(&[[1.0f32, 2.0], [0.0, -40.0]], &Device::Cpu).unwrap()).unwrap();
    let p = softmax(x.as_tensor()).unwrap();
    let v: Vec<Vec<f32>> = p.to_vec2().unwrap();
    assert!((v[0][0] - 1.0 / (1.0 + 1f32.exp())).abs() < 1e-6);
    assert!((v[0][0] + v[0][1] - 1.0).abs() < 1e-6);
    assert_eq!(v[1][1], 1e-14, "clipped at 1e-14");
    let g = p.narrow(1, 0, 1).unwrap().sum_all().unwrap().backward().unwrap();
    let gx: Vec<Vec<f32>> = g.get(x.as_tensor()).unwrap().to_vec2().unwrap();
    // d p0 / d x0 = p0 (1 − p0), d p0 / d x1 = −p0 p1.
    let (p0, p1) = (v[0][0], v[0][1]);
    assert!((gx[0][0] - p0 * (1.0 - p0)).abs() < 1e-6 && (gx[0][1] + p0 * p1).abs() < 1e-6, "{gx:?}");
}

#[test]
fn a_short_run_writes_its_episodes_and_tests() {
    let dir = tmp("a2c");
    let out = bin()
        .args([
            "--config",
            "a2c",
            "episodes=12",
            "batch_size=50",
            "buffer_size=100",
            "test_episodes=2",
            "save_video=true",
        ])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let train = std::fs::read_to_string(dir.join("train.csv")).unwrap();
    let lines: Vec<&str> = train.lines().collect();
    assert_eq!(lines.len(), 13);
    assert_eq!(
        lines[0],
        "frame,step,episode,episode_reward,episode_length,failed,actor_loss,critic_loss,td_error,total_time"
    );
    for l in &lines[1..] {
        let c: Vec<&str> = l.split(',').collect();
        let (ret, len, failed): (f64, f64, &str) = (c[3].parse().unwrap(), c[4].parse().unwrap(), c[5]);
        // The failure reward replaces the last step's: L − 11 for a failure.
        assert_eq!(ret, if failed == "1" { len - 11.0 } else { len }, "{l}");
    }
    assert!(lines[12].split(',').nth(7).unwrap().parse::<f64>().is_ok(), "updates ran once the buffer held 50 rows");
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    assert_eq!(eval.lines().count(), 1 + 2 * 2, "greedy and sampled, 2 episodes each");
    assert!(dir.join("videos/test_greedy.mp4").metadata().unwrap().len() > 1000);
    // Same seed, same episodes.
    let again = tmp("a2c-again");
    let out = bin()
        .args(["--config", "a2c", "episodes=12", "batch_size=50", "buffer_size=100", "test_episodes=2"])
        .arg(format!("run_dir={}", again.display()))
        .output()
        .unwrap();
    assert!(out.status.success());
    let strip = |t: &str| t.lines().map(|l| l.rsplit_once(',').unwrap().0.to_string()).collect::<Vec<_>>();
    assert_eq!(strip(&train), strip(&std::fs::read_to_string(again.join("train.csv")).unwrap()));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&again);
}

#[test]
fn bad_settings_are_config_errors() {
    for (bad, key) in [
        ("buffer_size=10", "buffer_size"),
        ("actor_lr=-1", "actor_lr"),
        ("env.max_steps=0", "env.max_steps"),
        ("gamma=1.5", "gamma"),
    ] {
        let dir = tmp("bad");
        let out = bin().args(["--config", "a2c", bad]).arg(format!("run_dir={}", dir.display())).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains(key), "{bad}: {err}");
        assert!(!dir.exists());
    }
}

/// `frame` counts env steps (the episodes' lengths added up), and the greedy
/// test episodes, all from the same start state, are one deterministic
/// episode repeated, where the sampled ones differ.
#[test]
fn frames_add_up_and_greedy_tests_are_greedy() {
    let dir = tmp("greedy");
    let out = bin()
        .args([
            "--config",
            "a2c",
            "episodes=12",
            "batch_size=50",
            "buffer_size=100",
            "test_episodes=5",
            "env.init_state=[0.01,-0.02,0.03,-0.04]",
        ])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let train = std::fs::read_to_string(dir.join("train.csv")).unwrap();
    let mut total = 0.0;
    for l in train.lines().skip(1) {
        let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        total += c[4];
        assert_eq!(c[0], total, "frame = steps so far: {l}");
        assert_eq!(c[1], total, "step = frame: {l}");
    }
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let lengths = |policy: &str| -> Vec<String> {
        eval.lines().filter(|l| l.split(',').nth(2) == Some(policy)).map(|l| l.split(',').nth(5).unwrap().to_string()).collect()
    };
    let (greedy, sampled) = (lengths("greedy"), lengths("sampled"));
    assert_eq!(greedy.len(), 5);
    assert!(greedy.iter().all(|l| *l == greedy[0]), "greedy from one start state: one episode, {greedy:?}");
    assert!(sampled.iter().any(|l| *l != sampled[0]), "sampled episodes differ: {sampled:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The run's checkpoint (actor and critic, after training): `hammerlab eval`
/// plays the greedy test episodes again, with the run's own lengths.
#[test]
fn the_checkpoint_replays_the_greedy_tests() {
    let dir = tmp("ckpt");
    let out = bin()
        .args(["--config", "a2c", "episodes=12", "batch_size=50", "buffer_size=100", "test_episodes=3"])
        .arg(format!("run_dir={}", dir.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    let greedy: Vec<String> = eval
        .lines()
        .filter(|l| l.split(',').nth(2) == Some("greedy"))
        .map(|l| l.split(',').nth(5).unwrap().to_string())
        .collect();
    let again = bin().arg("eval").arg(&dir).output().unwrap();
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let re = std::fs::read_to_string(dir.join("reeval_1.csv")).unwrap();
    let lengths: Vec<String> = re.lines().skip(1).map(|l| l.split(',').nth(3).unwrap().to_string()).collect();
    assert_eq!(lengths, greedy, "{re}");
    let _ = std::fs::remove_dir_all(&dir);
}
