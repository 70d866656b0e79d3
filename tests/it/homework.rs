//! `hammerlab homework`: a whole homework (csci699-hw2, at reduced lengths)
//! runs as one sweep of several configs and writes a report whose every
//! section, table and plot is there; a rerun continues; bad input is refused
//! before anything is written.

use crate::common::{bin, tmp};
use std::path::Path;

/// The short csci699-hw2: 2 seeds, DQN 1500 env steps, A2C 20 episodes.
const SHORT: &[&str] = &[
    "seeds=2",
    "dqn:num_train_steps=1500",
    "dqn:eval_every=500",
    "dqn:learning_starts=200",
    "dqn:epsilon_decay_steps=1000",
    "dqn:num_eval_episodes=10",
    "a2c:episodes=20",
];

fn run(dir: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .args(["homework", "csci699-hw2"])
        .args(SHORT)
        .arg(format!("run_dir={}", dir.display()))
        .args(extra)
        .output()
        .unwrap()
}

/// The images and links of a Markdown page (`](target)`), angle brackets removed.
fn targets(md: &str) -> Vec<String> {
    md.split("](")
        .skip(1)
        .filter_map(|rest| rest.split_once(')').map(|(t, _)| t.trim_matches(['<', '>']).to_string()))
        .filter(|t| !t.starts_with("http"))
        .collect()
}

#[test]
fn csci699_runs_whole_and_its_report_answers_every_problem() {
    let dir = tmp("csci699");
    let out = run(&dir, &[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let md = std::fs::read_to_string(dir.join("README.md")).unwrap();

    // Every problem's section, what it asks, and its table of final numbers.
    for heading in ["## Problem 1c", "## Problem 2: A2C", "## Problem 3:"] {
        assert!(md.contains(heading), "no section {heading}:\n{md}");
    }
    assert_eq!(md.matches("**The handout asks:**").count(), 3);
    // Policy and value iteration agree on π*: A→X, B→X, C→Y.
    for row in ["| A | 28.93", "| B | 25.99", "| C | 23.17"] {
        assert_eq!(md.matches(row).count(), 2, "{row} in both tables:\n{md}");
    }
    // The per-seed tables: 2 settings x 2 seeds (A2C) and 4 x 2 (DQN), each with a link to its config.
    for (setting, n) in [("| the notebook's settings | ", 2), ("| mines, shaped | ", 2), ("| apple, sparse | ", 2)] {
        let seeds = md.lines().filter(|l| l.starts_with(setting) && l.contains("config.yaml")).count();
        assert_eq!(seeds, n, "{setting}:\n{md}");
    }
    // Each bar has a verdict in the overview.
    let verdicts = md.lines().filter(|l| l.starts_with("| Problem 2") && (l.contains("| **met** (") || l.contains("| not met ("))).count();
    assert_eq!(verdicts, 2, "{md}");
    assert!(md.contains("Wall time: ") && md.contains("in 1 session"), "{md}");

    // Every image exists and is a non-empty PNG; every linked config exists.
    let links = targets(&md);
    let pngs: Vec<&String> = links.iter().filter(|t| t.ends_with(".png")).collect();
    assert_eq!(pngs.len(), 3, "A2C and one DQN plot per scenario: {links:?}");
    for t in &links {
        let p = dir.join(t);
        let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{t}: {e}"));
        if t.ends_with(".png") {
            assert!(bytes.len() > 2000 && bytes.starts_with(b"\x89PNG"), "{t}: {} bytes", bytes.len());
        }
    }
    // The commands' list (14 runs) and the per-seed tables (A2C 4, DQN 8).
    assert_eq!(links.iter().filter(|t| t.ends_with("config.yaml")).count(), 14 + 4 + 8);

    // A rerun skips the finished runs and records a second session.
    let again = run(&dir, &[]);
    assert!(again.status.success());
    assert!(String::from_utf8_lossy(&again.stdout).contains("14 done before, skipped"));
    let sessions = std::fs::read_to_string(dir.join("sessions.csv")).unwrap();
    assert_eq!(sessions.lines().count(), 3, "{sessions}");

    // --report-only rewrites the page from the runs alone.
    std::fs::remove_file(dir.join("README.md")).unwrap();
    std::fs::remove_dir_all(dir.join("plots")).unwrap();
    let only = run(&dir, &["--report-only"]);
    assert!(only.status.success(), "{}", String::from_utf8_lossy(&only.stderr));
    let md2 = std::fs::read_to_string(dir.join("README.md")).unwrap();
    assert!(md2.contains("## Problem 3:") && dir.join("plots/problem2.png").is_file());
    // A run that has not finished counts for no verdict, and the report says so.
    std::fs::remove_file(dir.join("problem2/tuned/seed=1/done")).unwrap();
    assert!(run(&dir, &["--report-only"]).status.success());
    let md3 = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let tuned = md3.lines().find(|l| l.starts_with("| Problem 2") && l.contains("| tuned")).unwrap();
    assert!(tuned.contains("/1 seeds; 1 of 2 runs not finished)"), "{tuned}");
    assert!(md3.contains("| 20 (not finished) |") || md3.contains("(not finished) |"), "{md3}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_homework_input_is_one_line_and_writes_nothing() {
    let dir = tmp("bad");
    for (args, says) in [
        (vec!["homework", "csci699"], "no homework 'csci699'; did you mean csci699-hw2?"),
        (vec!["homework", "csci699-hw2", "seeds=0"], "seeds=0"),
        (vec!["homework", "csci699-hw2", "ppo:lr=1"], "runs no 'ppo'"),
        (vec!["homework", "csci699-hw2", "dqn:num_train_stepz=5"], "num_train_stepz"),
        (vec!["homework", "csci699-hw2", "a2c:episodes=-3"], "episodes"),
    ] {
        let out = bin().args(&args).arg(format!("run_dir={}", dir.display())).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!dir.exists(), "{args:?} wrote {}", dir.display());
    }
}

#[test]
fn the_plan_lists_every_run_longest_first() {
    let out = bin().args(["homework", "cs224r-hw2-2026", "--plan"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    // 3 seeds x (PPO + two off-policy settings) + the gridworld run.
    assert!(text.contains("cs224r-hw2-2026: 10 runs"), "{text}");
    let first = text.lines().next().unwrap();
    // The (10 critics, UTD 5) runs are the longest (~22 min each, measured), then PPO's (~9 min),
    // then the 100k-frame ones (~8 min).
    let lines: Vec<&str> = text.lines().collect();
    assert!(first.contains("--config off_policy") && first.contains("agent.num_critics=10"), "{text}");
    assert!(lines[3].contains("--config on_policy") && lines[6].contains("num_train_frames=100000"), "{text}");
    assert!(text.lines().nth(9).unwrap().contains("--config gridworld"), "{text}");
    // One thread per run, two side by side, except the learner-bound (10 critics, UTD 5)
    // runs, which take every core one at a time.
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1).max(1);
    for t in [format!("agent.learner_threads={cores}"), format!("eval_workers={cores}")] {
        assert!(first.contains(&t), "{t}: {first}");
    }
    for t in ["agent.learner_threads=1", "eval_workers=1"] {
        assert!(lines[6].contains(t), "{t}: {}", lines[6]);
        assert!(lines[3].contains("eval_workers=1"), "{}", lines[3]);
    }
}
