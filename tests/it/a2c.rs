//! A2C on cart-pole: the softmax, a short run's files, and its checks.

use crate::common::{bin, tmp};
use candle_core::{Device, Tensor};
use hammerlab::algos::a2c::softmax;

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
