//! The `dqn` job's config (`cfgs/dqn.yaml`) and its checks.

use crate::envs::gridworlds::{GridEnvConfig, RewardMode};
use crate::error::ConfigError;
use crate::harness::{require, JobConfig};
use serde::{Deserialize, Serialize};

/// `cfgs/dqn.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DqnConfig {
    pub job: String,
    pub seed: u64,
    pub env: GridEnvConfig,
    pub reward: RewardMode,
    pub gamma: f64,
    /// Env steps of training.
    pub num_train_steps: u64,
    /// Env steps before the first update.
    pub learning_starts: u64,
    pub train_every: u64,
    pub batch_size: usize,
    pub buffer_size: usize,
    pub lr: f64,
    pub hidden_dim: usize,
    pub double_dqn: bool,
    pub target_update_every: u64,
    pub target_tau: f64,
    pub epsilon_start: f64,
    pub epsilon_end: f64,
    pub epsilon_decay_steps: u64,
    /// Env steps between evaluations (and one at the end).
    pub eval_every: u64,
    pub num_eval_episodes: usize,
    /// Learner metrics are averaged and written every this many env steps.
    pub log_every: u64,
}

impl JobConfig for DqnConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        use crate::error::{at_least, within};
        self.env.validate()?;
        within("seed", self.seed as f64, "[0, inf)")?;
        within("gamma", self.gamma, "[0, 1]")?;
        within("lr", self.lr, "(0, inf)")?;
        for (k, v) in [("num_train_steps", self.num_train_steps), ("train_every", self.train_every)] {
            at_least(k, v as f64, 1)?;
        }
        for (k, v) in [("target_update_every", self.target_update_every), ("eval_every", self.eval_every)] {
            at_least(k, v as f64, 1)?;
        }
        at_least("log_every", self.log_every as f64, 1)?;
        at_least("learning_starts", self.learning_starts as f64, 0)?;
        at_least("epsilon_decay_steps", self.epsilon_decay_steps as f64, 0)?;
        at_least("batch_size", self.batch_size as f64, 1)?;
        at_least("buffer_size", self.buffer_size as f64, 1)?;
        require(self.buffer_size >= self.batch_size, "buffer_size", "must be ≥ batch_size")?;
        at_least("hidden_dim", self.hidden_dim as f64, 1)?;
        within("target_tau", self.target_tau, "(0, 1]")?;
        for (k, v) in [("epsilon_start", self.epsilon_start), ("epsilon_end", self.epsilon_end)] {
            within(k, v, "[0, 1]")?;
        }
        at_least("num_eval_episodes", self.num_eval_episodes as f64, 1)
    }
}
