//! TensorBoard event files: every number of every CSV of a run is a scalar of
//! the run's event file, at the row's frame, with the same value; the config
//! and the videos are text summaries; `logging.tensorboard=false` writes none.
//! (Resume: `resume.rs` checks that a resumed run's event file equals an
//! uninterrupted run's.)

use crate::common::{bin, tmp};
use hammerlab::logging::tensorboard::{read_dir, Event, LABELS, STEP_BY_STEP};
use std::collections::BTreeMap;
use std::path::Path;

fn run(args: &[&str], dir: &Path) {
    let out = bin().args(args).arg(format!("run_dir={}", dir.display())).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

fn event_files(dir: &Path) -> Vec<std::path::PathBuf> {
    hammerlab::logging::tensorboard::event_files(dir).unwrap()
}

/// (tag, step) → the values logged there, in order.
fn scalars(events: &[Event]) -> BTreeMap<(String, i64), Vec<f32>> {
    let mut m: BTreeMap<(String, i64), Vec<f32>> = BTreeMap::new();
    for e in events {
        for (tag, v) in &e.scalars {
            m.entry((tag.clone(), e.step)).or_default().push(*v);
        }
    }
    m
}


/// What the CSVs of `dir` say the event file must hold: `<csv>/<text cells>/<column>`
/// at the row's `frame` (else its first integer cell).
fn expected_from_csvs(dir: &Path) -> BTreeMap<(String, i64), Vec<f32>> {
    let mut m: BTreeMap<(String, i64), Vec<f32>> = BTreeMap::new();
    let mut csvs: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    csvs.sort();
    assert!(!csvs.is_empty(), "no CSVs in {}", dir.display());
    for path in csvs {
        let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        for (row, line) in lines.enumerate() {
            let owned = hammerlab::logging::csv::fields(line);
            let cells: Vec<&str> = owned.iter().map(String::as_str).collect();
            assert_eq!(cells.len(), header.len(), "{}: row {row}", path.display());
            let is_int = |c: &str| c.parse::<i64>().is_ok();
            let by = if STEP_BY_STEP.contains(&stem.as_str()) { "step" } else { "frame" };
            let step_col = header.iter().position(|c| *c == by).or_else(|| cells.iter().position(|c| is_int(c)));
            let step = step_col.map_or(row as i64, |i| cells[i].parse::<f64>().unwrap() as i64);
            let mut prefix = stem.clone();
            for (col, c) in header.iter().zip(&cells) {
                if LABELS.contains(col) && !c.is_empty() {
                    prefix = format!("{prefix}/{col}={c}");
                }
            }
            for (i, (col, c)) in header.iter().zip(&cells).enumerate() {
                let Ok(v) = c.parse::<f64>() else { continue };
                if Some(i) != step_col && !LABELS.contains(col) {
                    m.entry((format!("{prefix}/{col}"), step)).or_default().push(v as f32);
                }
            }
        }
    }
    m
}

fn assert_events_match_csvs(dir: &Path) -> Vec<Event> {
    let files = event_files(dir);
    assert_eq!(files.len(), 1, "one event file per run: {files:?}");
    let events = read_dir(dir).unwrap();
    assert_eq!(events[0].file_version.as_deref(), Some("brain.Event:2"));
    let got = scalars(&events);
    let want = expected_from_csvs(dir);
    for (k, v) in &want {
        assert_eq!(got.get(k), Some(v), "{k:?}: CSV {v:?}, event file {:?}", got.get(k));
    }
    assert_eq!(got.len(), want.len(), "the event file has scalars the CSVs lack");
    events
}

#[test]
fn every_csv_number_is_a_scalar_at_its_frame() {
    let dir = tmp("tb-off-policy");
    let args = [
        "--config",
        "off_policy",
        "seed=3",
        "num_train_frames=600",
        "eval_every_frames=300",
        "num_eval_episodes=1",
        "pretrain_steps=20",
        "batch_size=16",
        "agent.hidden_dim=16",
        "agent.num_critics=2",
        "warmup=200",
        "log_every_frames=100",
        "eval_workers=1",
        "save_video=true",
    ];
    run(&args, &dir);
    let events = assert_events_match_csvs(&dir);
    let texts: Vec<(i64, &str, &str)> =
        events.iter().flat_map(|e| e.texts.iter().map(move |(t, x)| (e.step, t.as_str(), x.as_str()))).collect();
    // The resolved config, at step 0, as the run directory's config.yaml says it.
    let config = std::fs::read_to_string(dir.join("config.yaml")).unwrap();
    let (_, _, cfg) = texts.iter().find(|(_, t, _)| *t == "config").expect("a config text summary");
    let unindented: String = cfg.lines().map(|l| format!("{}\n", l.strip_prefix("    ").unwrap_or(l))).collect();
    assert_eq!(unindented, config);
    // Every evaluation video by its path, at its evaluation's frame.
    let videos: Vec<(i64, &str)> = texts.iter().filter(|(_, t, _)| *t == "videos").map(|(s, _, x)| (*s, *x)).collect();
    assert_eq!(videos, vec![(0, "videos/eval_0.mp4"), (300, "videos/eval_300.mp4"), (600, "videos/eval_600.mp4")]);
    for (_, v) in &videos {
        assert!(dir.join(v).is_file(), "{v}");
    }
    // Tags in the convention users know; the BC loss is a curve over BC steps.
    let got = scalars(&events);
    let bc_steps: Vec<i64> = got.keys().filter(|(t, _)| t == "pretrain/bc_loss").map(|(_, s)| *s).collect();
    assert_eq!(bc_steps, vec![0, 19], "pretrain rows every 100 BC steps and at the last (20 steps)");
    for tag in ["eval/episode_success", "train/episode_reward", "learner/critic_loss", "pretrain/bc_loss"] {
        assert!(got.keys().any(|(t, _)| t == tag), "no {tag}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn label_columns_split_tags_and_a_run_without_frames_steps_by_its_first_integer() {
    // A2C's eval.csv has one row per episode and a `policy` text column.
    let dir = tmp("tb-a2c");
    run(&["--config", "a2c", "episodes=6", "batch_size=50", "buffer_size=100", "test_episodes=2"], &dir);
    let events = assert_events_match_csvs(&dir);
    let got = scalars(&events);
    assert!(got.keys().any(|(t, _)| t == "eval/policy=greedy/episode_reward"), "{:?}", got.keys().collect::<Vec<_>>());
    let _ = std::fs::remove_dir_all(&dir);
    // The CS224R gridworld evaluates per scenario: one series each.
    let dir = tmp("tb-gridworld");
    run(&["--config", "gridworld"], &dir);
    let got = scalars(&assert_events_match_csvs(&dir));
    for tag in ["eval/scenario=1/episode_reward", "eval/scenario=2/episode_reward", "train/scenario=1/epsilon"] {
        assert!(got.keys().any(|(t, _)| t == tag), "no {tag}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    // Policy iteration's CSVs have no frame: the iteration is the step.
    let dir = tmp("tb-pi");
    run(&["--config", "policy_iteration"], &dir);
    assert_events_match_csvs(&dir);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn logging_tensorboard_false_writes_no_event_file() {
    let dir = tmp("tb-off");
    run(&["--config", "gridworld", "logging.tensorboard=false"], &dir);
    assert!(dir.join("done").is_file());
    assert!(event_files(&dir).is_empty());
    let _ = std::fs::remove_dir_all(&dir);
    // A bad value is one line, and the option reaches every job of a sweep.
    let out = bin().args(["--config", "gridworld", "logging.tensorboard=maybe"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("logging.tensorboard=maybe: expected true or false"));
    let out = bin()
        .args(["--config", "gridworld", "-m", "seed=1,2", "logging.tensorboard=false", "--print-config"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(String::from_utf8_lossy(&out.stdout).matches("logging.tensorboard=false").count(), 2);
}

#[test]
fn a_run_that_starts_over_leaves_no_older_event_file() {
    // Gridworld keeps no snapshot: `resume=true` (what every sweep re-run
    // passes) starts it over, CSVs recreated; the event file must be too.
    let dir = tmp("tb-restart");
    run(&["--config", "gridworld", "scenario=1"], &dir);
    // As if stopped before the end (a finished run is left alone by resume=true).
    std::fs::remove_file(dir.join("done")).unwrap();
    assert_eq!(event_files(&dir).len(), 1);
    std::thread::sleep(std::time::Duration::from_millis(1100)); // another second in the new file's name
    run(&["--config", "gridworld", "scenario=1", "resume=true"], &dir);
    let events = assert_events_match_csvs(&dir);
    assert_eq!(events.iter().filter(|e| e.texts.iter().any(|(t, _)| t == "config")).count(), 1);
    let _ = std::fs::remove_dir_all(&dir);
}
