//! Every numeric key of every shipped config has a documented range that is
//! checked before a run directory exists: a value outside it (and NaN) exits
//! 2 with one line naming the key, and writes nothing.

use crate::common::{bin, root, tmp};
use hammerlab::config::{all_keys, compose, lookup};
use serde_yaml::Value;

/// The shipped configs that are jobs (render and demos are commands' configs).
fn job_configs() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root().join("cfgs"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter_map(|e| e.file_name().to_str().and_then(|n| n.strip_suffix(".yaml")).map(String::from))
        .filter(|n| n != "render" && n != "demos")
        .collect();
    v.sort();
    v
}

/// The numeric leaves of a composed config.
fn numeric_keys(tree: &Value) -> Vec<String> {
    all_keys(tree).into_iter().filter(|k| matches!(lookup(tree, k), Some(Value::Number(_)))).collect()
}

/// Values outside `interval` ("[a, b)" etc.): just past each finite end.
fn outside(interval: &str) -> Vec<String> {
    let (lo_open, hi_open) = (interval.starts_with('('), interval.ends_with(')'));
    let inner = &interval[1..interval.len() - 1];
    let (lo, hi) = inner.split_once(',').unwrap();
    let mut out = Vec::new();
    if let Ok(lo) = lo.trim().parse::<f64>() {
        out.push(if lo_open { lo } else { lo - 1.0 });
    }
    if let Ok(hi) = hi.trim().parse::<f64>() {
        out.push(if hi_open { hi } else { hi + 1.0 });
    }
    out.into_iter().map(|v| if v.fract() == 0.0 { format!("{v:.0}") } else { format!("{v}") }).collect()
}

#[test]
fn every_numeric_key_has_a_range() {
    let cfgs = root().join("cfgs");
    let mut missing = Vec::new();
    for name in job_configs() {
        let composed = compose(&cfgs, &name, &[]).unwrap();
        let ranges = hammerlab::jobs::ranges(&composed).unwrap();
        for k in numeric_keys(&composed.tree) {
            if !ranges.iter().any(|(r, _)| *r == k) {
                missing.push(format!("{name}: {k}"));
            }
        }
    }
    assert!(missing.is_empty(), "numeric keys without a checked range:\n{}", missing.join("\n"));
}

#[test]
fn a_value_outside_each_range_exits_2_and_writes_nothing() {
    let cfgs = root().join("cfgs");
    let dir = tmp("outside");
    let mut probes = 0;
    for name in job_configs() {
        let composed = compose(&cfgs, &name, &[]).unwrap();
        for (key, interval) in hammerlab::jobs::ranges(&composed).unwrap() {
            for value in outside(&interval).into_iter().chain([".nan".to_string()]) {
                let ov = format!("{key}={value}");
                let out =
                    bin().args(["--config", &name, &ov]).arg(format!("run_dir={}", dir.display())).output().unwrap();
                let err = String::from_utf8_lossy(&out.stderr);
                assert_eq!(out.status.code(), Some(2), "{name} {ov} ({interval}): {err}");
                assert_eq!(err.trim().lines().count(), 1, "{name} {ov}: {err}");
                assert!(err.contains(&key), "{name} {ov}: the error does not name the key: {err}");
                assert!(!dir.exists(), "{name} {ov}: wrote {}", dir.display());
                probes += 1;
            }
        }
    }
    assert!(probes > 100, "{probes} probes");
}

#[test]
fn print_ranges_lists_them() {
    let out = bin().args(["--config", "on_policy", "--print-ranges"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(text.contains("agent.clip_eps: (0, 1)  (now 0.1)"), "{text}");
    assert!(text.contains("env.action_repeat: [1, inf)  (now 2)"), "{text}");
}
