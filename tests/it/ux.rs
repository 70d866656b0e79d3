//! What a user sees: the last progress line, Ctrl-C during an evaluation,
//! `trace` into a closed pipe and with a picture, `hammerlab eval`'s own CSV.

use crate::common::{bin, tmp};

use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// Every CSV in `dir`: a header and rows of as many fields (whole rows only).
fn assert_whole_csvs(dir: &Path) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "csv") {
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(text.ends_with('\n'), "{}: a cut last row", path.display());
            let mut lines = text.lines();
            let n = lines.next().unwrap_or_default().split(',').count();
            for l in lines {
                assert_eq!(l.split(',').count(), n, "{}: row '{l}'", path.display());
            }
        }
    }
}

#[test]
fn a_finished_runs_last_plain_line_says_100_percent() {
    // 1000 steps: the bar moves every 256, so its last move is at 768.
    let dir = tmp("dqn-100");
    let out = bin()
        .args(["--config", "dqn", "num_train_steps=1000", "learning_starts=100", "eval_every=500"])
        .args(["num_eval_episodes=2", &format!("run_dir={}", dir.display())])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let last = stdout.lines().filter(|l| l.starts_with("dqn: ") && l.contains(" steps (")).last();
    let last = last.unwrap_or_else(|| panic!("no progress line:\n{stdout}"));
    assert!(last.starts_with("dqn: 1000/1000 steps (100%)"), "{last}");
    assert!(last.contains("eta 0s"), "{last}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ctrl_c_during_an_evaluation_stops_it_within_two_seconds() {
    // 300 evaluation episodes on one thread at frame 0 take tens of seconds.
    let dir = tmp("ctrlc-eval");
    let mut child = bin()
        .args(["--config", "off_policy", "seed=3", "num_train_frames=1000", "num_eval_episodes=300"])
        .args(["eval_workers=1", "pretrain_steps=5", "batch_size=16", "agent.hidden_dim=16"])
        .arg(format!("run_dir={}", dir.display()))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut seen = String::new();
    // The run's first line comes before the demos' BC steps and the first evaluation.
    while !seen.contains("off_policy: ") {
        assert!(out.read_line(&mut seen).unwrap() > 0, "the run ended early:\n{seen}");
    }
    // The 5 BC steps take milliseconds: by then the evaluation runs.
    std::thread::sleep(Duration::from_millis(1500));
    assert!(child.try_wait().unwrap().is_none(), "the run ended before its evaluation:\n{seen}");
    let t0 = Instant::now();
    let int = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(int.success());
    let status = child.wait().unwrap();
    let waited = t0.elapsed();
    out.read_to_string(&mut seen).unwrap();
    assert!(waited < Duration::from_secs(2), "Ctrl-C answered after {waited:?}:\n{seen}");
    assert_eq!(status.code(), Some(130), "{seen}");
    // No partial evaluation row.
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    assert_eq!(eval.lines().count(), 1, "an eval row of an evaluation cut short:\n{eval}");
    assert_whole_csvs(&dir);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn trace_into_a_pipe_closed_early_ends_quietly() {
    // 2000 rows of 39 observations: far more than a pipe holds, so the trace
    // is still writing when the reader goes away.
    let actions: String = (0..2000).map(|k| format!("{} 0 0 0\n", if k % 2 == 0 { 0.5 } else { -0.5 })).collect();
    let mut child = bin()
        .args(["trace", "--config", "off_policy", "env.episode_length=2000", "--actions", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(actions.as_bytes()).unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut header = String::new();
    out.read_line(&mut header).unwrap();
    assert!(header.starts_with("step,obs_0,"), "{header}");
    drop(out);
    let res = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(0), "{stderr}");
    assert!(stderr.is_empty(), "{stderr}");
}

#[test]
fn dqn_trace_prints_only_csv_and_the_grid_on_stderr() {
    let mut child = bin()
        .args(["trace", "--config", "dqn", "--actions", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(b"1\n1\n3\n").unwrap();
    let res = child.wait_with_output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&res.stdout), String::from_utf8_lossy(&res.stderr));
    assert!(res.status.success(), "{stderr}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines[0], "step,reward,terminated,truncated,mine");
    assert_eq!(lines.len(), 4, "a header and a row per action:\n{stdout}");
    for (k, l) in lines[1..].iter().enumerate() {
        let cells: Vec<&str> = l.split(',').collect();
        assert_eq!(cells.len(), 5, "{l}");
        assert_eq!(cells[0], (k + 1).to_string(), "{l}");
        assert!(cells[1].parse::<f64>().is_ok() && cells[2..].iter().all(|c| *c == "0" || *c == "1"), "{l}");
    }
    // The picture: the start and one grid per step.
    assert!(stderr.contains("step 0\n") && stderr.contains("step 3\n"), "{stderr}");
}

#[test]
fn eval_writes_a_new_csv_each_time_and_videos_only_when_asked() {
    let dir = tmp("reeval");
    // Trained with videos: every evaluation films one.
    let out = bin()
        .args(["--config", "off_policy", "seed=3", "num_train_frames=200", "eval_every_frames=200"])
        .args(["num_eval_episodes=2", "pretrain_steps=5", "batch_size=16", "agent.hidden_dim=16", "warmup=100"])
        .args(["save_video=true", &format!("run_dir={}", dir.display())])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let videos = || -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir.join("videos"))
            .map(|d| d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect())
            .unwrap_or_default();
        v.sort();
        v
    };
    let trained = videos();
    assert!(!trained.is_empty());
    let eval = |extra: &[&str]| -> String {
        let out = bin().arg("eval").arg(&dir).args(extra).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
        text
    };
    let mean_length = |text: &str| -> f64 {
        let at = text.find("mean length ").unwrap_or_else(|| panic!("{text}")) + "mean length ".len();
        text[at..].split_whitespace().next().unwrap().trim_end_matches(';').parse().unwrap()
    };
    let csv_lengths = |name: &str| -> Vec<f64> {
        let text = std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut lines = text.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = head.iter().position(|c| *c == "episode_length").unwrap();
        lines.map(|l| l.split(',').nth(col).unwrap().parse().unwrap()).collect()
    };

    let first = eval(&[]);
    assert!(first.contains("reeval_1.csv"), "{first}");
    assert_eq!(videos(), trained, "eval filmed without save_video=true on its command line");
    let lengths = csv_lengths("reeval_1.csv");
    assert_eq!(lengths.len(), 2);
    let mean = lengths.iter().sum::<f64>() / lengths.len() as f64;
    assert_eq!(mean_length(&first), mean, "{first}");
    // Frames, as eval.csv: hammer episodes last their full length.
    assert_eq!(lengths, vec![*csv_lengths("eval.csv").last().unwrap(); 2]);

    let second = eval(&["save_video=true"]);
    assert!(second.contains("reeval_2.csv"), "{second}");
    assert!(dir.join("reeval_1.csv").is_file());
    let filmed: Vec<String> = videos().into_iter().filter(|v| !trained.contains(v)).collect();
    assert!(!filmed.is_empty() && filmed.iter().all(|v| v.ends_with(".mp4")), "{filmed:?}");
    assert_whole_csvs(&dir);
    let _ = std::fs::remove_dir_all(&dir);
}
