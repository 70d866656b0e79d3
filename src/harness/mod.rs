//! The vocabulary the training loops share — not a shared loop. Each
//! algorithm keeps its own `for step in …` body and reads top to bottom; what
//! every hammer loop does the same way lives here once:
//!
//! - [`JobConfig`]: what a job's typed config offers the job table
//!   (`crate::jobs`): checks before anything is written, and the run.
//! - [`schedule`]: the frame budget (`until`) and periodic events (`every`).
//! - [`episodes`]: the training-episode accumulator behind `train.csv`.
//! - [`logs`]: a hammer job's CSV set, opened at its resume marks.
//! - [`evaluate`]: evaluation episodes split over the worker pool, episode videos, what
//!   `hammerlab render --policy RUN_DIR` asks of a job.
//! - [`eval`]: one evaluate → checkpoint → video → snapshot step.
//! - [`demos`]: the demo files, BC pretraining.
//! - [`restore`] / [`save_snapshot`]: a loop's resumable parts, listed once.

pub mod demos;
pub mod episodes;
pub mod eval;
pub mod evaluate;
pub mod logs;
pub mod schedule;

use crate::error::ConfigError;
use crate::logging::RunDir;
use crate::snapshot::{CsvMarks, Resumable, State};
use anyhow::Result;
use serde::de::DeserializeOwned;
use std::time::Instant;

/// A job's typed config (`cfgs/<job>.yaml` read into a struct that rejects
/// unknown keys): what the job table checks before a run starts.
pub trait JobConfig: DeserializeOwned {
    /// Checks the types cannot express (ranges, keys that must agree). They run
    /// before a run directory exists, for single runs and every job of a sweep.
    fn validate(&self) -> Result<(), ConfigError> {
        Ok(())
    }
}

pub use crate::error::require;

/// Wall time of a run, segments before a resume included.
pub struct Clock {
    start: Instant,
    offset: f64,
}

impl Clock {
    pub fn start() -> Self {
        Clock { start: Instant::now(), offset: 0.0 }
    }

    /// Seconds since the run first started (less the time it was stopped).
    pub fn elapsed(&self) -> f64 {
        self.offset + self.start.elapsed().as_secs_f64()
    }
}

/// The closing line of a training run: frames, wall time, rate, final
/// success, and `extra` (a job's own rates) inside the parentheses.
pub fn say_done(run: &mut RunDir, job: &str, frames: u64, clock: &Clock, success: f64, extra: &str) -> Result<()> {
    let wall = clock.elapsed();
    let rate = frames as f64 / wall.max(1e-9);
    run.say(&format!(
        "{job} done: {frames} frames in {wall:.1} s ({rate:.0} frames/s{extra}), final eval success {success:.2}"
    ))
}

/// Key of the CSV marks in a snapshot.
const CSV_KEY: &str = "csv";
/// Key of the wall time in a snapshot.
const CLOCK_KEY: &str = "elapsed_s";

/// Restore `parts` from the run's snapshot when it was started with
/// `resume=true` and has one; returns the CSV marks to reopen the logs at.
/// Everything is loaded and checked before any CSV is touched, so a snapshot
/// that does not load costs no rows.
pub fn restore(
    run: &mut RunDir,
    clock: &mut Clock,
    parts: &mut [(&str, &mut dyn Resumable)],
) -> Result<Option<CsvMarks>> {
    if !run.resume {
        return Ok(None);
    }
    let Some(st) = State::load(&run.file(crate::snapshot::FILE))? else { return Ok(None) };
    for (key, part) in parts.iter_mut() {
        part.load_state(&st, key)?;
    }
    clock.offset = st.meta(CLOCK_KEY)?;
    run.resumed_after_s = clock.offset;
    Ok(Some(st.meta(CSV_KEY)?))
}

/// [`save_snapshot`] of parts named once as `(&str, &mut dyn Resumable)` (as [`restore`] takes them).
pub fn save_snapshot_of(
    run: &RunDir,
    marks: CsvMarks,
    clock: &Clock,
    parts: &mut [(&str, &mut dyn Resumable)],
) -> Result<()> {
    let parts: Vec<(&str, &dyn Resumable)> = parts.iter().map(|(k, p)| (*k, &**p as &dyn Resumable)).collect();
    save_snapshot(run, marks, clock, &parts)
}

/// Write the run's snapshot of `parts` (after syncing the CSVs whose lengths it marks).
pub fn save_snapshot(run: &RunDir, mut marks: CsvMarks, clock: &Clock, parts: &[(&str, &dyn Resumable)]) -> Result<()> {
    // The run's TensorBoard event file is cut back like the CSVs.
    if let Some((name, len)) = run.board_mark()? {
        marks.0.insert(name, len);
    }
    let mut st = State::new();
    for (key, part) in parts {
        part.save_state(&mut st, key)?;
    }
    st.put_meta(CLOCK_KEY, &clock.elapsed())?;
    st.put_meta(CSV_KEY, &marks)?;
    st.save(&run.file(crate::snapshot::FILE))
}

/// The frame of the last evaluation a run's snapshot holds (its `eval.csv`
/// row at the snapshot's mark), for the stop line; None without a snapshot
/// or an evaluation.
pub fn snapshot_frame(dir: &std::path::Path) -> Option<u64> {
    let st = State::load(&dir.join(crate::snapshot::FILE)).ok()??;
    let marks: CsvMarks = st.meta(CSV_KEY).ok()?;
    let len = *marks.0.get("eval.csv")? as usize;
    let text = std::fs::read(dir.join("eval.csv")).ok()?;
    let text = String::from_utf8_lossy(&text[..len.min(text.len())]).into_owned();
    text.lines().filter(|l| !l.is_empty()).last()?.split(',').next()?.parse().ok()
}

/// Testing aid for resume: with `HAMMERLAB_STALL_AT_FRAME=F` set, a training
/// loop that reaches frame F stops there (saying so on stderr) until it is
/// killed, so that a test can SIGKILL it at a known point between snapshots.
pub fn stall_hook(frame: u64) {
    static AT: std::sync::OnceLock<Option<u64>> = std::sync::OnceLock::new();
    let at = *AT.get_or_init(|| std::env::var("HAMMERLAB_STALL_AT_FRAME").ok().and_then(|v| v.parse().ok()));
    if at == Some(frame) {
        eprintln!("hammerlab: HAMMERLAB_STALL_AT_FRAME={frame} reached; waiting to be killed");
        while !crate::logging::interrupted() {
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }
}
