//! The job table: every job hammerlab runs, one entry each. A config's
//! `job:` key picks the entry; the entry knows the job's typed config
//! ([`JobConfig`]: its checks), its run and, for jobs that leave a
//! checkpoint, how `hammerlab eval` re-evaluates it, and how `hammerlab trace`
//! steps its env.
//!
//! Adding a job is a cfg file in `cfgs/`, an algorithm file (its config
//! struct implementing [`JobConfig`], a `run` function), and one entry in [`JOBS`].

use crate::algos::a2c::{self, A2cConfig};
use crate::algos::ddpg_her::{self, HerJobConfig};
use crate::algos::dqn::{self, DqnConfig};
use crate::algos::policy_iteration::{self, PolicyIterationConfig};
use crate::algos::tabular::{self, TabularConfig};
use crate::algos::{ac, ac::OffPolicyConfig, ppo, ppo::OnPolicyConfig, q_learning, q_learning::QLearningConfig};
use crate::config::{self, Composed};
use crate::error::{one_line, ConfigError};
use crate::harness::evaluate::{EpisodeStats, EvalResult, Filming};
use crate::harness::JobConfig;
use crate::logging::RunDir;
use crate::mpc::{self, MpcConfig};
use anyhow::Result;
use std::path::Path;

/// One job of the table.
pub struct Job {
    /// The value of a config's `job:` key.
    pub name: &'static str,
    /// The file that holds its loop (shown in `--help` beside the configs).
    pub source: &'static str,
    /// Read the composed config into the job's typed struct and check it.
    pub validate: fn(&Composed) -> Result<(), ConfigError>,
    /// Run it (after `validate`) in a run directory.
    pub run: fn(&Composed, &mut RunDir) -> Result<()>,
    /// Re-evaluate a run's checkpoint (`hammerlab eval RUN_DIR`).
    pub eval: fn(&Composed, &Path) -> Result<EvalResult>,
    /// Film a run's checkpoint on its evaluation episodes (`hammerlab render --policy RUN_DIR`).
    pub render: fn(&Composed, &Path, &Filming) -> Result<Vec<EpisodeStats>>,
    /// Step the job's env with given actions (`hammerlab trace`): numbered lines of numbers.
    pub trace: fn(&Composed, &[(usize, Vec<f64>)]) -> Result<()>,
    /// A config tree as the job reads it: through its typed struct and back,
    /// so that a key added since a run started (absent from the run's
    /// config.yaml, filled with its default) reads as that default. `None`
    /// when the tree does not read as the job's config.
    pub filled: fn(&serde_yaml::Value) -> Option<serde_yaml::Value>,
    /// Checks of the files the config names (demo folders and their shapes,
    /// model files), run before a run directory exists; `validate` leaves
    /// them out because `eval` and `trace` need none of them.
    pub files: fn(&Composed) -> Result<(), ConfigError>,
    /// The key of the run's length that `resume=true` may raise (a stopped
    /// run continued further); `None` for jobs that start over on resume.
    pub length_key: Option<&'static str>,
    /// The `env=` options of cfgs/env/ this job reads (empty: no env group).
    pub envs: &'static [&'static str],
}

fn filled<C: serde::de::DeserializeOwned + serde::Serialize>(tree: &serde_yaml::Value) -> Option<serde_yaml::Value> {
    config::typed::<C>(tree).ok().and_then(|c| serde_yaml::to_value(c).ok())
}

/// Read `composed` into `C` and run its own checks.
fn check<C: JobConfig>(composed: &Composed) -> Result<(), ConfigError> {
    composed.typed::<C>()?.validate()
}

fn no_files(_: &Composed) -> Result<(), ConfigError> {
    Ok(())
}

/// The hammer scene `env.xml` loads and `demos` is a folder of demos of the
/// hammer's shapes (39 observations, 4 actions per row).
fn hammer_files(c: &Composed) -> Result<(), ConfigError> {
    let env: crate::envs::hammer::HammerConfig =
        config::typed(config::lookup(&c.tree, "env").unwrap_or(&Default::default())).map_err(|e| e.context("env"))?;
    crate::envs::hammer::HammerEnv::load_model(&env).map_err(|e| ConfigError::at("env.xml", one_line(&e)))?;
    let demos = config::lookup(&c.tree, "demos").map(config::scalar_text).unwrap_or_default();
    crate::harness::demos::Demos::load(&demos).map_err(|e| ConfigError::at("demos", one_line(&e)))?;
    Ok(())
}

/// The Fetch scene of `env.name` loads.
fn fetch_files(c: &Composed) -> Result<(), ConfigError> {
    let cfg: HerJobConfig = c.typed()?;
    crate::envs::fetch::load_model(cfg.env.name).map_err(|e| ConfigError::at("env.name", one_line(&e)))?;
    Ok(())
}

/// The task's model (`task.model`) loads and has the bodies the task reads.
fn mpc_files(c: &Composed) -> Result<(), ConfigError> {
    let cfg: MpcConfig = c.typed()?;
    cfg.start().map(drop).map_err(|e| ConfigError::at("task.model", one_line(&e)))
}

fn no_checkpoint(_: &Composed, _: &Path) -> Result<EvalResult> {
    Err(ConfigError::new(
        "this job leaves no checkpoint to evaluate: policy iteration solves its MDP exactly, MPC plans at every step",
    )
    .into())
}

fn no_policy(_: &Composed, _: &Path, _: &Filming) -> Result<Vec<EpisodeStats>> {
    Err(ConfigError::new(
        "this job leaves no policy to film: policy iteration prints its policy as arrows, MPC films its own run with save_video=true",
    )
    .into())
}

fn no_env(c: &Composed, _: &[(usize, Vec<f64>)]) -> Result<()> {
    Err(ConfigError::new(format!("config '{}': its job has no env to trace", c.name)).into())
}

/// The hammer env of a hammer job's config, stepped by `hammerlab trace`.
fn trace_hammer(c: &Composed, actions: &[(usize, Vec<f64>)]) -> Result<()> {
    let env: crate::envs::hammer::HammerConfig =
        config::typed(config::lookup(&c.tree, "env").unwrap_or(&Default::default()))?;
    crate::envs::hammer::trace(&env, seed_of(c)?, actions)
}

fn seed_of(c: &Composed) -> Result<u64, ConfigError> {
    config::typed(config::lookup(&c.tree, "seed").unwrap_or(&serde_yaml::Value::from(0))).map_err(|e| e.context("seed"))
}

/// Every job, by its `job:` name.
pub const JOBS: &[Job] = &[
    Job {
        name: "gridworld",
        source: "src/algos/q_learning.rs",
        validate: check::<QLearningConfig>,
        filled: filled::<QLearningConfig>,
        // Runs take under a second: `resume=true` starts them over.
        run: |c, run| q_learning::run(&c.typed()?, run).map(drop),
        eval: |c, dir| crate::algos::q_learning::eval_checkpoint(&c.typed()?, dir),
        render: |c, dir, film| q_learning::render_checkpoint(&c.typed()?, dir, film),
        trace: no_env,
        files: no_files,
        length_key: None,
        envs: &[],
    },
    Job {
        name: "policy_iteration",
        source: "src/algos/policy_iteration.rs",
        validate: check::<PolicyIterationConfig>,
        filled: filled::<PolicyIterationConfig>,
        run: |c, run| policy_iteration::run(&c.typed()?, run),
        eval: no_checkpoint,
        render: no_policy,
        trace: no_env,
        files: no_files,
        length_key: None,
        envs: &[],
    },
    Job {
        name: "off_policy",
        source: "src/algos/ac.rs",
        validate: check::<OffPolicyConfig>,
        filled: filled::<OffPolicyConfig>,
        run: |c, run| ac::run(&c.typed()?, run),
        eval: |c, dir| ac::eval_checkpoint(&c.typed()?, dir),
        render: |c, dir, film| ac::render_checkpoint(&c.typed()?, dir, film),
        trace: trace_hammer,
        files: hammer_files,
        length_key: Some("num_train_frames"),
        envs: &["hammer", "metaworld"],
    },
    Job {
        name: "on_policy",
        source: "src/algos/ppo.rs",
        validate: check::<OnPolicyConfig>,
        filled: filled::<OnPolicyConfig>,
        run: |c, run| ppo::run(&c.typed()?, run),
        eval: |c, dir| ppo::eval_checkpoint(&c.typed()?, dir),
        render: |c, dir, film| ppo::render_checkpoint(&c.typed()?, dir, film),
        trace: trace_hammer,
        files: hammer_files,
        length_key: Some("num_train_frames"),
        envs: &["hammer", "metaworld"],
    },
    Job {
        name: "dqn",
        source: "src/algos/dqn.rs",
        validate: check::<DqnConfig>,
        filled: filled::<DqnConfig>,
        run: |c, run| dqn::run(&c.typed()?, run),
        eval: |c, dir| crate::algos::dqn::eval_checkpoint(&c.typed()?, dir),
        render: |c, dir, film| dqn::render_checkpoint(&c.typed()?, dir, film),
        trace: |c, actions| dqn::trace(&c.typed()?, actions),
        files: no_files,
        length_key: None,
        envs: &["gridworld_apple", "gridworld_mines"],
    },
    Job {
        name: "tabular",
        source: "src/algos/tabular.rs",
        validate: check::<TabularConfig>,
        filled: filled::<TabularConfig>,
        run: |c, run| tabular::run(&c.typed()?, run),
        eval: |c, dir| crate::algos::tabular::eval_checkpoint(&c.typed()?, dir),
        render: |c, dir, film| tabular::render_checkpoint(&c.typed()?, dir, film),
        trace: no_env,
        files: no_files,
        length_key: None,
        envs: &["gridworld_apple", "gridworld_mines"],
    },
    Job {
        name: "a2c",
        source: "src/algos/a2c.rs",
        validate: check::<A2cConfig>,
        filled: filled::<A2cConfig>,
        run: |c, run| a2c::run(&c.typed()?, run),
        eval: |c, dir| crate::algos::a2c::eval_checkpoint(&c.typed()?, dir),
        render: |c, dir, film| a2c::render_checkpoint(&c.typed()?, dir, film),
        trace: |c, actions| {
            let cfg: A2cConfig = c.typed()?;
            crate::envs::cartpole::trace(&cfg.env, cfg.seed, actions)
        },
        files: no_files,
        length_key: None,
        envs: &[],
    },
    Job {
        name: "her",
        source: "src/algos/ddpg_her.rs",
        validate: check::<HerJobConfig>,
        filled: filled::<HerJobConfig>,
        run: |c, run| ddpg_her::run(&c.typed()?, run),
        eval: |c, dir| ddpg_her::eval_checkpoint(&c.typed()?, dir),
        render: |c, dir, film| ddpg_her::render_checkpoint(&c.typed()?, dir, film),
        trace: |c, actions| ddpg_her::trace(&c.typed()?, actions),
        files: fetch_files,
        length_key: Some("n_epochs"),
        envs: &["fetch_reach", "fetch_push"],
    },
    Job {
        name: "mpc",
        source: "src/mpc/job.rs",
        validate: check::<MpcConfig>,
        filled: filled::<MpcConfig>,
        // Runs are seconds to minutes and deterministic: `resume=true` starts them over.
        run: |c, run| mpc::job::run(&c.typed()?, run),
        eval: no_checkpoint,
        render: no_policy,
        trace: no_env,
        files: mpc_files,
        length_key: None,
        envs: &[],
    },
];

/// The entry a composed config's `job:` key names.
pub fn of(composed: &Composed) -> Result<&'static Job, ConfigError> {
    let name = match config::lookup(&composed.tree, "job") {
        Some(serde_yaml::Value::String(s)) => s,
        _ => {
            return Err(ConfigError::new(format!("config '{}' has no 'job:' key naming what to run", composed.name)));
        }
    };
    if name == "demos" || name == "render" {
        let msg = format!(
            "config '{}' is the `hammerlab {name}` subcommand's, not a run: use `hammerlab {name}`",
            composed.name
        );
        return Err(ConfigError::at("job", msg));
    }
    JOBS.iter().find(|j| j.name == name).ok_or_else(|| {
        let names: Vec<&str> = JOBS.iter().map(|j| j.name).collect();
        ConfigError::at(
            "job",
            format!("unknown job '{name}' in config '{}' (jobs: {})", composed.name, names.join(", ")),
        )
    })
}

/// Check a composed config as a run does before it writes anything: its job
/// exists, the typed struct reads it, the job's own checks pass.
pub fn validate(composed: &Composed) -> Result<(), ConfigError> {
    (of(composed)?.validate)(composed)
}

/// The documented range of every key `composed`'s job checks, in the order
/// its checks run: `(dotted key, interval)` ([`crate::error::within`]).
pub fn ranges(composed: &Composed) -> Result<Vec<(String, String)>, ConfigError> {
    let (checked, ranges) = crate::error::recorded_ranges(|| validate(composed));
    checked?;
    Ok(ranges)
}

/// An `env=` choice that is not one of the job's own envs, refused before the
/// config is composed (it would fail on the first key the job does not know,
/// or list the options of every job).
pub fn check_env_choice(cfgs: &Path, name: &str, overrides: &[String]) -> Result<(), ConfigError> {
    let Some(choice) = overrides.iter().find_map(|o| o.strip_prefix("env=")) else { return Ok(()) };
    let Ok(base) = config::compose(cfgs, name, &[]) else { return Ok(()) };
    let Ok(job) = of(&base) else { return Ok(()) };
    if job.envs.is_empty() || job.envs.contains(&choice) {
        return Ok(());
    }
    let hint = config::did_you_mean(choice, job.envs.iter().copied())
        .map(|e| format!("; did you mean env={e}?"))
        .unwrap_or_default();
    let message = format!("env={choice}: the {} job takes env={}{hint}", job.name, job.envs.join(" or env="));
    Err(ConfigError { key: Some("env".into()), message })
}

/// A measured wall time of a job on this kind of 2-core machine: `amount`
/// units (frames, env steps, ...) took `seconds`.
pub struct Rate {
    pub job: &'static str,
    /// The `env.name` / `task.name` (off_policy: `critics=N,utd=M`) it was measured on (None: any).
    pub variant: Option<&'static str>,
    pub amount: f64,
    pub seconds: f64,
    /// What was measured, as the expected-duration line says it.
    pub measured: &'static str,
}

/// The measured rates behind each run's `expected:` line. Jobs without one
/// (gridworld, policy_iteration, tabular: seconds) print nothing.
pub const RATES: &[Rate] = &[
    // Idle machine, one run at a time, the defaults (two learner threads): 40k frames with
    // 10 critics and UTD 5 in 1319 s, 100k frames with 2 critics and UTD 1 in 508 s (the
    // cs224r-hw2-2026 homework's 1-thread runs, two side by side, took 782-787 s for 100k).
    Rate {
        job: "off_policy",
        variant: Some("critics=10,utd=5"),
        amount: 40_000.0,
        seconds: 1319.0,
        measured: "40k frames with 10 critics, UTD 5 in 1319 s",
    },
    Rate { job: "off_policy", variant: None, amount: 100_000.0, seconds: 508.0, measured: "100k frames in 508 s" },
    // results/README.md, PPO table: the defaults, 1M frames, 525 s (mean of 5 seeds).
    Rate { job: "on_policy", variant: None, amount: 1_000_000.0, seconds: 525.0, measured: "1M frames in 525 s" },
    // README.md, DQN: "108–115 s per 60k-step run, two runs side by side on 2 cores".
    Rate { job: "dqn", variant: None, amount: 60_000.0, seconds: 111.0, measured: "60k env steps in 108-115 s" },
    // README.md, A2C: "median 1.9 s with the defaults" (90 episodes).
    Rate { job: "a2c", variant: None, amount: 90.0, seconds: 1.9, measured: "90 episodes in 1.9 s" },
    // README.md, HER: a default FetchReach run, 10k env steps, "46 s with a build alongside".
    Rate {
        job: "her",
        variant: Some("fetch_reach"),
        amount: 10_000.0,
        seconds: 46.0,
        measured: "10k env steps in 46 s",
    },
    // README.md, HER on FetchPush: "1M env steps ≈ 57 min" on the idle machine.
    Rate {
        job: "her",
        variant: Some("fetch_push"),
        amount: 1_000_000.0,
        seconds: 3420.0,
        measured: "1M env steps in ~57 min",
    },
    // README.md, MPC: the committed quadruped run, "20 s in 158 s".
    Rate { job: "mpc", variant: Some("quadruped"), amount: 20.0, seconds: 158.0, measured: "20 simulated s in 158 s" },
    // README.md, MPC: "the real-time factor on 2 cores is 0.11 (hand ...)": 1 simulated s in 1/0.11 s.
    Rate { job: "mpc", variant: Some("hand"), amount: 0.11, seconds: 1.0, measured: "real-time factor 0.11" },
];

/// The run's expected seconds on 2 cores, from [`RATES`]; None without a measurement.
pub fn expected_seconds(c: &Composed) -> Option<f64> {
    let (amount, rate) = rate_of(c)?;
    Some(amount * rate.seconds / rate.amount)
}

/// The run's length in its rate's units and the rate that applies.
fn rate_of(c: &Composed) -> Option<(f64, &'static Rate)> {
    let (amount, variant) = run_amount(c)?;
    let job = match config::lookup(&c.tree, "job") {
        Some(serde_yaml::Value::String(j)) => j.clone(),
        _ => return None,
    };
    let rate = RATES.iter().find(|r| r.job == job && r.variant.is_none_or(|v| variant.as_deref() == Some(v)))?;
    Some((amount, rate))
}

/// `~N s`, `~N min` or `~N.N h` for `amount` units at `rate`'s pace.
pub fn expected_time(amount: f64, rate: &Rate) -> String {
    let s = amount * rate.seconds / rate.amount;
    if s < 90.0 {
        format!("~{} s", s.round().max(1.0))
    } else if s < 90.0 * 60.0 {
        format!("~{} min", (s / 60.0).round())
    } else {
        format!("~{:.1} h", s / 3600.0)
    }
}

/// The run's length in its rate's units, and the variant its rate is keyed by.
fn run_amount(c: &Composed) -> Option<(f64, Option<String>)> {
    let num = |k: &str| config::lookup(&c.tree, k).and_then(serde_yaml::Value::as_f64);
    let text = |k: &str| config::lookup(&c.tree, k).map(config::scalar_text);
    let job = match config::lookup(&c.tree, "job") {
        Some(serde_yaml::Value::String(j)) => j.as_str(),
        _ => return None,
    };
    Some(match job {
        "off_policy" => (
            num("num_train_frames")?,
            Some(format!("critics={},utd={}", text("agent.num_critics")?, text("utd")?)),
        ),
        "on_policy" => (num("num_train_frames")?, None),
        "dqn" => (num("num_train_steps")?, None),
        "a2c" => (num("episodes")?, None),
        "her" => {
            let steps =
                num("n_epochs")? * num("n_cycles")? * num("rollouts_per_cycle")? * num("env.max_episode_steps")?;
            (steps, text("env.name"))
        }
        "mpc" => (num("duration").or_else(|| num("task.duration"))?, text("task.name")),
        _ => return None,
    })
}

/// The run's `expected:` line, from [`RATES`]; None for a job without a measurement.
pub fn expected_line(c: &Composed) -> Option<String> {
    let (amount, rate) = rate_of(c)?;
    Some(format!("expected: {} on 2 cores (measured {})", expected_time(amount, rate), rate.measured))
}
