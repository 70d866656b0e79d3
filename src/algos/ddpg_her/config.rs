//! The `her` job's config (`cfgs/her.yaml`, `cfgs/her_report.yaml`) and its checks.

use crate::buffers::her::{HerConfig, HerStrategy};
use crate::envs::fetch::FetchConfig;
use crate::error::{within, ConfigError};
use crate::harness::{require, JobConfig};
use serde::{Deserialize, Serialize};

/// `cfgs/her.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HerJobConfig {
    pub job: String,
    pub seed: u64,
    pub env: FetchConfig,
    pub her: HerConfig,
    pub gamma: f64,
    pub n_epochs: u64,
    pub n_cycles: u64,
    pub rollouts_per_cycle: u64,
    pub batches_per_cycle: u64,
    pub batch_size: usize,
    /// Transitions kept (whole episodes, oldest dropped).
    pub buffer_size: usize,
    pub actor_hidden: Vec<usize>,
    pub critic_hidden: Vec<usize>,
    pub actor_layer_norm: bool,
    pub critic_layer_norm: bool,
    pub actor_lr: f64,
    pub critic_lr: f64,
    /// θ̄ ← polyak·θ̄ + (1 − polyak)·θ after every cycle (`update_every: step`: every update).
    pub polyak: f64,
    /// When the networks learn. Absent from configs written before it existed: cycle.
    #[serde(default)]
    pub update_every: UpdateEvery,
    pub action_l2: f64,
    pub random_eps: f64,
    pub noise_eps: f64,
    /// Clip targets to [−1/(1−γ), 0].
    pub clip_return: bool,
    pub clip_obs: f64,
    pub norm_clip: f64,
    pub norm_eps: f64,
    pub num_eval_episodes: usize,
    /// 2: the critic's and the actor's loss on two threads (same numbers as 1).
    /// Absent from configs written before it existed: 2.
    #[serde(default = "two")]
    pub learner_threads: usize,
    /// Videos of the first evaluation episode of each epoch, `videos/epoch_N.mp4`.
    pub save_video: bool,
}

fn two() -> usize {
    2
}

/// The update cadence.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UpdateEvery {
    /// `batches_per_cycle` updates after each cycle's rollouts, then one target
    /// update (OpenAI baselines her/ddpg.py).
    #[default]
    Cycle,
    /// One update after every env step, then a target update, once the buffer
    /// holds more than `batch_size` transitions (Lillicrap et al. 2016, Algorithm 1);
    /// `batches_per_cycle` is unused.
    Step,
}

impl JobConfig for HerJobConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        use crate::error::at_least;
        self.env.validate()?;
        within("seed", self.seed as f64, "[0, inf)")?;
        within("gamma", self.gamma, "[0, 1)")?;
        for (k, v) in
            [("n_epochs", self.n_epochs), ("n_cycles", self.n_cycles), ("rollouts_per_cycle", self.rollouts_per_cycle)]
        {
            at_least(k, v as f64, 1)?;
        }
        at_least("batches_per_cycle", self.batches_per_cycle as f64, 0)?;
        at_least("batch_size", self.batch_size as f64, 1)?;
        at_least("buffer_size", self.buffer_size as f64, 1)?;
        require(
            self.buffer_size >= self.env.max_episode_steps,
            "buffer_size",
            "must hold one episode (≥ env.max_episode_steps)",
        )?;
        for (k, h) in [("actor_hidden", &self.actor_hidden), ("critic_hidden", &self.critic_hidden)] {
            require(!h.is_empty() && h.iter().all(|&w| w >= 1), k, "must be a non-empty list of widths ≥ 1")?;
        }
        within("actor_lr", self.actor_lr, "(0, inf)")?;
        within("critic_lr", self.critic_lr, "(0, inf)")?;
        within("norm_clip", self.norm_clip, "(0, inf)")?;
        within("clip_obs", self.clip_obs, "(0, inf)")?;
        within("norm_eps", self.norm_eps, "(0, inf)")?;
        within("polyak", self.polyak, "[0, 1]")?;
        within("action_l2", self.action_l2, "[0, inf)")?;
        within("random_eps", self.random_eps, "[0, 1]")?;
        within("noise_eps", self.noise_eps, "[0, inf)")?;
        // k relabelled goals per real one: ≥ 1 for the future and episode strategies.
        let needs_k = matches!(self.her.strategy, HerStrategy::Future | HerStrategy::Episode);
        within("her.k", self.her.k as f64, if needs_k { "[1, inf)" } else { "[0, inf)" })?;
        within("learner_threads", self.learner_threads as f64, "[1, 2]")?;
        at_least("num_eval_episodes", self.num_eval_episodes as f64, 1)
    }
}

impl HerJobConfig {
    pub fn obs_dim(&self) -> usize {
        self.env.name.obs_dim()
    }
    /// Env steps per epoch.
    pub fn steps_per_epoch(&self) -> u64 {
        self.n_cycles * self.rollouts_per_cycle * self.env.max_episode_steps as u64
    }
    /// The largest |return| of the env: targets are clipped to [−this, 0].
    pub fn clip_range(&self) -> f64 {
        1.0 / (1.0 - self.gamma)
    }
}
