//! hammerlab: a headless, MuJoCo-backed experiment runner for online RL.
//!
//! Layering (one way only, top to bottom):
//!
//! - `cli` (clap, `main`, the subcommands) → `homework`, `sweep`, `launch` (one run's lifecycle)
//! - `jobs` (the job table) → `algos` (one file per algorithm), `mpc`; `bench` beside them
//! - `harness` (what the training loops share, evaluation) → `buffers`, `envs`
//! - `snapshot` (resume files) → `nets`, `logging`, `sim`; `config`, `error`, `base` below all.

pub mod algos;
pub mod base;
pub mod bench;
pub mod buffers;
pub mod cli;
pub mod config;
pub mod envs;
pub mod error;
pub mod harness;
pub mod homework;
pub mod jobs;
pub mod launch;
pub mod logging;
pub mod mpc;
pub mod nets;
pub mod seeding;
pub mod sim;
pub mod snapshot;
pub mod sweep;
