//! The ground floor: what every layer above may use and which uses nothing of
//! the crate.
//!
//! - [`durable`]: files replaced whole (written beside, synced, renamed) and files that only grow.
//! - [`workers`]: the worker pool (vectorised envs, evaluation episodes, the learner's two-thread split).
//! - [`npz`]: `.npz` files that `numpy.load` reads; the course's demo format.

pub mod durable;
pub mod npz;
pub mod workers;
