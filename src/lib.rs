//! hammerlab: a headless, MuJoCo-backed experiment runner for online RL.
//!
//! Layering (one way only, top to bottom):
//!
//! - `cli` (clap, `main`) → `commands`, `sweep`, `launch` (one run's lifecycle)
//! - `jobs` (the job table) → `algos` (one file per algorithm)
//! - `harness` (what the training loops share) → `evaluate`, `buffers`, `envs`
//! - `snapshot` (resume files) → `nets`, `logging`; `sim`, `config`, `error` below all.

pub mod algos;
pub mod bench_env;
pub mod bench_her;
pub mod bench_learner;
pub mod bench_rollout;
pub mod buffers;
pub mod cli;
pub mod commands;
pub mod config;
pub mod durable;
pub mod envs;
pub mod error;
pub mod evaluate;
pub mod harness;
pub mod homework;
pub mod jobs;
pub mod launch;
pub mod logging;
pub mod mpc;
pub mod nets;
pub mod npz;
pub mod seeding;
pub mod sim;
pub mod snapshot;
pub mod sweep;
pub mod workers;
