//! Cart-pole against Gymnasium (`envs/classic_control/cartpole.py`): single
//! steps from the committed fixture (tests/fixtures/cartpole_gymnasium.csv,
//! written by make_cartpole.py), the all-right test vector from
//! (0.01, −0.02, 0.03, −0.04) that falls at step 10, resets, the time limit
//! as Gymnasium's `TimeLimit` sets it; `hammerlab trace` on it.

use crate::common::bin;
use hammerlab::envs::cartpole::{dynamics, is_terminal, CartPole, CartPoleConfig};
use std::io::Write;
use std::process::Stdio;

fn v0() -> CartPoleConfig {
    CartPoleConfig { max_steps: 200, init_state: None }
}

#[test]
fn single_steps_equal_gymnasium() {
    let text = include_str!("../fixtures/cartpole_gymnasium.csv");
    let mut rows = 0;
    let mut terminations = 0;
    for line in text.lines().filter(|l| !l.starts_with('#') && !l.starts_with('x')) {
        let v: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        let before = [v[0], v[1], v[2], v[3]];
        let after = dynamics(before, v[4] as usize);
        for k in 0..4 {
            assert!((after[k] - v[5 + k]).abs() <= 1e-12, "row {rows}: component {k}: {} vs {}", after[k], v[5 + k]);
        }
        assert_eq!(is_terminal(&after), v[10] == 1.0, "row {rows}: termination");
        terminations += usize::from(v[10] == 1.0);
        rows += 1;
    }
    assert!(rows > 400 && terminations > 10, "{rows} rows, {terminations} terminations");
}

#[test]
fn the_spec_vector_terminates_at_step_10() {
    let cfg = CartPoleConfig { max_steps: 200, init_state: Some([0.01, -0.02, 0.03, -0.04]) };
    let mut env = CartPole::new(&cfg, 0);
    env.reset();
    let mut ret = 0.0;
    loop {
        let out = env.step(1).unwrap();
        ret += out.reward;
        if out.terminated || out.truncated {
            assert!(out.terminated && !out.truncated);
            break;
        }
    }
    assert_eq!((env.t(), ret), (10, 10.0));
    let want = [0.1815256667741792, 1.933450125212804, -0.24074363726846137, -3.084539482855368];
    for (got, want) in env.state().iter().zip(want) {
        assert!((got - want).abs() <= 1e-12, "{got} vs {want}");
    }
    assert!(env.step(1).is_err(), "a step after the end is refused");
}

/// Gymnasium's `TimeLimit` sets `truncated` once `max_steps` steps are taken,
/// whether or not the same step terminated: the test vector's fall at step 10
/// with a 10-step limit reports both flags (and at 11 only `terminated`).
#[test]
fn a_fall_on_the_last_allowed_step_sets_both_flags() {
    for (max_steps, truncated) in [(10, true), (11, false)] {
        let cfg = CartPoleConfig { max_steps, init_state: Some([0.01, -0.02, 0.03, -0.04]) };
        let mut env = CartPole::new(&cfg, 0);
        env.reset();
        for t in 1..=10 {
            let out = env.step(1).unwrap();
            let end = t == 10;
            assert_eq!((out.terminated, out.truncated), (end, end && truncated), "limit {max_steps}, step {t}");
        }
        assert!(env.step(1).is_err(), "the episode ended at step 10");
    }
    let mut child = bin()
        .args(["trace", "--config", "a2c", "--actions", "-", "env.init_state=[0.01,-0.02,0.03,-0.04]", "env.max_steps=10"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all("1\n".repeat(10).as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.lines().last().unwrap().ends_with(",1.0,1,1"), "{text}");
}

#[test]
fn resets_are_seeded_and_the_time_limit_truncates() {
    let (mut a, mut b, mut c) = (CartPole::new(&v0(), 5), CartPole::new(&v0(), 5), CartPole::new(&v0(), 6));
    let (oa, ob, oc) = (a.reset(), b.reset(), c.reset());
    assert_eq!(oa, ob);
    assert_ne!(oa, oc);
    assert!(a.state().iter().all(|v| (-0.05..0.05).contains(v)));
    // Balanced by hand-tuned feedback, the episode runs into the limit.
    let cfg = CartPoleConfig { max_steps: 30, init_state: Some([0.0; 4]) };
    let mut env = CartPole::new(&cfg, 0);
    env.reset();
    let mut last = None;
    for _ in 0..30 {
        let s = env.state();
        last = Some(env.step(usize::from(s[2] + 0.5 * s[3] > 0.0)).unwrap());
    }
    let last = last.unwrap();
    assert!(last.truncated && !last.terminated);
    assert!(CartPole::new(&v0(), 0).step(0).is_err(), "stepping before a reset is refused");
    assert!(a.step(2).is_err(), "action 2 is refused");
}

#[test]
fn trace_prints_the_spec_vector_and_names_a_bad_line() {
    let mut child = bin()
        .args(["trace", "--config", "a2c", "--actions", "-", "env.init_state=[0.01,-0.02,0.03,-0.04]"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all("1\n".repeat(12).as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 12, "header, the reset and 10 steps up to the termination: {text}");
    assert_eq!(lines[1], "0,0.01,-0.02,0.03,-0.04,,0,0");
    assert_eq!(lines[11], "10,0.1815256667741792,1.933450125212804,-0.24074363726846137,-3.084539482855368,1.0,1,0");

    let dir = std::env::temp_dir().join(format!("hl-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("actions.txt");
    std::fs::write(&file, "1\n0\n0.5\n").unwrap();
    let out = bin().args(["trace", "--config", "a2c", "--actions"]).arg(&file).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("actions line 3") && err.trim().lines().count() == 1, "{err}");
    std::fs::write(&file, "0 0 0\n").unwrap();
    let out = bin().args(["trace", "--config", "off_policy", "--actions"]).arg(&file).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("actions line 1") && err.contains("hammer action"), "{err}");
    std::fs::write(&file, "0 0 0 0\n0.1 -0.2 0.3 1\n").unwrap();
    let out = bin().args(["trace", "--config", "off_policy", "--actions"]).arg(&file).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().count(), 4, "header, reset, 2 steps");
    assert_eq!(text.lines().nth(1).unwrap().split(',').count(), 1 + 39 + 4);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Gymnasium's rule, strict at both thresholds of both coordinates: on the
/// edge is still up, any one coordinate past its edge ends the episode.
#[test]
fn termination_is_strict_at_each_threshold() {
    use hammerlab::envs::cartpole::{THETA_THRESHOLD, X_THRESHOLD};
    for (i, edge) in [(0, X_THRESHOLD), (2, THETA_THRESHOLD)] {
        for sign in [-1.0, 1.0] {
            let mut s = [0.0; 4];
            s[i] = sign * edge;
            assert!(!is_terminal(&s), "on the edge {s:?}");
            s[i] = sign * edge * (1.0 + 1e-12);
            assert!(is_terminal(&s), "past the edge {s:?}");
            s[i] = sign * edge * 0.5;
            assert!(!is_terminal(&s), "inside {s:?}");
        }
    }
    // The velocities never end an episode.
    assert!(!is_terminal(&[0.0, 1e6, 0.0, -1e6]));
}
