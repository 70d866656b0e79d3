//! Sweeps with the local launcher, end to end on tiny gridworld jobs: the
//! sweep-dir layout and sweep.yaml, skipping finished jobs on a re-run, a bad
//! override in one job failing (exit 2) before any job starts, a failing job
//! making the sweep fail, and Ctrl-C stopping every job.

use crate::common::{bin, tmp};

use serde_yaml::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant, SystemTime};

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).to_string()
}

fn sweep_yaml(dir: &Path) -> Value {
    serde_yaml::from_str(&std::fs::read_to_string(dir.join("sweep.yaml")).unwrap()).unwrap()
}

fn statuses(dir: &Path) -> Vec<String> {
    sweep_yaml(dir)["jobs"].as_sequence().unwrap().iter().map(|j| j["status"].as_str().unwrap().to_string()).collect()
}

fn mtime(p: &Path) -> SystemTime {
    std::fs::metadata(p).unwrap().modified().unwrap()
}

#[test]
fn print_config_lists_the_jobs() {
    let out = run(&["--config", "gridworld", "-m", "seed=range(1,3)", "scenario=1,2", "--print-config"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: Value = serde_yaml::from_slice(&out.stdout).unwrap();
    let jobs: Vec<Vec<&str>> = v
        .as_sequence()
        .unwrap()
        .iter()
        .map(|j| j["overrides"].as_sequence().unwrap().iter().map(|o| o.as_str().unwrap()).collect())
        .collect();
    assert_eq!(
        jobs,
        vec![
            vec!["seed=1", "scenario=1"],
            vec!["seed=1", "scenario=2"],
            vec!["seed=2", "scenario=1"],
            vec!["seed=2", "scenario=2"]
        ]
    );
}

#[test]
fn layout_and_rerun_skips_finished_jobs() {
    let dir = tmp("layout");
    let rd = format!("run_dir={}", dir.display());
    let args = ["--config", "gridworld", "-m", "seed=1,2", "scenario=2", "num_episodes=50", &rd, "--jobs", "2"];
    let out = run(&args);
    assert!(out.status.success(), "{}\n{}", text(&out.stdout), text(&out.stderr));

    let y = sweep_yaml(&dir);
    assert_eq!(y["config"], Value::from("gridworld"));
    assert_eq!(y["launcher"]["kind"], Value::from("local"));
    let jobs = y["jobs"].as_sequence().unwrap();
    assert_eq!(jobs.len(), 2);
    let names = ["0_num_episodes=50,scenario=2,seed=1", "1_num_episodes=50,scenario=2,seed=2"];
    for (i, job) in jobs.iter().enumerate() {
        assert_eq!(job["index"], Value::from(i));
        assert_eq!(job["run_dir"], Value::from(names[i]));
        assert_eq!(job["status"], Value::from("done"));
        assert_eq!(job["exit_code"], Value::from(0));
        let jd = dir.join(names[i]);
        for f in ["config.yaml", "train.csv", "eval.csv", "done", "stdout.txt", "stderr.txt", "log.txt"] {
            assert!(jd.join(f).is_file(), "{} missing", jd.join(f).display());
        }
        let cfg: Value = serde_yaml::from_str(&std::fs::read_to_string(jd.join("config.yaml")).unwrap()).unwrap();
        assert_eq!(cfg["seed"], Value::from(i as u64 + 1));
        assert_eq!(cfg["num_episodes"], Value::from(50));
        let rows = std::fs::read_to_string(jd.join("train.csv")).unwrap().lines().count();
        assert_eq!(rows, 51, "header + one row per episode");
    }
    let job0 = dir.join(names[0]).join("stdout.txt");
    let before = mtime(&job0);

    // The same command again: nothing runs.
    let out = run(&args);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("2 done before, skipped"), "{}", text(&out.stdout));
    assert_eq!(mtime(&job0), before);

    // `sweep run DIR` after job 1 lost its marker: only job 1 runs.
    std::fs::remove_file(dir.join(names[1]).join("done")).unwrap();
    let out = run(&["sweep", "run", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.contains("1 done before, skipped") && stdout.contains("running 1 job,"), "{stdout}");
    assert_eq!(mtime(&job0), before);
    assert!(dir.join(names[1]).join("done").is_file());
    assert_eq!(statuses(&dir), ["done", "done"]);

    // `sweep status DIR` prints one line per job.
    let out = run(&["sweep", "status", dir.to_str().unwrap()]);
    assert!(out.status.success());
    let stdout = text(&out.stdout);
    assert!(stdout.contains("2 done") && stdout.lines().filter(|l| l.contains(" done ")).count() == 2, "{stdout}");

    // A different grid in the same dir is refused.
    let out = run(&["--config", "gridworld", "-m", "seed=1,2,3", &rd]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn default_sweep_dir_is_results_config_multirun_time() {
    let cwd = tmp("default");
    std::fs::create_dir_all(&cwd).unwrap();
    let cfgs = Path::new(env!("CARGO_MANIFEST_DIR")).join("cfgs");
    let out = bin()
        .current_dir(&cwd)
        .env("HAMMERLAB_CFGS", &cfgs)
        .args(["--config", "gridworld", "-m", "scenario=1,3", "num_episodes=20"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let multirun = cwd.join("results/gridworld/multirun");
    let stamps: Vec<PathBuf> = std::fs::read_dir(&multirun).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(stamps.len(), 1);
    let stamp = stamps[0].file_name().unwrap().to_str().unwrap();
    assert!(stamp.len() == 15 && stamp.as_bytes()[8] == b'-', "{stamp}");
    assert!(stamps[0].join("0_num_episodes=20,scenario=1/done").is_file());
    assert!(stamps[0].join("1_num_episodes=20,scenario=3/done").is_file());
    let _ = std::fs::remove_dir_all(&cwd);
}

#[test]
fn bad_override_in_one_job_exits_2_before_any_job_starts() {
    let dir = tmp("bad");
    let rd = format!("run_dir={}", dir.display());
    // Job 1 of 2 has a value of the wrong type.
    let out = run(&["--config", "gridworld", "-m", "num_episodes=20,many", &rd]);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(err.contains("job 1") && err.contains("num_episodes") && err.contains("many"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!dir.exists(), "nothing may be written before every job validates");
    // A misspelt key, and a broken list.
    let out = run(&["--config", "gridworld", "-m", "seed=1,2", "alpah=0.1,0.2", &rd]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("alpha"), "{}", text(&out.stderr));
    let out = run(&["--config", "gridworld", "-m", "seed=range(1,1)", &rd]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!dir.exists());
    // Sweep flags need -m.
    let out = run(&["--config", "gridworld", "--jobs", "2"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_failing_job_fails_the_sweep_and_the_others_still_run() {
    let dir = tmp("fail");
    let rd = format!("run_dir={}", dir.display());
    // A demos folder that does not exist fails that job's pre-run check
    // (exit 2, before its run directory is made); the other job (the real
    // demos, no training frames) finishes, and the sweep exits 1.
    let args = ["num_train_frames=0", "pretrain_steps=0", "num_eval_episodes=1", "eval_workers=1"];
    let out = run(&[&["--config", "off_policy", "-m", "demos=no_such_demos,demos", &rd][..], &args[..]].concat());
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stdout));
    assert!(text(&out.stderr).contains("1 of 2 jobs failed"), "{}", text(&out.stderr));
    let y = sweep_yaml(&dir);
    assert_eq!(y["jobs"][0]["status"], Value::from("failed"));
    assert_eq!(y["jobs"][0]["exit_code"], Value::from(2));
    assert_eq!(y["jobs"][1]["status"], Value::from("done"));
    let job0 = y["jobs"][0]["run_dir"].as_str().unwrap().to_string();
    let err = std::fs::read_to_string(dir.join(job0).join("stderr.txt")).unwrap();
    assert!(err.contains("no_such_demos"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_value_the_job_rejects_fails_the_sweep_before_any_job_starts() {
    let dir = tmp("rejected");
    let rd = format!("run_dir={}", dir.display());
    // scenario=9 is a string the types accept; the job's own check rejects it.
    let out = run(&["--config", "gridworld", "-m", "scenario=1,9", "num_episodes=20", &rd]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stdout));
    let err = text(&out.stderr);
    assert!(err.contains("job 1") && err.contains("scenario=9"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!dir.exists(), "nothing may be written before every job validates");
    // The same for the off-policy job's ensemble size.
    let out = run(&["--config", "off_policy", "-m", "agent.num_critics=2,1", &rd]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stdout));
    assert!(text(&out.stderr).contains("agent.num_critics"), "{}", text(&out.stderr));
    assert!(!dir.exists());
}

#[test]
fn interrupt_stops_every_job() {
    let dir = tmp("interrupt");
    let rd = format!("run_dir={}", dir.display());
    // Jobs long enough to be running when the signal comes (they stop within an episode).
    let mut child = bin()
        .args(["--config", "gridworld", "-m", "seed=1,2,3", "scenario=1", "num_episodes=100000000", &rd, "--jobs", "2"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !(dir.join("sweep.yaml").is_file() && statuses(&dir).iter().filter(|s| *s == "running").count() == 2) {
        assert!(t0.elapsed() < Duration::from_secs(20), "jobs did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));
    let ok = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(ok.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    assert!(t0.elapsed() < Duration::from_secs(30));
    assert_eq!(statuses(&dir), ["interrupted", "interrupted", "pending"]);
    let y = sweep_yaml(&dir);
    assert_eq!(y["jobs"][0]["exit_code"], Value::from(130));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn job_lines_name_only_their_own_overrides_and_each_evaluation_is_printed() {
    let dir = tmp("job-lines");
    let rd = format!("run_dir={}", dir.display());
    let args = ["num_train_frames=0", "pretrain_steps=0", "num_eval_episodes=1", "eval_workers=1"];
    let out = run(&[&["--config", "off_policy", "-m", "seed=1,2", &rd][..], &args[..]].concat());
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    assert!(
        stdout.contains("every job: num_train_frames=0 pretrain_steps=0 num_eval_episodes=1 eval_workers=1"),
        "{stdout}"
    );
    for seed in [1, 2] {
        let i = seed - 1;
        assert!(stdout.contains(&format!("[{i}] seed={seed}: started")), "{stdout}");
        assert!(stdout.contains(&format!("[{i}] seed={seed}: eval frame 0: success ")), "{stdout}");
        assert!(stdout.contains(&format!("[{i}] seed={seed}: done in ")), "{stdout}");
    }
    assert!(!stdout.lines().any(|l| l.starts_with('[') && l.contains("num_train_frames")), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The whole sweep's line: counts, and an ETA that adds the expected seconds
/// left (a job on every core filling both slots for its time) over the
/// slots, corrected by the pace of the jobs finished so far.
#[test]
fn the_total_line_counts_and_estimates() {
    use hammerlab::sweep::local::total_line;
    use hammerlab::sweep::{Job, Launcher, LauncherKind, Status, Sweep};
    let job = |index: usize, status: Status, expected: Option<f64>, threads: Option<usize>| Job {
        index,
        overrides: vec![],
        run_dir: index.to_string(),
        status,
        exit_code: None,
        slurm_job: None,
        config: None,
        expected_s: expected,
        threads,
        wall_s: None,
    };
    let sweep = |jobs: Vec<Job>| Sweep {
        config: "x".into(),
        cwd: ".".into(),
        cfgs: "cfgs".into(),
        created: String::new(),
        command: String::new(),
        overrides: vec![],
        launcher: Launcher { kind: LauncherKind::Local, jobs: Some(2), threads_per_job: 1, slurm: None },
        jobs,
    };
    let s = sweep(vec![
        job(0, Status::Done, Some(100.0), None),
        job(1, Status::Running, Some(300.0), None),
        job(2, Status::Pending, Some(600.0), Some(2)),
        job(3, Status::Pending, Some(60.0), None),
    ]);
    // Left: 300 − 60 = 240 (running), 600 × 2 slots, 60: 1500 s of slot time over 2 slots.
    assert_eq!(total_line(&s, &[(1, 60.0)], 2, (0.0, 0.0), 125.0), "1 done, 1 running, 2 left · 2m05s · ETA 12m30s");
    // The finished jobs ran at half their estimates: everything left is halved.
    assert_eq!(total_line(&s, &[(1, 60.0)], 2, (50.0, 100.0), 125.0), "1 done, 1 running, 2 left · 2m05s · ETA 6m00s");
    // A job without an estimate: the ETA is a lower bound.
    let s = sweep(vec![job(0, Status::Pending, Some(120.0), None), job(1, Status::Pending, None, None)]);
    assert_eq!(total_line(&s, &[], 2, (0.0, 0.0), 0.0), "0 done, 0 running, 2 left · 0m00s · ETA 1m00s+");
    let s = sweep(vec![job(0, Status::Done, Some(1.0), None)]);
    assert_eq!(total_line(&s, &[], 2, (0.0, 0.0), 3700.0), "1 done, 0 running, 0 left · 1h01m");
}

/// A job on more threads than the launcher's takes that many of its slots: on
/// 2 slots, one on 2 threads runs alone, the next starts when it has ended.
#[test]
fn a_job_on_every_core_runs_alone() {
    use hammerlab::sweep::{Job, Launcher, LauncherKind, Status, Sweep};
    let dir = tmp("wide");
    std::fs::create_dir_all(&dir).unwrap();
    let job = |index: usize, threads: Option<usize>| Job {
        index,
        overrides: vec![format!("seed={}", index + 1)],
        run_dir: format!("{index}"),
        status: Status::Pending,
        exit_code: None,
        slurm_job: None,
        config: Some("gridworld".into()),
        expected_s: None,
        threads,
        wall_s: None,
    };
    let sweep = Sweep {
        config: "gridworld".into(),
        cwd: crate::common::root().to_path_buf(),
        cfgs: crate::common::root().join("cfgs"),
        created: String::new(),
        command: String::new(),
        overrides: vec![],
        launcher: Launcher { kind: LauncherKind::Local, jobs: Some(2), threads_per_job: 1, slurm: None },
        jobs: vec![job(0, Some(2)), job(1, None), job(2, None)],
    };
    sweep.save(&dir).unwrap();
    let out = bin().args(["sweep", "run"]).arg(&dir).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    let at = |needle: &str| text.find(needle).unwrap_or_else(|| panic!("no '{needle}' in:\n{text}"));
    assert!(at("[0] seed=1: done") < at("[1] seed=2: started"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
