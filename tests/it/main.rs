//! hammerlab's integration tests: one binary (one link of candle), one module
//! per area. `cargo test --release --test it MODULE::` runs one area, e.g.
//! `cargo test --release --test it resume::`.

mod a2c;
mod agents;
mod algos;
mod buffers;
mod cartpole;
mod cli;
mod common;
mod config_layer;
mod config_ranges;
mod demos;
mod dist;
mod dqn;
mod env;
mod fetch;
mod fused;
mod gridworld;
mod gridworlds;
mod her;
mod homework;
mod her_update;
mod learning;
mod links;
mod mpc;
mod physics;
mod policy_iteration;
mod prerun;
mod profile;
mod render;
mod resume;
mod sweep_grid;
mod sweep_local;
mod sweep_slurm;
mod tensorboard;
mod ux;
mod vec_env;
