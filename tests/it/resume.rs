//! Exact resume: a short off-policy run and a short PPO run, each SIGKILLed
//! part-way (after snapshots, with rows written since the last one) and then
//! continued with `resume=true`, must leave CSVs equal, row for row, to those
//! of an uninterrupted run with the same seed, in every column but the
//! wall-clock ones.
//!
//! The kill point is fixed with `HAMMERLAB_STALL_AT_FRAME` (the loop stops
//! there until killed), so the test does not race the run.

use crate::common::{bin, tmp};

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const WALL_CLOCK: &[&str] = &["fps", "total_time", "eval_time", "env_steps_per_s", "updates_per_s"];

fn run_ok(args: &[String]) -> String {
    let out = bin().args(args).output().unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "hammerlab {args:?} failed:\n{text}");
    text
}

/// `cmd` started with `HAMMERLAB_STALL_AT_FRAME=frame`, once it says it
/// stopped there (its stderr is read, to the end, by a thread of its own);
/// fails with what it wrote if it ends first, or after 300 s.
fn stalled(cmd: &mut Command, frame: u64) -> std::process::Child {
    let mut child = cmd.env("HAMMERLAB_STALL_AT_FRAME", frame.to_string()).stderr(Stdio::piped()).spawn().unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let t0 = Instant::now();
    let mut seen = Vec::new();
    loop {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(l) if l.contains("HAMMERLAB_STALL_AT_FRAME") => return child,
            Ok(l) => seen.push(l),
            Err(_) => {
                if let Some(status) = child.try_wait().unwrap() {
                    panic!("run ended ({status}) before frame {frame}:\n{}", seen.join("\n"));
                }
                assert!(t0.elapsed() < Duration::from_secs(300), "run did not reach frame {frame}");
            }
        }
    }
}

/// Start a run that stops at `frame`, wait until it says so, SIGKILL it.
fn run_and_kill(args: &[String], frame: u64) {
    let mut child = stalled(bin().args(args).stdout(Stdio::null()), frame);
    // SIGKILL: no handler, no flush, no clean-up.
    child.kill().unwrap();
    child.wait().unwrap();
}

/// Rows of a CSV with the wall-clock columns blanked.
fn rows(path: &Path) -> (String, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let skip: Vec<bool> = header.split(',').map(|c| WALL_CLOCK.contains(&c)).collect();
    let rows = lines
        .map(|l| {
            l.split(',').zip(&skip).map(|(v, &s)| if s { String::new() } else { v.to_string() }).collect::<Vec<_>>()
        })
        .collect();
    (header, rows)
}

fn assert_same_csvs(a: &Path, b: &Path, files: &[&str]) {
    assert_same_rows(a, b, files);
    assert_same_events(a, b);
}

/// [`assert_same_csvs`] without the event files.
fn assert_same_rows(a: &Path, b: &Path, files: &[&str]) {
    for f in files {
        let (ha, ra) = rows(&a.join(f));
        let (hb, rb) = rows(&b.join(f));
        assert_eq!(ha, hb, "{f}: headers differ");
        assert!(!ra.is_empty(), "{f}: no rows");
        for (i, (x, y)) in ra.iter().zip(&rb).enumerate() {
            assert_eq!(x, y, "{f}: row {} differs ({ha})", i + 1);
        }
        assert_eq!(ra.len(), rb.len(), "{f}: {} rows uninterrupted, {} resumed", ra.len(), rb.len());
    }
}

/// The TensorBoard event file of a resumed run holds what an uninterrupted
/// run's does, in the same order: nothing the kill cut off is written twice.
fn assert_same_events(a: &Path, b: &Path) {
    use hammerlab::logging::tensorboard::read_dir;
    let flat = |dir: &Path| {
        let mut out = Vec::new();
        for e in read_dir(dir).unwrap() {
            for (tag, v) in e.scalars {
                let wall_clock = WALL_CLOCK.iter().any(|w| tag.ends_with(&format!("/{w}")));
                out.push((e.step, tag, if wall_clock { 0.0 } else { v }));
            }
            out.extend(e.texts.into_iter().map(|(t, x)| (e.step, t, x.len() as f32)));
        }
        out
    };
    let (ea, eb) = (flat(a), flat(b));
    assert!(ea.len() > 10, "too few events: {}", ea.len());
    for (i, (x, y)) in ea.iter().zip(&eb).enumerate() {
        assert_eq!(x, y, "event value {i} differs");
    }
    assert_eq!(ea.len(), eb.len(), "{} event values uninterrupted, {} resumed", ea.len(), eb.len());
}

/// The kill leaves the last row whole (the loop was stalled); tear it as a
/// crash during a write would, to check the resumed run cuts it off.
fn tear_last_row(path: &Path) {
    let mut f = std::fs::OpenOptions::new().append(true).open(path).unwrap();
    f.write_all(b"12345,6,0.5").unwrap();
}

fn check_resume(config: &str, overrides: &[&str], stall_frame: u64, snapshot_frame: u64, files: &[&str]) {
    check_resume_as(config, config, overrides, stall_frame, snapshot_frame, files)
}

/// [`check_resume`] with its temporary folders named `name` (two tests of one job).
fn check_resume_as(
    name: &str,
    config: &str,
    overrides: &[&str],
    stall_frame: u64,
    snapshot_frame: u64,
    files: &[&str],
) {
    let args = |dir: &Path| {
        let mut v: Vec<String> = vec!["--config".into(), config.into()];
        v.extend(overrides.iter().map(|s| s.to_string()));
        v.push(format!("run_dir={}", dir.display()));
        v
    };
    let whole = tmp(&format!("{name}-whole"));
    run_ok(&args(&whole));

    let cut = tmp(&format!("{name}-cut"));
    run_and_kill(&args(&cut), stall_frame);
    assert!(cut.join("resume.safetensors").is_file(), "no snapshot before the kill");
    assert!(!cut.join("done").exists());
    tear_last_row(&cut.join("train.csv"));
    let mut resume = args(&cut);
    resume.push("resume=true".into());

    // A snapshot that does not load stops the resume before any CSV is cut.
    let snap = cut.join("resume.safetensors");
    let good = std::fs::read(&snap).unwrap();
    let before: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(cut.join(f)).unwrap()).collect();
    std::fs::write(&snap, &good[..good.len() / 2]).unwrap();
    let out = bin().args(&resume).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("resume state"), "{}", String::from_utf8_lossy(&out.stderr));
    let after: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(cut.join(f)).unwrap()).collect();
    assert!(before == after, "a failed resume changed the CSVs");
    std::fs::write(&snap, &good).unwrap();

    let out = run_ok(&resume);
    assert!(out.contains(&format!("resuming at frame {snapshot_frame} ")), "{out}");
    assert!(cut.join("done").is_file());
    assert!(!snap.exists(), "a finished run keeps no snapshot");
    assert_same_csvs(&whole, &cut, files);

    // Resuming a finished run does nothing and says so.
    let again = run_ok(&resume);
    assert!(again.contains("nothing to resume"), "{again}");
    assert_same_csvs(&whole, &cut, files);
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&cut);
}

/// A short off-policy run: 1000 frames, evaluations (and snapshots) every 260.
const SMALL_OFF_POLICY: &[&str] = &[
    "seed=3",
    "num_train_frames=1000",
    "eval_every_frames=260",
    "num_eval_episodes=2",
    "pretrain_steps=20",
    "batch_size=16",
    "agent.hidden_dim=16",
    "agent.num_critics=3",
    "utd=2",
    "warmup=200",
    "log_every_frames=100",
    "eval_workers=2",
];

#[test]
fn off_policy_killed_and_resumed_matches_uninterrupted() {
    // Evaluations (and snapshots) every 260 frames: 520 is mid-episode
    // (episodes are 100 frames), so the env is rebuilt from its tape. Killed
    // at 650: rows for frames 521..650 exist and must be redone, not repeated.
    check_resume("off_policy", SMALL_OFF_POLICY, 650, 520, &["train.csv", "eval.csv", "learner.csv", "pretrain.csv"]);
}

#[test]
fn on_policy_killed_and_resumed_matches_uninterrupted() {
    // Rollouts of 70 agent steps (140 frames) cut episodes in the middle;
    // evaluations at rollout boundaries ≥ every 200 frames: 0, 280, 560, 840,
    // 1120. Killed at the rollout starting at frame 700.
    check_resume(
        "on_policy",
        &[
            "seed=2",
            "num_train_frames=1200",
            "rollout_length=70",
            "batch_size=32",
            "pretrain_steps=20",
            "eval_every_frames=200",
            "num_eval_episodes=2",
            "agent.hidden_dim=16",
            "agent.ppo_epochs=2",
            "eval_workers=1",
        ],
        700,
        560,
        &["train.csv", "eval.csv", "ppo.csv", "pretrain.csv"],
    );
}

/// A short PPO run over 5 envs in lockstep: rollouts of 70 steps are 14 per
/// env, so every env's stream is cut mid-episode (episodes are 50 steps).
const SMALL_VEC_PPO: &[&str] = &[
    "seed=4",
    "num_train_frames=1200",
    "rollout_length=70",
    "num_envs=5",
    "batch_size=32",
    "pretrain_steps=20",
    "eval_every_frames=200",
    "num_eval_episodes=2",
    "agent.hidden_dim=16",
    "agent.ppo_epochs=2",
    "eval_workers=1",
];

#[test]
fn vectorised_on_policy_killed_and_resumed_matches_uninterrupted() {
    // As the one-env test, with 5 taped envs (each replayed from its own tape)
    // and two threads stepping them.
    let mut args = SMALL_VEC_PPO.to_vec();
    args.push("env_threads=2");
    let files = ["train.csv", "eval.csv", "ppo.csv", "pretrain.csv"];
    check_resume_as("on_policy-vec", "on_policy", &args, 700, 560, &files);
}

/// `env_threads` is speed only: 1, 2 or 3 threads stepping 5 envs give the
/// same CSVs. 1200 frames = 600 steps: the last rollout is 40 steps, 8 per env.
/// With 7 envs it is 5 per env and 5 envs one more, which the run counts too.
#[test]
fn env_threads_do_not_change_results_and_num_envs_does() {
    let run = |name: &str, extra: &[&str]| {
        let dir = tmp(name);
        let mut args: Vec<String> = vec!["--config".into(), "on_policy".into()];
        args.extend(SMALL_VEC_PPO.iter().map(|s| s.to_string()));
        args.extend(extra.iter().map(|s| s.to_string()));
        args.push(format!("run_dir={}", dir.display()));
        let out = run_ok(&args);
        (dir, out)
    };
    let (one, out) = run("threads-1", &["env_threads=1"]);
    assert!(out.contains("rollout 70 steps (5 envs × 14 steps, env_threads=1)"), "{out}");
    let (two, _) = run("threads-2", &["env_threads=2"]);
    let (three, _) = run("threads-3", &["env_threads=3", "eval_workers=2"]);
    let files = ["train.csv", "eval.csv", "ppo.csv", "pretrain.csv"];
    assert_same_csvs(&one, &two, &files);
    assert_same_csvs(&one, &three, &files);
    // 600 agent steps over 5 envs of 50-step episodes: 10 episodes end, 2 per env,
    // all at once (the envs run in lockstep), at steps 250 and 500.
    let (h, r) = rows(&one.join("train.csv"));
    let step = h.split(',').position(|c| c == "step").unwrap();
    let steps: Vec<&str> = r.iter().map(|row| row[step].as_str()).collect();
    assert_eq!(steps, ["246", "247", "248", "249", "250", "496", "497", "498", "499", "500"]);
    // Episodes that end in one tick share its fps (not frames ÷ the microseconds between rows).
    // (rows() blanks the wall-clock columns: read fps from the file itself.)
    let fps = h.split(',').position(|c| c == "fps").unwrap();
    let text = std::fs::read_to_string(one.join("train.csv")).unwrap();
    let values: Vec<f64> = text.lines().skip(1).map(|l| l.split(',').nth(fps).unwrap().parse().unwrap()).collect();
    for tick in [&values[..5], &values[5..]] {
        assert!(tick.iter().all(|v| v == &tick[0]), "{tick:?}");
    }
    assert!(values[5] > 0.0 && values[5] < 1e5, "fps {values:?}");
    let (_, p) = rows(&one.join("ppo.csv"));
    assert_eq!(p.last().unwrap()[1], "600", "the last, shorter rollout ends the run at step 600");
    // 7 envs: rollouts of 10 steps each, the last (40 steps) 6 for envs 0-4, 5 for envs 5-6.
    let (seven, _) = run("envs-7", &["num_envs=7", "env_threads=2"]);
    let (_, p7) = rows(&seven.join("ppo.csv"));
    assert_eq!(p7.last().unwrap()[1], "600");
    let (_, t7) = rows(&seven.join("train.csv"));
    assert_eq!(t7.len(), 7, "each of 7 envs ends one 50-step episode within its 85 or 86 steps");
    let (_, p1) = rows(&one.join("ppo.csv"));
    assert_ne!(p1, p7, "num_envs changes the data");
    for d in [one, two, three, seven] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A small HER run (no `n_epochs`): epochs of 2 cycles × 2 episodes × 50 steps.
const SMALL_HER: &[&str] = &[
    "seed=5",
    "n_cycles=2",
    "batches_per_cycle=4",
    "batch_size=32",
    "actor_hidden=[16,16]",
    "critic_hidden=[16,16]",
    "num_eval_episodes=2",
];

#[test]
fn her_killed_and_resumed_matches_uninterrupted() {
    // Epochs of 2 cycles × 2 episodes × 50 steps = 200 steps; snapshots after
    // epochs 1 and 2. Killed after the episode ending at step 500 (mid-epoch 3):
    // its train.csv rows are redone from the snapshot at step 400.
    check_resume("her", &[&["n_epochs=4"], SMALL_HER].concat(), 500, 400, &["train.csv", "eval.csv", "learner.csv"]);
}

#[test]
fn ctrl_c_names_the_snapshot_and_hammerlab_resume_continues_the_run() {
    let overrides = ["seed=7", "n_epochs=3", "n_cycles=2", "batches_per_cycle=3", "batch_size=16"]
        .iter()
        .chain(&["actor_hidden=[8]", "critic_hidden=[8]", "num_eval_episodes=1"])
        .map(|s| s.to_string())
        .collect::<Vec<_>>();
    let args = |dir: &Path| {
        let mut v = vec!["--config".to_string(), "her".into()];
        v.extend(overrides.iter().cloned());
        v.push(format!("run_dir={}", dir.display()));
        v
    };
    let whole = tmp("ctrlc-whole");
    run_ok(&args(&whole));
    let cut = tmp("ctrlc-cut");
    let child = stalled(bin().args(args(&cut)).stdout(Stdio::piped()), 300);
    let int = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(int.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let want = format!("a snapshot at frame 200 is there: `hammerlab resume {}` continues from it", cut.display());
    assert!(stdout.contains(&want), "{stdout}");
    let text = run_ok(&["resume".into(), cut.display().to_string()]);
    assert!(text.contains("resuming at frame 200 "), "{text}");
    assert_same_csvs(&whole, &cut, &["train.csv", "eval.csv", "learner.csv"]);
    // Not a run directory: one line.
    let out = bin().args(["resume", "/nonexistent/run"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a run directory"));
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&cut);
}

#[test]
fn resume_refuses_what_it_cannot_continue() {
    // No run_dir: which run?
    let out = bin().args(["--config", "gridworld", "resume=true"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("resume=true needs run_dir="));
    // Not a boolean.
    let out = bin().args(["--config", "gridworld", "resume=maybe", "run_dir=/tmp/x"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("resume=maybe"));
    // A finished run, or one with a snapshot, continues only with its own config.
    let dir = tmp("mismatch");
    let rd = format!("run_dir={}", dir.display());
    run_ok(&["--config".into(), "gridworld".into(), "scenario=1".into(), rd.clone()]);
    let other = ["--config", "gridworld", "scenario=2", &rd, "resume=true"];
    for case in ["finished", "snapshot"] {
        if case == "snapshot" {
            std::fs::remove_file(dir.join("done")).unwrap();
            std::fs::write(dir.join("resume.safetensors"), b"x").unwrap();
        }
        let out = bin().args(other).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{case}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("differs") && err.contains("'scenario'") && err.contains(case), "{case}: {err}");
        assert!(err.contains("the run has scenario=1, this command scenario=2"), "{case}: {err}");
    }
    // Neither: the folder starts over with the new config (and drops no snapshot it has not got).
    std::fs::remove_file(dir.join("resume.safetensors")).unwrap();
    run_ok(&other.map(String::from));
    let cfg = std::fs::read_to_string(dir.join("config.yaml")).unwrap();
    assert!(cfg.contains("scenario: 2") || cfg.contains("scenario: '2'"), "{cfg}");
    // A fresh run (no resume=true) in a folder that holds a run is refused and
    // touches nothing; with overwrite=true it replaces the run, old snapshot included.
    std::fs::write(dir.join("resume.safetensors"), b"x").unwrap();
    let out = bin().args(["--config", "gridworld", "scenario=2", &rd]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(dir.join("resume.safetensors").exists());
    run_ok(&["--config".into(), "gridworld".into(), "scenario=2".into(), rd.clone(), "overwrite=true".into()]);
    assert!(!dir.join("resume.safetensors").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run started before keys with defaults were added (its config.yaml lacks
/// them) is still the same run to `resume=true` with today's config; a key that
/// really differs is still refused.
#[test]
fn keys_added_since_a_run_started_read_as_their_defaults() {
    let dir = tmp("added-keys");
    let args = |extra: &[&str]| {
        let mut v: Vec<String> = ["--config", "on_policy", "num_train_frames=0", "pretrain_steps=0"]
            .iter()
            .chain(&["num_eval_episodes=1", "eval_workers=1"])
            .chain(extra)
            .map(|s| s.to_string())
            .collect();
        v.push(format!("run_dir={}", dir.display()));
        v
    };
    run_ok(&args(&[]));
    let path = dir.join("config.yaml");
    let text = std::fs::read_to_string(&path).unwrap();
    let older: Vec<&str> = text
        .lines()
        .filter(|l| {
            !["num_envs:", "env_threads:", "kl_estimator:", "std_straight_through:"]
                .contains(&l.trim_start().split(' ').next().unwrap())
        })
        .collect();
    assert_eq!(older.len() + 4, text.lines().count(), "{text}");
    std::fs::write(&path, older.join("\n") + "\n").unwrap();
    let out = run_ok(&args(&["resume=true"]));
    assert!(out.contains("nothing to resume"), "{out}");
    let out = bin().args(args(&["resume=true", "num_envs=2"])).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the run has num_envs=1, this command num_envs=2"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rerunning_a_sweep_resumes_its_stopped_job() {
    // A one-job off-policy sweep stopped (SIGTERM to the sweep, forwarded to
    // the job) while the job waits at frame 650; `hammerlab sweep run DIR`
    // then continues the job from its snapshot at 520, and the CSVs equal an
    // uninterrupted run's.
    let overrides = SMALL_OFF_POLICY;
    let whole = tmp("sweep-whole");
    let mut args: Vec<String> = vec!["--config".into(), "off_policy".into()];
    args.extend(overrides.iter().map(|s| s.to_string()));
    let mut single = args.clone();
    single.push(format!("run_dir={}", whole.display()));
    run_ok(&single);

    let dir = tmp("sweep");
    let mut sweep = args.clone();
    sweep.extend(["-m".to_string(), format!("run_dir={}", dir.display())]);
    let mut child = bin()
        .args(&sweep)
        .env("HAMMERLAB_STALL_AT_FRAME", "650")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let job_stderr = || {
        std::fs::read_dir(&dir)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path().join("stderr.txt"))
            .find(|p| p.is_file())
            .and_then(|p| std::fs::read_to_string(p).ok())
            .unwrap_or_default()
    };
    while !job_stderr().contains("HAMMERLAB_STALL_AT_FRAME") {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the sweep ended ({status}) before its job reached frame 650:\n{}", job_stderr());
        }
        assert!(t0.elapsed() < Duration::from_secs(300), "the job did not reach frame 650");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    assert_eq!(child.wait().unwrap().code(), Some(130));

    let out = run_ok(&["sweep".into(), "run".into(), dir.display().to_string()]);
    assert!(out.contains("all 1 job done") || out.contains("done"), "{out}");
    let job = std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.path()).find(|p| p.join("done").is_file()).unwrap();
    let stdout = std::fs::read_to_string(job.join("stdout.txt")).unwrap();
    assert!(stdout.contains("resuming at frame 520 "), "{stdout}");
    assert_same_csvs(&whole, &job, &["train.csv", "eval.csv", "learner.csv", "pretrain.csv"]);
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `eval_workers` is speed only (the summary leaves it out of settings): one
/// or two evaluation workers give the same CSVs for a seed.
#[test]
fn eval_workers_do_not_change_results() {
    let dirs: Vec<_> = ["1", "2"]
        .iter()
        .map(|w| {
            let dir = tmp(&format!("eval-workers-{w}"));
            let mut args: Vec<String> = vec!["--config".into(), "off_policy".into()];
            args.extend(SMALL_OFF_POLICY.iter().filter(|o| !o.starts_with("eval_workers=")).map(|s| s.to_string()));
            args.push(format!("eval_workers={w}"));
            args.push("num_train_frames=520".into());
            args.push(format!("run_dir={}", dir.display()));
            let out = run_ok(&args);
            // Each evaluation is a line of the run's output (above the bar on a terminal).
            for f in [0, 260, 520] {
                assert!(out.contains(&format!("\neval frame {f}: success ")), "{out}");
            }
            dir
        })
        .collect();
    assert_same_csvs(&dirs[0], &dirs[1], &["train.csv", "eval.csv", "learner.csv"]);
    // One unit per column name: episode_length is frames in both files (50 agent steps × action_repeat 2).
    let (eh, er) = rows(&dirs[0].join("eval.csv"));
    assert_eq!(eh, "frame,step,episode,episode_reward,episode_success,episode_length,total_time,eval_time");
    assert!(er.iter().all(|r| r[5] == "100.0"), "{er:?}");
    let (th, tr) = rows(&dirs[0].join("train.csv"));
    let col = th.split(',').position(|c| c == "episode_length").unwrap();
    assert!(tr.iter().all(|r| r[col] == "100"), "{tr:?}");
    for d in dirs {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A small tmpfs mounted for one test, unmounted when dropped (pass or fail).
struct SmallDisk(std::path::PathBuf);

impl SmallDisk {
    /// Needs root (CI and this project's machines run as root).
    fn mount(name: &str, size: &str) -> SmallDisk {
        let dir = tmp(name);
        std::fs::create_dir_all(&dir).unwrap();
        let st = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&dir)
            .status()
            .unwrap();
        assert!(st.success(), "cannot mount a {size} tmpfs on {} (the disk-full test needs root)", dir.display());
        SmallDisk(dir)
    }

    fn grow(&self, size: &str) {
        let st = Command::new("mount").args(["-o", &format!("remount,size={size}")]).arg(&self.0).status().unwrap();
        assert!(st.success());
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Every line of a CSV is a whole row of its header's width.
fn assert_whole_rows(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.is_empty() || text.ends_with('\n'), "{}: a torn last row", path.display());
    let mut lines = text.lines();
    let width = lines.next().map_or(0, |h| h.split(',').count());
    for l in lines {
        assert_eq!(l.split(',').count(), width, "{}: {l}", path.display());
    }
}

#[test]
fn a_full_disk_stops_the_run_with_its_cause_and_loses_nothing() {
    // A CSV on a full disk keeps whole rows only.
    let disk = SmallDisk::mount("full-csv", "8k");
    let path = disk.0.join("t.csv");
    let mut log = hammerlab::logging::CsvLog::create(&path, &["frame", "text"]).unwrap();
    let err = loop {
        if let Err(e) = log.row(&[1i64.into(), "x".repeat(97).into()]) {
            break format!("{e:#}");
        }
    };
    assert!(err.contains("No space left on device") && err.contains("t.csv"), "{err}");
    assert_eq!(std::fs::metadata(&path).unwrap().len(), log.bytes());
    assert_whole_rows(&path);
    drop(log);
    drop(disk);

    // A run whose disk fills up: one line naming the file and ENOSPC, exit 1,
    // whole CSV rows, the last whole snapshot kept (the one being written is
    // never half there), and after space is freed `resume=true` ends with the
    // CSVs of an uninterrupted run.
    let args = |dir: &Path| {
        let mut v: Vec<String> = vec!["--config".into(), "off_policy".into()];
        v.extend(SMALL_OFF_POLICY.iter().map(|s| s.to_string()));
        v.push(format!("run_dir={}", dir.display()));
        v
    };
    let whole = tmp("full-whole");
    run_ok(&args(&whole));
    let disk = SmallDisk::mount("full-run", "400k");
    let cut = disk.0.join("run");
    let out = bin().args(args(&cut)).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("No space left on device") && stderr.contains(&cut.display().to_string()), "{stderr}");
    for f in ["train.csv", "eval.csv", "learner.csv", "pretrain.csv"] {
        assert_whole_rows(&cut.join(f));
    }
    assert!(cut.join("resume.safetensors").is_file(), "the last whole snapshot is kept");
    assert!(!cut.join("resume.tmp").exists(), "a snapshot that did not fit is removed");
    assert!(!cut.join("done").exists());
    disk.grow("20m");
    let mut resume = args(&cut);
    resume.push("resume=true".into());
    let text = run_ok(&resume);
    assert!(text.contains("resuming at frame "), "{text}");
    assert_same_csvs(&whole, &cut, &["train.csv", "eval.csv", "learner.csv", "pretrain.csv"]);
    let _ = std::fs::remove_dir_all(&whole);
}

/// A stopped run continued further: `resume=true` with a larger length key
/// (here HER's `n_epochs`) goes on from the snapshot to the new length, and
/// its CSVs are those of an uninterrupted run of that length. Lowering the
/// length, raising it for a finished run (no snapshot kept), or changing any
/// other key is refused.
#[test]
fn a_stopped_run_resumed_with_a_larger_length_continues_to_it() {
    let args = |dir: &Path, extra: &[&str]| {
        let mut v: Vec<String> = vec!["--config".into(), "her".into()];
        v.extend(SMALL_HER.iter().chain(extra).map(|s| s.to_string()));
        v.push(format!("run_dir={}", dir.display()));
        v
    };
    let whole = tmp("longer-whole");
    run_ok(&args(&whole, &["n_epochs=5"]));
    // 200 env steps an epoch; snapshots after epochs 1 and 2; killed mid-epoch 3 of 3.
    let cut = tmp("longer-cut");
    run_and_kill(&args(&cut, &["n_epochs=3"]), 500);
    assert!(cut.join("resume.safetensors").is_file(), "no snapshot before the kill");
    let refused = |extra: &[&str], want: &str| {
        let mut a = args(&cut, extra);
        a.push("resume=true".into());
        let out = bin().args(&a).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(want), "{extra:?}: {err}");
    };
    refused(&["n_epochs=2"], "n_epochs=2 is below the run's n_epochs=3");
    refused(&["n_epochs=5", "gamma=0.9"], "differs");
    // A thread count may change too (speed only; the run was started with 2 learner threads).
    let mut resume = args(&cut, &["n_epochs=5", "learner_threads=1"]);
    resume.push("resume=true".into());
    let out = run_ok(&resume);
    assert!(out.contains("resuming at frame 400 "), "{out}");
    assert!(cut.join("done").is_file());
    // The CSVs (the event file's config text is the first segment's: n_epochs=3).
    assert_same_rows(&whole, &cut, &["train.csv", "eval.csv", "learner.csv"]);
    // The run's config.yaml now says the new length (`hammerlab resume` reads it).
    let cfg = std::fs::read_to_string(cut.join("config.yaml")).unwrap();
    assert!(cfg.contains("n_epochs: 5"), "{cfg}");
    // Finished: nothing to continue from.
    refused(&["n_epochs=6"], "keeps no snapshot");
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&cut);
}

/// [`a_stopped_run_resumed_with_a_larger_length_continues_to_it`] for the
/// off-policy job's `num_train_frames`: killed at frame 650 of 800 (snapshot
/// at 520), resumed to 1000, it ends as an uninterrupted 1000-frame run.
#[test]
fn an_off_policy_run_resumed_with_more_frames_continues_to_them() {
    let args = |dir: &Path, frames: &str| {
        let mut v: Vec<String> = vec!["--config".into(), "off_policy".into()];
        v.extend(SMALL_OFF_POLICY.iter().filter(|s| !s.starts_with("num_train_frames=")).map(|s| s.to_string()));
        v.push(format!("num_train_frames={frames}"));
        v.push(format!("run_dir={}", dir.display()));
        v
    };
    let whole = tmp("more-frames-whole");
    run_ok(&args(&whole, "1000"));
    let cut = tmp("more-frames-cut");
    run_and_kill(&args(&cut, "800"), 650);
    let mut resume = args(&cut, "1000");
    resume.push("resume=true".into());
    let out = run_ok(&resume);
    assert!(out.contains("resuming at frame 520 "), "{out}");
    // No frame twice, the last evaluation at the new length.
    let (header, eval) = rows(&cut.join("eval.csv"));
    let col = header.split(',').position(|c| c == "frame").unwrap();
    let frames: Vec<u64> = eval.iter().map(|r| r[col].parse().unwrap()).collect();
    assert!(frames.windows(2).all(|w| w[0] < w[1]), "{frames:?}");
    assert_eq!(frames.last(), Some(&1000), "{frames:?}");
    assert_same_rows(&whole, &cut, &["train.csv", "eval.csv", "learner.csv", "pretrain.csv"]);
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&cut);
}

/// `keep_snapshot=true`: a finished run keeps its last snapshot, and a
/// resume with a larger length continues it to the CSVs of a run that long
/// from the start; without it the same resume is refused.
#[test]
fn a_finished_run_that_kept_its_snapshot_continues_to_a_larger_length() {
    let args = |dir: &Path, extra: &[&str]| {
        let mut v: Vec<String> = vec!["--config".into(), "her".into()];
        v.extend(SMALL_HER.iter().chain(extra).map(|s| s.to_string()));
        v.push(format!("run_dir={}", dir.display()));
        v
    };
    let whole = tmp("kept-whole");
    run_ok(&args(&whole, &["n_epochs=3"]));
    let short = tmp("kept-short");
    run_ok(&args(&short, &["n_epochs=2", "keep_snapshot=true"]));
    assert!(short.join("done").is_file() && short.join("resume.safetensors").is_file());
    // The same length again: nothing to do.
    let same = run_ok(&args(&short, &["n_epochs=2", "resume=true"]));
    assert!(same.contains("nothing to resume"), "{same}");
    // From the run's last snapshot (after epoch 1: the last epoch takes none), so epoch 2 is
    // made again, to the same numbers.
    let out = run_ok(&args(&short, &["n_epochs=3", "resume=true"]));
    assert!(out.contains("resuming at frame 200 "), "{out}");
    assert!(short.join("done").is_file());
    assert!(!short.join("resume.safetensors").exists(), "this resume did not ask to keep it");
    assert_same_rows(&whole, &short, &["train.csv", "eval.csv", "learner.csv"]);
    // Without a kept snapshot a finished run is not extended.
    let out = bin().args(args(&short, &["n_epochs=4", "resume=true"])).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("keeps no snapshot") && err.contains("keep_snapshot=true"), "{err}");
    let _ = std::fs::remove_dir_all(&whole);
    let _ = std::fs::remove_dir_all(&short);
}

/// A run started by a test dies with the thread that started it (`common::bin`
/// sets the parent-death signal): a test killed from outside, as cargo-mutants
/// does on a timeout, leaves no run behind, even one stuck where it never
/// looks at its Ctrl-C flag. The run here stalls at frame 300 until killed;
/// the thread that spawned it returns without waiting.
#[test]
fn a_run_dies_with_the_test_thread_that_started_it() {
    let dir = tmp("orphan");
    let mut child = std::thread::spawn(move || {
        let mut cmd = bin();
        cmd.args(["--config", "her", "seed=7", "n_epochs=3", "n_cycles=2", "batches_per_cycle=3"])
            .args(["batch_size=16", "actor_hidden=[8]", "critic_hidden=[8]", "num_eval_episodes=1"])
            .arg(format!("run_dir={}", dir.display()))
            .stdout(Stdio::null());
        stalled(&mut cmd, 300)
    })
    .join()
    .unwrap();
    let t0 = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if t0.elapsed() > Duration::from_secs(20) {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("the run outlived the thread that started it by 20 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(9), "{status}");
}
