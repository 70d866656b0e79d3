//! Every check that a config and the files it names allow runs before a run
//! directory exists: a bad value exits 2 with one line naming its key, and
//! nothing is written, neither the run_dir nor anything under results/.

use crate::common::{bin, tmp};

/// One bad value per job. Those marked `run` were caught only inside the run
/// (after the run directory, its config.yaml and CSVs were written); the
/// others were caught before already and stay so.
const CASES: &[(&str, &str, &str)] = &[
    // run: the grid's cells.
    ("gridworld", "grid.start=[9,9]", "grid.start"),
    ("gridworld", "grid.goal_1=[0,0]", "grid.start is a goal"),
    ("policy_iteration", "initial_policy=[X,X,Z]", "initial_policy"),
    // run: the demo folder, and its files' shapes.
    ("off_policy", "demos=nodir", "demos"),
    ("off_policy", "demos=@bad_demos", "demos"),
    // run: the model file, the demo folder.
    ("on_policy", "env.xml=nowhere.xml", "env.xml"),
    ("on_policy", "demos=nodir", "demos"),
    ("dqn", "env.size=2", "env.size"),
    ("tabular", "env.size=2", "env.size"),
    ("a2c", "env.max_steps=0", "env.max_steps"),
    ("her", "env=fetch_pick", "env"),
    // run: the task's model file.
    ("mpc", "task.model=nowhere.xml", "task.model"),
];

#[test]
fn bad_values_of_every_job_exit_2_before_anything_is_written() {
    // A folder of one demo file that is not an npz of the hammer's shapes.
    let bad_demos = tmp("bad-demos");
    std::fs::create_dir_all(&bad_demos).unwrap();
    std::fs::write(bad_demos.join("demo_0_5.npz"), b"not an npz").unwrap();
    let mut jobs_seen = std::collections::BTreeSet::new();
    for (config, value, key) in CASES {
        // The binary runs in an empty folder: results/ would appear there.
        let cwd = tmp(&format!("cwd-{config}"));
        std::fs::create_dir_all(&cwd).unwrap();
        let run_dir = tmp(&format!("rd-{config}"));
        let value = value.replace("@bad_demos", &bad_demos.display().to_string());
        let out = bin()
            .current_dir(&cwd)
            .args(["--config", config, &value, &format!("run_dir={}", run_dir.display())])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{config} {value}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{config} {value}: {err}");
        assert!(err.contains(key), "{config} {value}: {err}");
        assert!(!run_dir.exists(), "{config} {value}: the run_dir was created");
        // Without run_dir= the default one would be under ./results.
        let out = bin().current_dir(&cwd).args(["--config", config, &value]).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{config} {value}: {}", String::from_utf8_lossy(&out.stderr));
        let left: Vec<_> = std::fs::read_dir(&cwd).unwrap().flatten().map(|e| e.path()).collect();
        assert!(left.is_empty(), "{config} {value}: wrote {left:?}");
        let _ = std::fs::remove_dir_all(&cwd);
        jobs_seen.insert(*config);
    }
    let all: std::collections::BTreeSet<&str> = hammerlab::jobs::JOBS.iter().map(|j| j.name).collect();
    assert_eq!(jobs_seen, all, "a job without a case");
    let _ = std::fs::remove_dir_all(&bad_demos);
}

#[test]
fn a_retry_after_a_refused_value_is_not_refused_as_holding_a_run() {
    let run_dir = tmp("retry");
    let rd = format!("run_dir={}", run_dir.display());
    let out = bin().args(["--config", "gridworld", "grid.start=[9,9]", &rd]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = bin().args(["--config", "gridworld", "scenario=1", "num_episodes=50", &rd]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&run_dir);
}
