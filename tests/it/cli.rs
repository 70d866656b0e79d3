//! The binary end to end: bad input gives exit 2 and one line naming the
//! cause; the gridworld job writes its run directory and valid CSVs.

use crate::common::{bin, tmp};

use std::path::Path;
use std::process::Command;

fn stderr_of(args: &[&str]) -> (i32, String) {
    let out = bin().args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).to_string())
}

#[test]
fn unknown_key_exits_2_naming_it() {
    let (code, err) = stderr_of(&["--config", "gridworld", "alpah=0.1"]);
    assert_eq!(code, 2);
    assert!(err.contains("alpah") && err.contains("alpha"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn wrong_type_exits_2_naming_key_and_value() {
    let (code, err) = stderr_of(&["--config", "gridworld", "num_episodes=many"]);
    assert_eq!(code, 2);
    assert!(err.contains("num_episodes") && err.contains("many") && err.contains("integer"), "{err}");
}

#[test]
fn inconsistent_std_bounds_exit_2_before_a_run_directory_exists() {
    let dir = tmp("bad-std-bounds");
    let run_dir = format!("run_dir={}", dir.display());
    // min > max, min = max, zero, negative, NaN, infinite, below f32's range.
    for (min, max) in
        [("0.5", "0.1"), ("0.3", "0.3"), ("0", "1"), ("-0.1", "1"), (".nan", "1"), ("0.1", ".inf"), ("1e-50", "1")]
    {
        let (a, b) = (format!("agent.min_std={min}"), format!("agent.max_std={max}"));
        let (code, err) = stderr_of(&["--config", "on_policy", a.as_str(), b.as_str(), run_dir.as_str()]);
        assert_eq!(code, 2, "{min} {max}: {err}");
        assert!(err.contains("agent.min_std=") && err.contains("max_std"), "{err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!dir.exists(), "a config error must not create the run directory");
    }
    // The same check inside a sweep: no job starts.
    let (code, err) = stderr_of(&["--config", "on_policy", "-m", "agent.min_std=0.1,2.0", run_dir.as_str()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("agent.min_std=2"), "{err}");
    assert!(!dir.exists(), "a config error must not create the run directory");
}

#[test]
fn bad_scenario_and_missing_config_exit_2() {
    let (code, err) = stderr_of(&["--config", "nosuchthing"]);
    assert_eq!(code, 2);
    assert!(err.contains("nosuchthing") && err.contains("gridworld"), "{err}");
    let (code, err) = stderr_of(&["--config", "gridworld", "+extra=1"]);
    assert_eq!(code, 2);
    assert!(err.contains("extra"), "{err}");
    let (code, _) = stderr_of(&["--bogus-flag"]);
    assert_eq!(code, 2);
}

#[test]
fn a_value_that_is_not_yaml_names_its_key() {
    let (code, err) = stderr_of(&["--config", "gridworld", "seed=[1,"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("seed: cannot parse value '[1,'"), "{err}");
}

#[test]
fn a_config_named_like_its_file_suggests_the_name() {
    let (code, err) = stderr_of(&["--config", "gridworld.yaml", "--print-config"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("did you mean --config gridworld"), "{err}");
}

#[test]
fn help_lists_the_runnable_configs_with_their_purpose() {
    let out = bin().arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    // The config table: from its heading to the blank line after it.
    let table: Vec<&str> =
        text.lines().skip_while(|l| !l.starts_with("Configs (")).take_while(|l| !l.is_empty()).collect();
    let line =
        |name: &str| table.iter().find(|l| l.trim_start().starts_with(&format!("{name} "))).map(|l| l.to_string());
    let off = line("off_policy").unwrap_or_else(|| panic!("{text}"));
    assert!(off.contains("BC + N-critic off-policy actor-critic on the hammer (CS224R HW2 2026 P3)"), "{off}");
    for name in ["gridworld", "policy_iteration", "on_policy", "dqn", "tabular", "a2c", "her", "her_report", "mpc"] {
        let l = line(name).unwrap_or_else(|| panic!("{name} not listed:\n{text}"));
        assert!(l.contains(" HW2") || l.contains("AI61009"), "{name}: no handout problem: {l}");
        // The file of its job, beside it (config names and file names differ: off_policy → ac.rs).
        let src = l.split_whitespace().nth(1).unwrap();
        assert!(src.starts_with("src/") && src.ends_with(".rs"), "{name}: {l}");
        assert!(Path::new(env!("CARGO_MANIFEST_DIR")).join(src).is_file(), "{name}: {src} is not a file");
    }
    assert!(off.contains(" src/algos/ac.rs "), "{off}");
    // The subcommands' configs are not listed as runs.
    assert!(line("demos").is_none() && line("render").is_none(), "{text}");
    let (code, err) = stderr_of(&["--config", "render"]);
    assert_eq!(code, 2);
    assert!(err.contains("`hammerlab render`"), "{err}");
}

#[test]
fn a_misspelt_or_bare_config_name_suggests_the_config() {
    let (code, err) = stderr_of(&["--config", "offpolicy"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("did you mean --config off_policy?"), "{err}");
    // Nothing close: the list, no guess.
    let (code, err) = stderr_of(&["--config", "zzzzzzzz"]);
    assert_eq!(code, 2, "{err}");
    assert!(!err.contains("did you mean") && err.contains("off_policy"), "{err}");
    // `hammerlab off_policy`: a config name given as an override.
    for word in ["off_policy", "offpolicy"] {
        let (code, err) = stderr_of(&[word]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("--config off_policy"), "{word}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}

#[test]
fn an_env_of_another_job_names_the_jobs_own_envs() {
    for env in ["env=hammer", "env=fetch_pick", "env=gridworld_mines"] {
        let (code, err) = stderr_of(&["--config", "her", env]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("env=fetch_reach") && err.contains("env=fetch_push"), "{env}: {err}");
        assert!(!err.contains("unknown field") && !err.contains("gridworld_apple"), "{env}: {err}");
        assert!(!err.contains("env=hammer") || env == "env=hammer", "{env}: {err}");
    }
    // A typo of the job's own env: the one meant.
    let (_, err) = stderr_of(&["--config", "off_policy", "env=metawrld"]);
    assert!(err.contains("did you mean env=metaworld?"), "{err}");
    // The job's own envs still compose.
    let out = bin().args(["--config", "her", "env=fetch_push", "--print-config"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn expected_duration_follows_the_measured_rate() {
    use hammerlab::config::{cfgs_dir, compose};
    use hammerlab::jobs::{expected_line, expected_time, RATES};
    let rate = |job: &str, variant: Option<&str>| RATES.iter().find(|r| r.job == job && r.variant == variant).unwrap();
    // off_policy: 100k frames in 508 s.
    let off = rate("off_policy", None);
    assert_eq!(expected_time(100_000.0, off), "~8 min");
    assert_eq!(expected_time(50_000.0, off), "~4 min");
    assert_eq!(expected_time(3_000.0, off), "~15 s");
    assert_eq!(expected_time(1_000_000.0, off), "~85 min");
    assert_eq!(expected_time(1_200_000.0, off), "~1.7 h");
    let line = |name: &str, o: &[&str]| {
        let o: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        expected_line(&compose(&cfgs_dir(), name, &o).unwrap())
    };
    assert_eq!(
        line("off_policy", &["num_train_frames=100000"]).as_deref(),
        Some("expected: ~8 min on 2 cores (measured 100k frames in 508 s)")
    );
    // 10 critics and UTD 5 cost 6.5x as much per frame: their own rate.
    assert_eq!(
        line("off_policy", &["agent.num_critics=10", "utd=5", "num_train_frames=40000"]).as_deref(),
        Some("expected: ~22 min on 2 cores (measured 40k frames with 10 critics, UTD 5 in 1319 s)")
    );
    assert!(line("off_policy", &["agent.num_critics=10", "utd=1"]).unwrap().contains("in 508 s"));
    // her: env steps = n_epochs × n_cycles × rollouts_per_cycle × max_episode_steps, at the env's own rate.
    let reach = line("her", &[]).unwrap();
    assert!(reach.starts_with("expected: ~46 s ") && reach.contains("10k env steps in 46 s"), "{reach}");
    let push = line("her", &["env=fetch_push", "n_cycles=50", "n_epochs=200"]).unwrap();
    assert!(push.starts_with("expected: ~57 min ") && push.contains("1M env steps"), "{push}");
    let quad = line("mpc", &["task=quadruped", "duration=20"]).unwrap();
    assert!(quad.starts_with("expected: ~3 min ") && quad.contains("20 simulated s in 158 s"), "{quad}");
    // Jobs without a measurement print nothing.
    assert_eq!(line("gridworld", &[]), None);
    assert_eq!(line("tabular", &[]), None);
    // A run says it in its first lines.
    let dir = tmp("expected");
    let out = bin()
        .args(["--config", "a2c", "episodes=2", "test_episodes=1", &format!("run_dir={}", dir.display())])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let first: Vec<&str> = stdout.lines().take(3).collect();
    assert!(first.iter().any(|l| l.starts_with("expected: ~") && l.contains("90 episodes in 1.9 s")), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn print_config_prints_resolved_yaml() {
    let out = bin().args(["--config", "gridworld", "alpha=0.5", "--print-config"]).output().unwrap();
    assert!(out.status.success());
    let v: serde_yaml::Value = serde_yaml::from_slice(&out.stdout).unwrap();
    assert_eq!(v["alpha"], serde_yaml::Value::from(0.5));
}

#[test]
fn gridworld_run_writes_config_and_csvs() {
    let dir = tmp("grid");
    let out =
        bin().args(["--config", "gridworld", "scenario=2", &format!("run_dir={}", dir.display())]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("outcome goal_2 in 4 steps"), "{stdout}");
    assert!(stdout.contains(&dir.display().to_string()));
    let train = std::fs::read_to_string(dir.join("train.csv")).unwrap();
    let mut lines = train.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert!(header.contains(&"frame") && header.contains(&"step"));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 5000);
    for r in &rows {
        let cells: Vec<&str> = r.split(',').collect();
        assert_eq!(cells.len(), header.len(), "{r}");
        for (h, c) in header.iter().zip(&cells) {
            if !["scenario", "outcome"].contains(h) {
                c.parse::<f64>().unwrap_or_else(|_| panic!("{h}={c} not a number"));
            }
        }
    }
    let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
    assert_eq!(eval.lines().count(), 2);
    assert!(eval.contains("goal_2"));
    let cfg: serde_yaml::Value =
        serde_yaml::from_str(&std::fs::read_to_string(dir.join("config.yaml")).unwrap()).unwrap();
    assert_eq!(cfg["scenario"], serde_yaml::Value::from("2"));
    assert!(dir.join("log.txt").is_file());

    // The same run_dir again: refused (exit 2, one line naming run_dir), nothing touched.
    std::fs::write(dir.join("stray.txt"), "from the old run").unwrap();
    let again =
        bin().args(["--config", "gridworld", "scenario=1", &format!("run_dir={}", dir.display())]).output().unwrap();
    let err = String::from_utf8_lossy(&again.stderr);
    assert_eq!(again.status.code(), Some(2), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("run_dir") && err.contains("already holds a run") && err.contains("overwrite=true"), "{err}");
    assert!(dir.join("stray.txt").exists() && dir.join("done").exists());
    // overwrite=true replaces it: the old run's files are gone, the new one is whole.
    let args = ["--config", "gridworld", "scenario=1", &format!("run_dir={}", dir.display()), "overwrite=true"];
    let over = bin().args(args).output().unwrap();
    assert!(over.status.success(), "{}", String::from_utf8_lossy(&over.stderr));
    assert!(!dir.join("stray.txt").exists(), "overwrite kept a file of the old run");
    let cfg: serde_yaml::Value =
        serde_yaml::from_str(&std::fs::read_to_string(dir.join("config.yaml")).unwrap()).unwrap();
    assert_eq!(cfg["scenario"], serde_yaml::Value::from("1"));
    let run_dir = format!("run_dir={}", dir.display());
    let bad = bin().args(["--config", "gridworld", &run_dir, "overwrite=true", "resume=true"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    // overwrite=true never empties a folder that is not a run (a log.txt of something else).
    let other = crate::common::tmp("not-a-run");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("log.txt"), "someone else's").unwrap();
    let other_dir = format!("run_dir={}", other.display());
    let out = bin().args(["--config", "gridworld", &other_dir, "overwrite=true"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("not a hammerlab run directory"), "{err}");
    assert!(other.join("log.txt").exists());
    let _ = std::fs::remove_dir_all(&other);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn default_run_dir_carries_the_overrides() {
    let root = tmp("cwd");
    std::fs::create_dir_all(&root).unwrap();
    let out = bin()
        .current_dir(&root)
        .env("HAMMERLAB_CFGS", concat!(env!("CARGO_MANIFEST_DIR"), "/cfgs"))
        .args(["--config", "gridworld", "scenario=1", "num_episodes=10"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let runs: Vec<_> = std::fs::read_dir(root.join("results/gridworld")).unwrap().flatten().collect();
    assert_eq!(runs.len(), 1);
    let name = runs[0].file_name().to_string_lossy().to_string();
    assert!(name.ends_with("_num_episodes=10,scenario=1"), "{name}");
    assert_eq!(name.len(), "YYYYmmdd-HHMMSS".len() + "_num_episodes=10,scenario=1".len());
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn summary_without_analysis_binary_says_how_to_build_it() {
    // A copy of the binary in a folder without hammerlab-analysis beside it.
    let dir = tmp("no-analysis");
    std::fs::create_dir_all(&dir).unwrap();
    let exe = dir.join("hammerlab");
    std::fs::copy(env!("CARGO_BIN_EXE_hammerlab"), &exe).unwrap();
    let out = Command::new(&exe).args(["summary", "results"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("make analysis") && err.contains("hammerlab-analysis"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_summary_is_summary_help_and_names_hammerlab() {
    // `make test` builds hammerlab-analysis beside the binary first.
    for sub in ["summary", "plot"] {
        let a = bin().args(["help", sub]).output().unwrap();
        let b = bin().args([sub, "--help"]).output().unwrap();
        let text = String::from_utf8_lossy(&a.stdout).to_string();
        assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
        assert_eq!(text, String::from_utf8_lossy(&b.stdout));
        assert!(text.contains(&format!("Usage: hammerlab {sub} [OPTIONS] <DIR>")), "{text}");
        assert!(!text.contains("hammerlab-analysis"), "{text}");
    }
}

#[test]
fn a_value_the_job_rejects_exits_2_before_a_run_directory_exists() {
    for (config, bad, key) in [
        ("off_policy", "agent.num_critics=1", "agent.num_critics"),
        ("off_policy", "utd=0", "utd"),
        ("on_policy", "rollout_length=0", "rollout_length"),
        ("gridworld", "scenario=7", "scenario"),
    ] {
        let dir = tmp("rejected");
        let out = bin().args(["--config", config, bad]).arg(format!("run_dir={}", dir.display())).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{config} {bad}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{config} {bad}: {err}");
        assert!(err.contains(key), "{config} {bad}: {err}");
        assert!(!dir.exists(), "{config} {bad}: a run directory was created");
    }
}

#[test]
fn out_of_range_values_are_refused_naming_key_and_range() {
    for (config, bad, want) in [
        ("off_policy", "agent.lr=-1", "agent.lr=-1: must be in (0, ∞)"),
        ("off_policy", "agent.critic_target_tau=0", "agent.critic_target_tau=0: must be in (0, 1]"),
        ("off_policy", "discount=1.5", "discount=1.5: must be in [0, 1]"),
        ("off_policy", "eval_every_frames=0", "eval_every_frames"),
        ("off_policy", "replay_buffer_size=10", "replay_buffer_size"),
        ("on_policy", "agent.clip_eps=-0.1", "agent.clip_eps=-0.1: must be in (0, 1)"),
        ("on_policy", "agent.gae_lambda=1.5", "agent.gae_lambda=1.5"),
        ("on_policy", "agent.max_grad_norm=0", "agent.max_grad_norm"),
        ("on_policy", "agent.ppo_epochs=0", "agent.ppo_epochs"),
        ("gridworld", "alpha=0", "alpha=0: must be in (0, 1]"),
        ("gridworld", "epsilon_start=2", "epsilon_start"),
    ] {
        let dir = tmp("range");
        let out = bin().args(["--config", config, bad]).arg(format!("run_dir={}", dir.display())).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{config} {bad}: {err}");
        assert!(err.contains(want) && err.trim().lines().count() == 1, "{config} {bad}: {err}");
        assert!(!dir.exists(), "{config} {bad}: a run directory was created");
    }
}
