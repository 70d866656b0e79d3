//! `hammerlab bench WHAT`: where each job's time goes, as printable reports
//! (not tests; `bench/README.md` keeps the recorded outputs).
//!
//! - [`env`]: the hammer env against raw `mj_step`, and a rendered frame.
//! - [`learner`]: the off-policy learner's cost per agent step against its matrix products.
//! - [`rollout`]: PPO's rollout collection against the physics floor.
//! - [`her`]: a DDPG + HER run's parts on the Fetch scenes.
//! - [`mpc`]: the MPC planner against the bare `mj_step`s of its rollouts.

pub mod env;
pub mod her;
pub mod learner;
pub mod mpc;
pub mod rollout;

use crate::config;
use anyhow::Result;
use std::path::Path;

/// What `hammerlab bench` measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Bench {
    /// The hammer env's steps and rendered frames.
    Env,
    /// The off-policy learner's agent step.
    Learner,
    /// PPO's rollout collection.
    Rollout,
    /// DDPG + HER on Fetch.
    Her,
    /// The MPC planner on both tasks.
    Mpc,
}

/// The report of one benchmark; `amount` is seconds per case (env, her),
/// rounds (learner), agent steps per case (rollout) or planning steps per
/// task (mpc), each with its default when `None`.
pub fn run(dir: &Path, which: Bench, amount: Option<f64>) -> Result<String> {
    match which {
        Bench::Env => env::bench_env(&crate::envs::hammer::HammerConfig::default(), amount.unwrap_or(3.0)),
        Bench::Her => her::bench_her(&config::compose(dir, "her", &[])?.typed()?, amount.unwrap_or(2.0)),
        Bench::Rollout => rollout::bench_rollout(&config::compose(dir, "on_policy", &[])?.typed()?, amount.map_or(8000, |a| a as usize)),
        Bench::Mpc => mpc::bench_mpc(dir, amount.map_or(100, |a| a as usize)),
        Bench::Learner => learner::bench_learner(amount.map_or(20, |a| a as usize)),
    }
}
