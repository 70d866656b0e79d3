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
use crate::error::ConfigError;
use crate::evaluate::EvalResult;
use crate::harness::JobConfig;
use crate::logging::RunDir;
use crate::mpc::{self, MpcConfig};
use anyhow::Result;
use std::path::Path;

/// One job of the table.
pub struct Job {
    /// The value of a config's `job:` key.
    pub name: &'static str,
    /// Read the composed config into the job's typed struct and check it.
    pub validate: fn(&Composed) -> Result<(), ConfigError>,
    /// Run it (after `validate`) in a run directory.
    pub run: fn(&Composed, &mut RunDir) -> Result<()>,
    /// Re-evaluate a run's checkpoint (`hammerlab eval RUN_DIR`).
    pub eval: fn(&Composed, &Path) -> Result<EvalResult>,
    /// Step the job's env with given actions (`hammerlab trace`): numbered lines of numbers.
    pub trace: fn(&Composed, &[(usize, Vec<f64>)]) -> Result<()>,
    /// A config tree as the job reads it: through its typed struct and back,
    /// so that a key added since a run started (absent from the run's
    /// config.yaml, filled with its default) reads as that default. `None`
    /// when the tree does not read as the job's config.
    pub filled: fn(&serde_yaml::Value) -> Option<serde_yaml::Value>,
}

fn filled<C: serde::de::DeserializeOwned + serde::Serialize>(tree: &serde_yaml::Value) -> Option<serde_yaml::Value> {
    config::typed::<C>(tree).ok().and_then(|c| serde_yaml::to_value(c).ok())
}

/// Read `composed` into `C` and run its own checks.
fn check<C: JobConfig>(composed: &Composed) -> Result<(), ConfigError> {
    composed.typed::<C>()?.validate()
}

fn no_checkpoint(_: &Composed, _: &Path) -> Result<EvalResult> {
    Err(ConfigError::new("this job leaves no checkpoint to evaluate").into())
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
        validate: check::<QLearningConfig>,
        filled: filled::<QLearningConfig>,
        // Runs take under a second: `resume=true` starts them over.
        run: |c, run| q_learning::run(&c.typed()?, run).map(drop),
        eval: no_checkpoint,
        trace: no_env,
    },
    Job {
        name: "policy_iteration",
        validate: check::<PolicyIterationConfig>,
        filled: filled::<PolicyIterationConfig>,
        run: |c, run| policy_iteration::run(&c.typed()?, run),
        eval: no_checkpoint,
        trace: no_env,
    },
    Job {
        name: "off_policy",
        validate: check::<OffPolicyConfig>,
        filled: filled::<OffPolicyConfig>,
        run: |c, run| ac::run(&c.typed()?, run),
        eval: |c, dir| ac::eval_checkpoint(&c.typed()?, dir),
        trace: trace_hammer,
    },
    Job {
        name: "on_policy",
        validate: check::<OnPolicyConfig>,
        filled: filled::<OnPolicyConfig>,
        run: |c, run| ppo::run(&c.typed()?, run),
        eval: |c, dir| ppo::eval_checkpoint(&c.typed()?, dir),
        trace: trace_hammer,
    },
    Job {
        name: "dqn",
        validate: check::<DqnConfig>,
        filled: filled::<DqnConfig>,
        run: |c, run| dqn::run(&c.typed()?, run),
        eval: no_checkpoint,
        trace: |c, actions| dqn::trace(&c.typed()?, actions),
    },
    Job {
        name: "tabular",
        validate: check::<TabularConfig>,
        filled: filled::<TabularConfig>,
        run: |c, run| tabular::run(&c.typed()?, run),
        eval: no_checkpoint,
        trace: no_env,
    },
    Job {
        name: "a2c",
        validate: check::<A2cConfig>,
        filled: filled::<A2cConfig>,
        run: |c, run| a2c::run(&c.typed()?, run),
        eval: no_checkpoint,
        trace: |c, actions| {
            let cfg: A2cConfig = c.typed()?;
            crate::envs::cartpole::trace(&cfg.env, cfg.seed, actions)
        },
    },
    Job {
        name: "her",
        validate: check::<HerJobConfig>,
        filled: filled::<HerJobConfig>,
        run: |c, run| ddpg_her::run(&c.typed()?, run),
        eval: |c, dir| ddpg_her::eval_checkpoint(&c.typed()?, dir),
        trace: |c, actions| ddpg_her::trace(&c.typed()?, actions),
    },
    Job {
        name: "mpc",
        validate: check::<MpcConfig>,
        filled: filled::<MpcConfig>,
        // Runs are seconds to minutes and deterministic: `resume=true` starts them over.
        run: |c, run| mpc::job::run(&c.typed()?, run),
        eval: no_checkpoint,
        trace: no_env,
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
