//! The SLURM launcher against a real single-node SLURM cluster on this
//! machine: `tests/slurm_setup.sh` installs and starts it when it is not
//! running (Debian 12 slurm-wlm + munge; needs root or sudo). That cluster is
//! private (its own slurm.conf, ports and state under /var/tmp), so the test
//! reaches it through the `SLURM_CONF` the script prints, and a machine's own
//! /etc/slurm is never used or changed. A 4-job
//! gridworld sweep goes in as one `sbatch --array=0-3`; the test waits (at
//! most 120 s) until `hammerlab sweep status` reports all 4 done, then checks
//! each job's CSVs and markers, reads the sweep with `hammerlab summary`
//! (the `hammerlab-analysis` binary, which `make test` builds first),
//! resubmits one job and checks it alone runs.
//!
//! `HAMMERLAB_SKIP_SLURM_TEST=1` skips it, saying so on stderr; otherwise a
//! machine where SLURM cannot be set up fails this test.

use crate::common::root;

use serde_yaml::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const WAIT: Duration = Duration::from_secs(120);

fn bin(slurm_conf: &str) -> Command {
    let mut c = crate::common::bin();
    c.env("SLURM_CONF", slurm_conf);
    c
}

fn sweep_yaml(dir: &Path) -> Value {
    serde_yaml::from_str(&std::fs::read_to_string(dir.join("sweep.yaml")).unwrap()).unwrap()
}

/// Everything a failed wait should show: status, SLURM's and the jobs' output.
fn diagnostics(dir: &Path, slurm_conf: &str) -> String {
    let mut out = String::new();
    let mut files: Vec<PathBuf> = Vec::new();
    for sub in ["slurm", "."] {
        if let Ok(rd) = std::fs::read_dir(dir.join(sub)) {
            for e in rd.flatten() {
                let p = e.path();
                if p.is_dir() {
                    files.extend(["stderr.txt", "exit_code"].map(|f| p.join(f)));
                } else if p.extension().is_some_and(|x| x == "out") {
                    files.push(p);
                }
            }
        }
    }
    for f in files {
        if let Ok(t) = std::fs::read_to_string(&f) {
            out.push_str(&format!("--- {}\n{t}\n", f.display()));
        }
    }
    for (cmd, args) in [("squeue", vec!["-a"]), ("sinfo", vec!["-N", "-l"])] {
        if let Ok(o) = Command::new(cmd).args(&args).env("SLURM_CONF", slurm_conf).output() {
            out.push_str(&format!(
                "--- {cmd}\n{}{}\n",
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            ));
        }
    }
    out
}

/// Runs `tests/slurm_setup.sh stop DAEMONS..` when dropped.
struct StopOnDrop(Vec<String>);

impl Drop for StopOnDrop {
    fn drop(&mut self) {
        if self.0.is_empty() {
            return;
        }
        let out = Command::new("bash").arg(root().join("tests/slurm_setup.sh")).arg("stop").args(&self.0).output();
        match out {
            Ok(o) if !o.status.success() => {
                eprintln!("sweep_slurm: stopping {:?} failed: {}", self.0, String::from_utf8_lossy(&o.stderr))
            }
            Err(e) => eprintln!("sweep_slurm: cannot run tests/slurm_setup.sh stop: {e}"),
            Ok(_) => {}
        }
    }
}

#[test]
fn four_job_sweep_through_slurm() {
    if std::env::var_os("HAMMERLAB_SKIP_SLURM_TEST").is_some() {
        eprintln!("sweep_slurm: SKIPPED (HAMMERLAB_SKIP_SLURM_TEST is set); the SLURM launcher was not tested");
        return;
    }
    let t0 = Instant::now();
    let setup = Command::new("bash").arg(root().join("tests/slurm_setup.sh")).output().unwrap();
    assert!(
        setup.status.success(),
        "tests/slurm_setup.sh could not set up SLURM here:\n{}{}",
        String::from_utf8_lossy(&setup.stdout),
        String::from_utf8_lossy(&setup.stderr)
    );
    let setup_s = t0.elapsed().as_secs_f64();
    let setup_out = String::from_utf8_lossy(&setup.stdout).to_string();
    // Stop what the setup started (not what was running before) when the test
    // ends, passing or failing.
    let started = setup_out
        .lines()
        .find_map(|l| l.strip_prefix("STARTED="))
        .unwrap_or_else(|| panic!("tests/slurm_setup.sh printed no STARTED= line:\n{setup_out}"));
    let _stop = StopOnDrop(started.split_whitespace().map(String::from).collect());
    let conf = setup_out
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix("SLURM_CONF="))
        .unwrap_or_else(|| panic!("tests/slurm_setup.sh printed no SLURM_CONF= line:\n{setup_out}"))
        .to_string();
    assert!(Path::new(&conf).is_file(), "{conf} is not a file");

    let dir = std::env::temp_dir().join(format!("hl-sweep-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let rd = format!("run_dir={}", dir.display());
    let out = bin(&conf)
        .args(["--config", "gridworld", "-m", "seed=1,2,3,4", "scenario=2", "num_episodes=200"])
        .args(["--launcher", "slurm", "--slurm-partition", "debug", "--slurm-time", "5", &rd])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("submitted SLURM array job") && stdout.contains("--array=0-3"), "{stdout}");
    let y = sweep_yaml(&dir);
    assert_eq!(y["launcher"]["kind"], Value::from("slurm"));
    let ids = y["launcher"]["slurm"]["job_ids"].as_sequence().unwrap().clone();
    assert_eq!(ids.len(), 1);
    let script = std::fs::read_to_string(dir.join("slurm/array.sh")).unwrap();
    assert!(script.contains("#SBATCH --partition=debug") && script.contains("#SBATCH --time=5"), "{script}");

    let t1 = Instant::now();
    let statuses = loop {
        let out = bin(&conf).args(["sweep", "status", dir.to_str().unwrap()]).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let s: Vec<String> = sweep_yaml(&dir)["jobs"]
            .as_sequence()
            .unwrap()
            .iter()
            .map(|j| j["status"].as_str().unwrap().to_string())
            .collect();
        if s.iter().all(|x| x != "pending" && x != "running") || t1.elapsed() > WAIT {
            break s;
        }
        std::thread::sleep(Duration::from_millis(500));
    };
    assert_eq!(statuses, ["done"; 4], "after {:.0} s:\n{}", t1.elapsed().as_secs_f64(), diagnostics(&dir, &conf));
    eprintln!("sweep_slurm: setup {setup_s:.1} s, 4 jobs done {:.1} s after submission", t1.elapsed().as_secs_f64());

    let y = sweep_yaml(&dir);
    for (i, job) in y["jobs"].as_sequence().unwrap().iter().enumerate() {
        let jd = dir.join(job["run_dir"].as_str().unwrap());
        assert_eq!(job["slurm_job"], Value::from(format!("{}_{i}", ids[0].as_str().unwrap())));
        assert_eq!(std::fs::read_to_string(jd.join("exit_code")).unwrap().trim(), "0");
        assert!(jd.join("done").is_file());
        let cfg: Value = serde_yaml::from_str(&std::fs::read_to_string(jd.join("config.yaml")).unwrap()).unwrap();
        assert_eq!(cfg["seed"], Value::from(i as u64 + 1));
        assert_eq!(std::fs::read_to_string(jd.join("train.csv")).unwrap().lines().count(), 201);
        let eval = std::fs::read_to_string(jd.join("eval.csv")).unwrap();
        assert_eq!(eval.lines().count(), 2, "{eval}");
    }

    // The summary reads all four jobs as one setting of 4 seeds.
    let analysis = Path::new(env!("CARGO_BIN_EXE_hammerlab")).with_file_name("hammerlab-analysis");
    assert!(
        analysis.is_file(),
        "{} is not built; `make test` builds it first (cargo build --release -p hammerlab-analysis)",
        analysis.display()
    );
    let out = bin(&conf).args(["summary", dir.to_str().unwrap(), "--metric", "episode_reward"]).output().unwrap();
    let table = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{table}{}", String::from_utf8_lossy(&out.stderr));
    assert!(table.contains("4 runs in 1 setting"), "{table}");
    let row: Vec<&str> = table.lines().find(|l| l.starts_with("all ")).unwrap_or_default().split_whitespace().collect();
    assert_eq!(row.get(1), Some(&"4"), "expected one setting 'all' of 4 seeds:\n{table}");

    // A job that lost its marker is resubmitted alone; then a finished sweep submits nothing.
    let job2 = dir.join(y["jobs"][2]["run_dir"].as_str().unwrap());
    std::fs::remove_file(job2.join("done")).unwrap();
    let out = bin(&conf).args(["sweep", "run", dir.to_str().unwrap()]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("3 done before, skipped") && stdout.contains("--array=2)"), "{stdout}");
    let t2 = Instant::now();
    while !job2.join("done").is_file() {
        assert!(t2.elapsed() < WAIT, "resubmitted job 2 did not finish:\n{}", diagnostics(&dir, &conf));
        std::thread::sleep(Duration::from_millis(250));
    }
    let out = bin(&conf).args(["sweep", "run", dir.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("all 4 jobs done"));
    assert_eq!(sweep_yaml(&dir)["launcher"]["slurm"]["job_ids"].as_sequence().unwrap().len(), 2);
    let _ = std::fs::remove_dir_all(&dir);
}
