//! A hammer job's CSV set: `train.csv`, `eval.csv`, `pretrain.csv` and the
//! learner's own log, created fresh or reopened cut back to a snapshot's marks.

use crate::logging::{CsvLog, Row};
use crate::snapshot::CsvMarks;
use anyhow::Result;
use crate::logging::RunDir;

pub use super::episodes::TrainRow;

crate::csv_row! {
    /// `eval.csv` of the hammer jobs: one row per evaluation, means over its episodes.
    pub struct EvalRow {
        pub frame: u64,
        pub step: u64,
        /// Training episodes finished so far.
        pub episode: u64,
        pub episode_reward: f64,
        /// Success at the final step (the course's metric).
        pub episode_success: f64,
        /// Mean episode length in frames (as `train.csv`'s `episode_length`).
        pub episode_length: f64,
        /// The run's wall time so far, s (as `train.csv`'s `total_time`).
        pub total_time: f64,
        /// Seconds this evaluation took.
        pub eval_time: f64,
    }
}

crate::csv_row! {
    /// `pretrain.csv`: the BC loss every 100 steps and at the last.
    pub struct PretrainRow {
        /// Always 0: pretraining happens before the first frame.
        pub frame: u64,
        /// The BC step.
        pub step: u64,
        pub bc_loss: f64,
    }
}

/// The logs of one hammer run.
pub struct HammerLogs {
    pub train: CsvLog,
    pub eval: CsvLog,
    pub pretrain: CsvLog,
    /// `learner.csv` (off-policy) or `ppo.csv`, of the job's own row type.
    pub learner: CsvLog,
}

impl HammerLogs {
    /// Create the logs in `dir`, or with `marks` (a resume) reopen each cut
    /// back to its mark; the learner's log is `learner_file` with `L`'s columns.
    pub fn open<L: Row>(run: &mut RunDir, marks: Option<&CsvMarks>, learner_file: &str) -> Result<Self> {
        let mut open = |name: &str, columns: &'static [&'static str]| CsvMarks::open(marks, run, name, columns);
        Ok(HammerLogs {
            train: open("train.csv", TrainRow::COLUMNS)?,
            eval: open("eval.csv", EvalRow::COLUMNS)?,
            pretrain: open("pretrain.csv", PretrainRow::COLUMNS)?,
            learner: open(learner_file, L::COLUMNS)?,
        })
    }

    /// The logs' lengths, synced to disk first (a snapshot must never mark
    /// bytes a power cut could lose).
    pub fn marks(&self) -> Result<CsvMarks> {
        CsvMarks::of(&[&self.train, &self.eval, &self.pretrain, &self.learner])
    }
}
