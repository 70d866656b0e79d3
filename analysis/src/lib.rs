//! hammerlab-analysis: read the run directories below a folder, group runs
//! into settings by the config keys that differ between them (seeds
//! excluded), and report final-performance statistics and learning curves.
//!
//! Kept out of the training crate: polars is most of a clean build
//! (measured: ~84 % of a 12-minute clean release build).
//! polars is used eagerly (`csv` feature only): its `lazy` feature pulls in
//! polars-stream and, through it, polars-io's cloud and HTTP stack.

pub mod plot;
pub mod runs;
pub mod stats;
pub mod summary;
