//! hammerlab: a headless, MuJoCo-backed experiment runner for online RL.
//!
//! Layering (one way only): `cli → algos → {nets, buffers, envs, logging} → sim`.

pub mod algos;
pub mod bench_env;
pub mod bench_learner;
pub mod bench_rollout;
pub mod buffers;
pub mod cli;
pub mod commands;
pub mod config;
pub mod envs;
pub mod evaluate;
pub mod logging;
pub mod nets;
pub mod npz;
pub mod resume;
pub mod seeding;
pub mod sim;
pub mod sweep;
