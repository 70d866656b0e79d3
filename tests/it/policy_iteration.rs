//! Policy and value iteration on the CSCI699 MDP against the exact
//! fractions (rational arithmetic), and the config's checks.

use crate::common::{bin, tmp};
use hammerlab::algos::policy_iteration::{policy_iteration, value_iteration, PolicyIterationConfig};
use hammerlab::config::compose;
use std::path::Path;

fn config(overrides: &[&str]) -> Result<PolicyIterationConfig, hammerlab::config::ConfigError> {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    compose(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cfgs"), "policy_iteration", &o)?.typed()
}

fn close(got: f64, want: f64) {
    assert!((got - want).abs() <= 1e-9, "{got} vs {want}");
}

#[test]
fn two_iterations_with_the_exact_values() {
    let cfg = config(&[]).unwrap();
    let mdp = cfg.mdp().unwrap();
    let it = policy_iteration(&mdp, vec![0, 0, 0], 10).unwrap();
    assert_eq!(it.len(), 2, "XXX, then XXY, which is stable");
    // Iteration 0, π = XXX.
    for (s, num) in [44410.0, 39860.0, 35110.0].iter().enumerate() {
        close(it[0].v[s], num / 1547.0);
    }
    close(it[0].q[0][1], 2453.0 / 119.0);
    close(it[0].q[1][1], 38095.0 / 1547.0);
    close(it[0].q[2][1], 5445.0 / 238.0);
    assert_eq!(it[0].improved, vec![0, 0, 1], "C switches to Y");
    // Iteration 1, π = XXY: no change.
    for (s, num) in [35905.0, 32255.0, 28755.0].iter().enumerate() {
        close(it[1].v[s], num / 1241.0);
    }
    close(it[1].q[0][1], 51889.0 / 2482.0);
    close(it[1].q[1][1], 30895.0 / 1241.0);
    close(it[1].q[2][0], 56945.0 / 2482.0);
    assert_eq!((it[1].policy.clone(), it[1].improved.clone()), (vec![0, 0, 1], vec![0, 0, 1]));
    // Value iteration from 0: 273 sweeps to sup|ΔV| < 1e-12, the same values to 1e-11.
    let vi = value_iteration(&mdp, 1e-12, 1000).unwrap();
    assert_eq!(vi.len(), 273);
    for s in 0..3 {
        assert!((vi[272].v[s] - it[1].v[s]).abs() < 1e-11);
    }
    assert_eq!(vi[272].improved, vec![0, 0, 1]);
}

#[test]
fn the_job_prints_and_logs_both_iterations() {
    let dir = tmp("pi");
    let out = bin().args(["--config", "policy_iteration"]).arg(format!("run_dir={}", dir.display())).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("V(C) = -1 + 0.9·(0.4·V(A) + 0.4·V(B) + 0.2·V(C))"), "{text}");
    assert!(text.contains("Q(C, Y) = 22.878151261"), "{text}");
    assert!(text.contains("policy stable after 2 iterations: π* = A→X, B→X, C→Y"), "{text}");
    let rows = std::fs::read_to_string(dir.join("iterations.csv")).unwrap();
    assert_eq!(rows.lines().count(), 1 + 2 * 3 * 2, "header + 2 iterations × 3 states × 2 actions");
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    assert!(eval.lines().nth(3).unwrap().starts_with("C,23.17082997582"), "{eval}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_malformed_mdp_is_a_config_error_naming_the_key() {
    for (bad, key) in [
        ("gamma=1.0", "gamma"),
        ("gamma=-0.1", "gamma"),
        ("transitions.Y=[[0.2,0.4,0.4],[0.1,0.6,0.3]]", "transitions.Y"),
        ("transitions.X=[[0.3,0.6,0.2],[0.7,0.2,0.1],[0.4,0.4,0.2]]", "transitions.X.0"),
        ("rewards=[[5.0],[1.0,2.0],[-1.0,0.0]]", "rewards.0"),
        ("initial_policy=[X,X,Z]", "initial_policy"),
        ("states=[A,B,B]", "states"),
    ] {
        let e = config(&[bad]).unwrap().mdp().unwrap_err();
        assert_eq!(e.key.as_deref(), Some(key), "{bad}: {e}");
        let dir = tmp("bad");
        let out = bin()
            .args(["--config", "policy_iteration", bad])
            .arg(format!("run_dir={}", dir.display()))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad}");
        assert_eq!(String::from_utf8_lossy(&out.stderr).trim().lines().count(), 1, "{bad}");
        assert!(!dir.exists(), "{bad}: a run directory was created");
    }
}
