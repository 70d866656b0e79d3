//! Summary and plot on synthetic run directories with hand-computed numbers.
//!
//! Two settings differ in `agent.num_critics` (and in their seeds):
//! num_critics=2 has 3 finished seeds, num_critics=10 has 4 seeds of which
//! one is still running. A gridworld run (another eval.csv schema) and a
//! folder without eval.csv sit beside them and must be passed over.

use hammerlab_analysis::{runs, summary};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh folder under the system temp dir, removed on drop. (Not the
/// tempfile crate: as a dev-dependency it switches on `bitflags/std`, which
/// would make `cargo test` rebuild polars-core and everything above it.)
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("hl-analysis-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const EVAL_HEADER: &str = "frame,step,episode,episode_reward,episode_success,episode_length,eval_total_time";

struct Seed {
    seed: u64,
    success: &'static [f64],
    done: Option<f64>,
}

/// num_critics=2: finals 1.0, 0.8, 0.9 (mean 0.9, std 0.1, IQM 0.9); ≥ 0.9 first
/// at 20000 and 10000 (mean 15000, 2 of 3); wall 100, 110, 120 s (mean 110).
const TWO: &[Seed] = &[
    Seed { seed: 0, success: &[0.0, 0.5, 0.9, 1.0], done: Some(100.0) },
    Seed { seed: 1, success: &[0.0, 0.3, 0.6, 0.8], done: Some(110.0) },
    Seed { seed: 2, success: &[0.0, 0.9, 0.9, 0.9], done: Some(120.0) },
];

/// num_critics=10: finals 0.4, 0.6, 1.0, 0.2: mean 0.55, std sqrt(0.35/3),
/// IQM (scipy trim_mean 0.25: drop 0.2 and 1.0) 0.5; ≥ 0.9 first at 10000
/// (1 of 4); wall 200, 210, 220 and, unfinished, max(train total_time 55.5,
/// eval_total_time 30) = 55.5, mean 171.375.
const TEN: &[Seed] = &[
    Seed { seed: 0, success: &[0.0, 0.2, 0.4], done: Some(200.0) },
    Seed { seed: 1, success: &[0.1, 0.5, 0.6], done: Some(210.0) },
    Seed { seed: 2, success: &[0.0, 0.95, 1.0], done: Some(220.0) },
    Seed { seed: 3, success: &[0.0, 0.1, 0.2], done: None },
];

fn write_run(root: &Path, job: usize, critics: u32, s: &Seed) {
    let dir =
        root.join(format!("off_policy/multirun/20260101-000000/{job}_agent.num_critics={critics},seed={}", s.seed));
    std::fs::create_dir_all(&dir).unwrap();
    let config = format!(
        "job: off_policy\nseed: {}\nutd: 1\nagent:\n  num_critics: {critics}\n  lr: 0.0003\nenv:\n  name: hammer\n  seed: {}\n",
        s.seed,
        s.seed + 100
    );
    std::fs::write(dir.join("config.yaml"), config).unwrap();
    let mut eval = format!("{EVAL_HEADER}\n");
    for (i, v) in s.success.iter().enumerate() {
        let frame = i * 10_000;
        eval.push_str(&format!("{frame},{},{},{},{v},100,{}\n", frame / 2, i * 10, v * 10.0, 10 * (i + 1)));
    }
    std::fs::write(dir.join("eval.csv"), eval).unwrap();
    std::fs::write(
        dir.join("train.csv"),
        "frame,step,episode,episode_reward,episode_length,fps,total_time,buffer_size\n0,0,0,0.0,100,0,1.0,0\n20000,10000,200,3.0,100,400,55.5,20000\n",
    )
    .unwrap();
    if let Some(w) = s.done {
        std::fs::write(dir.join("done"), format!("wall_time_s: {w:.3}\n")).unwrap();
    }
}

fn fixture(name: &str) -> TempDir {
    let tmp = TempDir::new(name);
    let root = tmp.path();
    let mut job = 0;
    for (critics, seeds) in [(2, TWO), (10, TEN)] {
        for s in seeds {
            write_run(root, job, critics, s);
            job += 1;
        }
    }
    let grid = root.join("gridworld/20260101-000000");
    std::fs::create_dir_all(&grid).unwrap();
    std::fs::write(grid.join("config.yaml"), "job: gridworld\nseed: 0\nscenario: all\n").unwrap();
    std::fs::write(grid.join("eval.csv"), "scenario,frame,step,outcome,episode_reward\n1,0,0,goal_1,3\n").unwrap();
    let not_a_run = root.join("off_policy/20260101-000001_utd=5");
    std::fs::create_dir_all(&not_a_run).unwrap();
    std::fs::write(not_a_run.join("config.yaml"), "job: off_policy\nutd: 5\n").unwrap();
    tmp
}

fn close(a: f64, b: f64) {
    assert!((a - b).abs() < 1e-9, "{a} != {b}");
}

#[test]
fn summary_values() {
    let tmp = fixture("values");
    let loaded = runs::load(tmp.path(), "episode_success").unwrap();
    assert_eq!(loaded.runs.len(), 7);
    assert_eq!(loaded.skipped.len(), 1, "{:?}", loaded.skipped);
    assert!(loaded.skipped[0].0.ends_with("gridworld/20260101-000000"));

    let (keys, settings) = runs::group(loaded.runs, &[]);
    // `seed` and `env.seed` differ too, but seeds never form settings.
    assert_eq!(keys, ["agent.num_critics"]);
    let names: Vec<&str> = settings.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["agent.num_critics=2", "agent.num_critics=10"]);

    let rows = summary::summarize(&settings, 0.9);
    let (a, b) = (&rows[0], &rows[1]);
    assert_eq!((a.seeds, a.reached, a.finished), (3, 2, 3));
    close(a.final_frame, 30_000.0);
    close(a.final_mean, 0.9);
    close(a.final_std.unwrap(), 0.1);
    close(a.final_iqm, 0.9);
    close(a.frames_to_threshold.unwrap(), 15_000.0);
    close(a.wall_time_s.unwrap(), 110.0);

    assert_eq!((b.seeds, b.reached, b.finished), (4, 1, 3));
    close(b.final_frame, 20_000.0);
    close(b.final_mean, 0.55);
    close(b.final_std.unwrap(), (0.35f64 / 3.0).sqrt());
    close(b.final_iqm, 0.5);
    close(b.frames_to_threshold.unwrap(), 10_000.0);
    close(b.wall_time_s.unwrap(), 171.375);

    // A threshold nobody reaches.
    let none = summary::summarize(&settings, 1.5);
    assert_eq!((none[0].frames_to_threshold, none[0].reached), (None, 0));

    // The 95 % bootstrap interval of the mean lies within the finals and around
    // the mean, is the same on every call (fixed seed), and a bar counts seeds.
    let (lo, hi) = a.final_ci.unwrap();
    assert!(0.8 <= lo && lo < 0.9 && 0.9 < hi && hi <= 1.0, "{lo} {hi}");
    assert_eq!(summary::summarize(&settings, 0.9)[0].final_ci, a.final_ci);
    let with_bar = summary::summarize_with(&settings, 0.9, Some(0.85));
    assert_eq!(with_bar[0].at_bar, Some((0.85, 2)));
    let table = summary::format_table(&with_bar, "episode_success", 0.9);
    assert!(table.contains("95 % CI") && table.contains("final ≥0.85") && table.contains("2/3"), "{table}");
    assert!(a.at_bar.is_none());
}

#[test]
fn summary_cli_writes_csv() {
    let tmp = fixture("csv");
    let out = tmp.path().join("summary.csv");
    let res = Command::new(env!("CARGO_BIN_EXE_hammerlab-analysis"))
        .args(["summary".as_ref(), tmp.path().as_os_str(), "--csv".as_ref(), out.as_os_str()])
        .args(["--metric", "episode_success"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(res.status.success(), "{stdout}{}", String::from_utf8_lossy(&res.stderr));
    assert!(stdout.contains("7 runs in 2 settings"), "{stdout}");
    assert!(stdout.contains("0.900 ± 0.100"), "{stdout}");
    assert!(String::from_utf8_lossy(&res.stderr).contains("skipped"));

    let df = runs::read_csv(&out).unwrap();
    assert_eq!(df.height(), 2);
    let names = runs::column_names(&df);
    assert_eq!(
        names,
        [
            "setting",
            "seeds",
            "final_frame",
            "final_episode_success_mean",
            "final_episode_success_std",
            "final_episode_success_iqm",
            "final_episode_success_ci_lo",
            "final_episode_success_ci_hi",
            "at_or_above_bar",
            "frames_to_threshold",
            "reached_threshold",
            "wall_time_s",
            "finished"
        ]
    );
    let iqm = df.column("final_episode_success_iqm").unwrap().f64().unwrap().get(1).unwrap();
    close(iqm, 0.5);
    let setting = df.column("setting").unwrap().str().unwrap().get(1).unwrap().to_string();
    assert_eq!(setting, "agent.num_critics=10");
}

#[test]
fn plot_writes_a_drawn_png() {
    let tmp = fixture("plot");
    let res = Command::new(env!("CARGO_BIN_EXE_hammerlab-analysis"))
        .args(["plot".as_ref(), tmp.path().as_os_str(), "--size".as_ref(), "800".as_ref(), "500".as_ref()])
        .output()
        .unwrap();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    let path = tmp.path().join("curves.png");
    if let Ok(keep) = std::env::var("HAMMERLAB_KEEP_PLOT") {
        std::fs::copy(&path, keep).unwrap();
    }

    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (800, 500));
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let pixels: Vec<&[u8]> = buf[..info.buffer_size()].chunks(3).collect();
    let white = pixels.iter().filter(|p| p == &&[255u8, 255, 255]).count();
    assert!(white < pixels.len() * 98 / 100, "almost blank: {white} of {} white", pixels.len());
    // Both settings' line colours (tableau blue and orange) are drawn.
    for rgb in [[31u8, 119, 180], [255, 127, 14]] {
        let n = pixels.iter().filter(|p| **p == rgb).count();
        assert!(n > 200, "colour {rgb:?}: {n} pixels");
        // The legend sits below the chart (two rows of 24 px, 16 px margin: the
        // bottom 64 px), where no curve is drawn: each colour's swatch is there.
        let w = info.width as usize;
        let below = pixels[(info.height as usize - 64) * w..].iter().filter(|p| **p == rgb).count();
        assert!(below >= 30, "colour {rgb:?}: {below} legend pixels at the bottom");
    }
}

#[test]
fn only_filters_runs_and_names_a_filter_that_matches_nothing() {
    let tmp = fixture("only");
    let loaded = runs::load(tmp.path(), "episode_success").unwrap();
    let f = runs::parse_filters(&["agent.num_critics=10".to_string()]).unwrap();
    let kept = runs::filter(loaded.runs, &f).unwrap();
    assert_eq!(kept.len(), 4);
    assert!(kept.iter().all(|r| r.config["agent.num_critics"] == "10"));
    // Numbers match as numbers: 10.0 and 1e1 are the runs' 10.
    for v in ["10.0", "1e1"] {
        let f = runs::parse_filters(&[format!("agent.num_critics={v}")]).unwrap();
        let loaded = runs::load(tmp.path(), "episode_success").unwrap();
        assert_eq!(runs::filter(loaded.runs, &f).unwrap().len(), 4, "{v}");
    }

    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_hammerlab-analysis"))
            .arg("summary")
            .arg(tmp.path())
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).to_string(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let (code, stdout, _) = run(&["--only", "agent.num_critics=2"]);
    assert_eq!(code, Some(0));
    assert!(stdout.contains("3 runs in 1 setting"), "{stdout}");
    let (code, _, stderr) = run(&["--only", "agent.num_critics=3"]);
    assert_eq!(code, Some(1));
    assert!(stderr.contains("agent.num_critics=3") && stderr.contains("values: 10, 2"), "{stderr}");
    let (code, _, stderr) = run(&["--only", "agent.num_critic=2"]);
    assert_eq!(code, Some(1));
    assert!(stderr.contains("no run has the key 'agent.num_critic'"), "{stderr}");
    // Each filter matches some run, no run matches both: named, not "0 runs".
    let (code, _, stderr) = run(&["--only", "agent.num_critics=2", "--only", "seed=3"]);
    assert_eq!(code, Some(1));
    assert!(
        stderr.contains("agent.num_critics=2 --only seed=3") && stderr.contains("no run matches them all"),
        "{stderr}"
    );
    let (code, _, stderr) = run(&["--only", "num_critics"]);
    assert_eq!(code, Some(1));
    assert!(stderr.contains("expected KEY=VALUE"), "{stderr}");
}

/// `--file train.csv --x episode`: per-episode curves of jobs without an eval schedule.
#[test]
fn another_file_and_x_column() {
    let tmp = TempDir::new("file-x");
    for (seed, returns) in [(1u64, [10.0, 150.0, 200.0]), (2, [20.0, 50.0, 120.0])] {
        let dir = tmp.path().join(format!("run{seed}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("config.yaml"), format!("job: a2c\nseed: {seed}\ngamma: 0.6\n")).unwrap();
        let mut csv = String::from("frame,step,episode,episode_reward\n");
        for (k, r) in returns.iter().enumerate() {
            csv.push_str(&format!("{},{},{k},{r}\n", 100 * (k + 1) + seed as usize, 100 * (k + 1)));
        }
        std::fs::write(dir.join("train.csv"), csv).unwrap();
    }
    let source = runs::Source { file: "train.csv".into(), x: "episode".into() };
    let loaded = runs::load_from(tmp.path(), "episode_reward", &source).unwrap();
    assert_eq!(loaded.runs.len(), 2, "{:?}", loaded.skipped);
    assert!(loaded.runs.iter().all(|r| r.frames == vec![0.0, 1.0, 2.0]), "x is the episode column");
    // Without eval.csv the default source finds no run.
    assert!(runs::load(tmp.path(), "episode_reward").unwrap().runs.is_empty());
    let (_, settings) = runs::group(loaded.runs, &[]);
    let rows = summary::summarize(&settings, 100.0);
    assert_eq!(rows[0].final_mean, 160.0);
    assert_eq!(rows[0].frames_to_threshold, Some(1.5), "episodes 1 and 2 first reach 100");
    let table = summary::format_table_by(&rows, "episode_reward", 100.0, "episode");
    assert!(table.contains("episodes to ≥100") && table.contains("final episode "), "{table}");
}

#[test]
fn a_misspelt_metric_names_the_missing_column_and_the_closest_one() {
    let tmp = fixture("typo");
    let res = Command::new(env!("CARGO_BIN_EXE_hammerlab-analysis"))
        .args(["summary".as_ref(), tmp.path().as_os_str(), "--metric".as_ref(), "episode_sucess".as_ref()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success());
    assert!(err.contains("has no 'episode_sucess' column; did you mean --metric episode_success?"), "{err}");
    assert!(!err.contains("'frame' and"), "only the missing column is named: {err}");
    assert_eq!(runs::closest("episode_rewrd", &["frame".into(), "episode_reward".into()]), Some("episode_reward"));
    assert_eq!(runs::closest("zzz", &["frame".into(), "episode_reward".into()]), None);
}

/// Without --metric each job is summarised by its own: success where the CSV
/// has it, else the return (the CS224R gridworld, whose eval.csv has one
/// row per scenario: a series each); "frames to ≥" only for a rate.
#[test]
fn the_default_metric_follows_the_job() {
    let tmp = fixture("default-metric");
    let res = Command::new(env!("CARGO_BIN_EXE_hammerlab-analysis")).arg("summary").arg(tmp.path()).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&res.stdout), String::from_utf8_lossy(&res.stderr));
    assert!(res.status.success(), "{stderr}");
    assert!(stdout.contains("8 runs in 3 settings"), "{stdout}");
    let (grid, hammer) = stdout.split_once("episode_success:").expect("a table per metric");
    assert!(hammer.contains("final episode_success") && hammer.contains("frames to ≥0.9"), "{stdout}");
    assert!(grid.contains("final episode_reward") && !grid.contains("frames to"), "{stdout}");
    assert!(grid.contains("episode_reward:") && grid.contains("job=gridworld "), "{stdout}");
    assert!(!stderr.contains("skipped"), "{stderr}");
    // An explicit metric the gridworld lacks: skipped, naming only that column.
    let res = Command::new(env!("CARGO_BIN_EXE_hammerlab-analysis"))
        .args(["summary".as_ref(), tmp.path().as_os_str(), "--metric".as_ref(), "episode_success".as_ref()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(stderr.contains("eval.csv has no 'episode_success' column; choose the metric with --metric"), "{stderr}");
    // The usage names the command users type.
    let res = Command::new(env!("CARGO_BIN_EXE_hammerlab-analysis")).args(["summary", "--help"]).output().unwrap();
    assert!(String::from_utf8_lossy(&res.stdout).contains("Usage: hammerlab summary"));
}

/// Per-episode rows at one frame are one point (their mean); a label column
/// (`policy`) makes a series of each value.
#[test]
fn label_columns_split_series_and_rows_at_one_frame_are_averaged() {
    let tmp = TempDir::new("labels");
    let dir = tmp.path().join("a2c/run1");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("config.yaml"), "job: a2c\nseed: 1\n").unwrap();
    let csv = "frame,step,policy,episode,episode_reward,episode_length,episode_success\n\
               100,100,greedy,0,10.0,10,0\n100,100,greedy,1,30.0,30,1\n100,100,sampled,0,5.0,5,0\n\
               200,200,greedy,0,50.0,50,1\n200,200,greedy,1,70.0,70,1\n200,200,sampled,0,9.0,9,0\n";
    std::fs::write(dir.join("eval.csv"), csv).unwrap();
    let loaded = runs::load_with(tmp.path(), None, &runs::Source::default()).unwrap();
    assert_eq!(loaded.runs.len(), 2);
    let greedy = loaded.runs.iter().find(|r| r.config["eval.policy"] == "greedy").unwrap();
    assert_eq!((greedy.metric.as_str(), greedy.frames.clone(), greedy.values.clone()), ("episode_success", vec![100.0, 200.0], vec![0.5, 1.0]));
    let sampled = loaded.runs.iter().find(|r| r.config["eval.policy"] == "sampled").unwrap();
    assert_eq!(sampled.values, vec![0.0, 0.0]);
}

/// Keys that only change speed (eval_workers, learner threads) do not split
/// settings unless --group-by names them; a seed run twice is a warning.
#[test]
fn compute_only_keys_are_not_settings_and_repeated_seeds_are_named() {
    let tmp = TempDir::new("compute-only");
    for (i, (workers, seed)) in [(1, 1), (2, 1), (2, 2)].iter().enumerate() {
        let dir = tmp.path().join(format!("run{i}"));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("config.yaml"), format!("job: off_policy\nseed: {seed}\neval_workers: {workers}\n")).unwrap();
        std::fs::write(dir.join("eval.csv"), format!("{EVAL_HEADER}\n0,0,0,0.0,0.5,100,1.0\n")).unwrap();
    }
    let run = |extra: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_hammerlab-analysis")).arg("summary").arg(tmp.path()).args(extra).output().unwrap();
        (String::from_utf8_lossy(&out.stdout).to_string(), String::from_utf8_lossy(&out.stderr).to_string())
    };
    let (stdout, stderr) = run(&[]);
    assert!(stdout.contains("3 runs in 1 setting below") && stdout.contains("grouped by nothing but seeds"), "{stdout}");
    assert!(stderr.contains("warning: setting 'all' has 2 runs with seed=1"), "{stderr}");
    let (stdout, stderr) = run(&["--group-by", "eval_workers"]);
    assert!(stdout.contains("3 runs in 2 settings") && stdout.contains("eval_workers=2"), "{stdout}");
    assert!(!stderr.contains("warning"), "{stderr}");
    // --group-by names only a key left out by default, and not one --ignore drops.
    let (_, stderr) = run(&["--group-by", "seed"]);
    assert!(stderr.contains("--group-by seed: only the keys left out by default"), "{stderr}");
    let (_, stderr) = run(&["--group-by", "eval_workers", "--ignore", "eval_workers"]);
    assert!(stderr.contains("contradict"), "{stderr}");
}

/// Each CSV of `root`'s runs replaced by its gzipped copy (`X.csv` -> `X.csv.gz`).
fn gzip_csvs(dir: &Path) {
    use std::io::Write;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            gzip_csvs(&path);
        } else if path.extension().is_some_and(|e| e == "csv") {
            let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
            gz.write_all(&std::fs::read(&path).unwrap()).unwrap();
            std::fs::write(format!("{}.gz", path.display()), gz.finish().unwrap()).unwrap();
            std::fs::remove_file(&path).unwrap();
        }
    }
}

/// A run's fields, its path relative to `root`.
fn comparable(root: &Path, runs: &[runs::Run]) -> Vec<String> {
    runs.iter()
        .map(|r| {
            let rel = r.path.strip_prefix(root).unwrap();
            format!("{rel:?} {} {:?} {:?} {:?} {:?} {}", r.metric, r.config, r.frames, r.values, r.wall_time_s, r.finished)
        })
        .collect()
}

/// `summary` on `dir` with `args`: (exit code, stdout with `dir` written as DIR, stderr).
fn summary_cli(dir: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_hammerlab-analysis")).arg("summary").arg(dir).args(args).output().unwrap();
    let d = dir.display().to_string();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).replace(&d, "DIR"),
        String::from_utf8_lossy(&out.stderr).replace(&d, "DIR"),
    )
}

/// Committed reference runs keep their CSVs gzipped (`gzip -9n`): every run
/// directory reads the same from `eval.csv.gz` and `train.csv.gz` (the
/// unfinished run's wall time comes from train.csv's total_time) as from the
/// plain files.
#[test]
fn gzipped_csvs_read_as_the_plain_ones() {
    let plain = fixture("gz-plain");
    let gz = fixture("gz");
    gzip_csvs(gz.path());
    assert!(!gz.path().join("gridworld/20260101-000000/eval.csv").exists());
    assert!(gz.path().join("gridworld/20260101-000000/eval.csv.gz").is_file());

    let dirs = |root: &Path| -> Vec<PathBuf> {
        runs::find_run_dirs(root).unwrap().iter().map(|d| d.strip_prefix(root).unwrap().to_path_buf()).collect()
    };
    assert_eq!(dirs(gz.path()).len(), 8);
    assert_eq!(dirs(gz.path()), dirs(plain.path()));

    for metric in [Some("episode_success"), None] {
        let a = runs::load_with(plain.path(), metric, &runs::Source::default()).unwrap();
        let b = runs::load_with(gz.path(), metric, &runs::Source::default()).unwrap();
        assert_eq!(a.runs.len(), if metric.is_some() { 7 } else { 8 });
        assert_eq!(comparable(gz.path(), &b.runs), comparable(plain.path(), &a.runs));
        assert_eq!(b.skipped.len(), a.skipped.len());
    }
    // Named with its .gz (--file eval.csv.gz): label keys still say `eval.` (eval.scenario).
    let named = runs::Source { file: "eval.csv.gz".into(), x: "frame".into() };
    let b = runs::load_with(gz.path(), None, &named).unwrap();
    let a = runs::load_with(plain.path(), None, &runs::Source::default()).unwrap();
    assert!(b.runs.iter().any(|r| r.config.contains_key("eval.scenario")));
    assert_eq!(comparable(gz.path(), &b.runs), comparable(plain.path(), &a.runs));
    // train.csv as the source (--file train.csv) finds train.csv.gz.
    let train = runs::Source { file: "train.csv".into(), x: "episode".into() };
    let a = runs::load_from(plain.path(), "episode_reward", &train).unwrap();
    let b = runs::load_from(gz.path(), "episode_reward", &train).unwrap();
    assert_eq!(b.runs.len(), 7);
    assert_eq!(comparable(gz.path(), &b.runs), comparable(plain.path(), &a.runs));

    // The command's table, and its --csv, are the same.
    for args in [&["--metric", "episode_success"][..], &[], &["--file", "train.csv", "--x", "episode"]] {
        let want = summary_cli(plain.path(), args);
        assert_eq!(want.0, Some(0), "{args:?}: {}", want.2);
        assert_eq!(summary_cli(gz.path(), args), want, "{args:?}");
    }
    let (a, b) = (plain.path().join("table.csv"), gz.path().join("table.csv"));
    assert_eq!(summary_cli(plain.path(), &["--metric", "episode_success", "--csv", a.to_str().unwrap()]).0, Some(0));
    assert_eq!(summary_cli(gz.path(), &["--metric", "episode_success", "--csv", b.to_str().unwrap()]).0, Some(0));
    assert_eq!(std::fs::read(&b).unwrap(), std::fs::read(&a).unwrap());
    assert!(String::from_utf8_lossy(&std::fs::read(&a).unwrap()).contains("171.375"), "the unfinished run's wall time is read");
}

/// Where both exist the plain CSV is read; a corrupt or truncated `.gz` is a
/// one-line error naming it.
#[test]
fn a_plain_csv_wins_over_its_gz_and_a_corrupt_gz_is_named() {
    let tmp = TempDir::new("gz-corrupt");
    let dir = tmp.path().join("run");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("config.yaml"), "job: off_policy\nseed: 0\n").unwrap();
    std::fs::write(dir.join("eval.csv"), format!("{EVAL_HEADER}\n0,0,0,0.0,0.25,100,1.0\n")).unwrap();
    let other = TempDir::new("gz-other");
    std::fs::create_dir_all(other.path().join("run")).unwrap();
    std::fs::write(other.path().join("run/eval.csv"), format!("{EVAL_HEADER}\n0,0,0,0.0,0.75,100,1.0\n")).unwrap();
    gzip_csvs(other.path());
    let gz = std::fs::read(other.path().join("run/eval.csv.gz")).unwrap();
    std::fs::write(dir.join("eval.csv.gz"), &gz).unwrap();
    let loaded = runs::load(tmp.path(), "episode_success").unwrap();
    assert_eq!(loaded.runs.len(), 1);
    assert_eq!(loaded.runs[0].values, vec![0.25], "eval.csv, not eval.csv.gz");
    std::fs::remove_file(dir.join("eval.csv")).unwrap();
    assert_eq!(runs::load(tmp.path(), "episode_success").unwrap().runs[0].values, vec![0.75], "eval.csv.gz");

    let path = "DIR/run/eval.csv.gz";
    for (what, bytes) in [("not gzip", b"frame,step\n1,2\n".to_vec()), ("truncated", gz[..gz.len() - 6].to_vec())] {
        std::fs::write(dir.join("eval.csv.gz"), bytes).unwrap();
        let (code, _, stderr) = summary_cli(tmp.path(), &[]);
        assert_eq!(code, Some(1), "{what}");
        assert_eq!(stderr.lines().count(), 1, "{what}: {stderr}");
        assert!(stderr.starts_with("hammerlab: ") && stderr.contains(path) && stderr.contains("not a valid gzip file"), "{what}: {stderr}");
    }
}

/// Runs of 13 settings that differ in six keys with long values (as a folder
/// of MPC weight sweeps): their full names make a table row of ~300 characters.
fn long_settings(tmp: &TempDir) {
    for k in 0..13u32 {
        let dir = tmp.path().join(format!("mpc/{k}"));
        std::fs::create_dir_all(&dir).unwrap();
        let w: Vec<String> = (0..12).map(|i| format!("{}.{}", k + i, k)).collect();
        let config = format!(
            "job: off_policy\nseed: 1\ncost:\n  weights_of_every_residual_term: [{}]\nplanner:\n  horizon_seconds: {}\n  \
             number_of_samples: {}\n  noise_standard_deviation: 0.{k}\n  interpolation_kind: spline_{k}\ntask: quadruped_{k}\n",
            w.join(", "),
            1.0 + f64::from(k) / 8.0,
            64 + k
        );
        std::fs::write(dir.join("config.yaml"), config).unwrap();
        let eval = format!("{EVAL_HEADER}\n0,0,0,0.0,0.{k},100,1\n1000,500,5,1.0,0.{k},100,2\n");
        std::fs::write(dir.join("eval.csv"), eval).unwrap();
    }
}

#[test]
fn the_summary_of_long_settings_stays_within_160_characters_and_loses_no_key() {
    let tmp = TempDir::new("long-settings");
    long_settings(&tmp);
    let res = Command::new(env!("CARGO_BIN_EXE_hammerlab-analysis")).arg("summary").arg(tmp.path()).output().unwrap();
    let text = String::from_utf8_lossy(&res.stdout);
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    // The first line too: it names the keys that fit and counts the others.
    for l in text.lines() {
        assert!(l.chars().count() <= summary::MAX_WIDTH, "{} characters: {l}", l.chars().count());
    }
    assert!(text.lines().next().unwrap().contains(" keys)"), "{text}");
    // Rows by label, and the key below names every setting in full (wrapped lines joined).
    assert!(text.lines().any(|l| l.starts_with("S13 ")), "{text}");
    let joined: String = text.lines().map(str::trim).collect();
    for k in 0..13 {
        assert!(joined.contains(&format!("task=quadruped_{k}")), "setting {k} missing:\n{text}");
        assert!(joined.contains(&format!("planner.interpolation_kind=spline_{k}")), "setting {k} missing:\n{text}");
    }
}

/// A folder of runs of two tasks differs in every task key: the legend tells
/// the settings apart by the fewest keys (here the weights and the task), not
/// by all of them.
#[test]
fn long_legend_labels_keep_the_fewest_keys_that_tell_settings_apart() {
    use hammerlab_analysis::plot::fewest_keys;
    let hand = "task.model=hand.xml,task.samples=10,task.sigma=0.1,task.name=hand";
    let quad = "task.model=quadruped.xml,task.samples=30,task.sigma=0.3,task.name=quadruped";
    let names: Vec<String> = vec![
        format!("cost.w=[20, 3],{hand}"),
        format!("cost.w=[0, 1],{hand}"),
        format!("cost.w=[20, 3],{quad}"),
        format!("cost.w=[1, 5],{quad}"),
    ];
    let short = fewest_keys(&names);
    assert_eq!(
        short,
        vec![
            "cost.w=[20, 3],task.model=hand.xml",
            "cost.w=[0, 1],task.model=hand.xml",
            "cost.w=[20, 3],task.model=quadruped.xml",
            "cost.w=[1, 5],task.model=quadruped.xml",
        ]
    );
    // Settings one key tells apart keep that key alone.
    assert_eq!(fewest_keys(&["a=1,b=2".into(), "a=2,b=2".into()]), vec!["a=1", "a=2"]);
}
