//! The `off_policy` job's config (`cfgs/off_policy.yaml`) and its checks.

use crate::envs::hammer::HammerConfig;
use crate::error::{at_least, within, ConfigError};
use crate::harness::{require, JobConfig};
use serde::{Deserialize, Serialize};

/// `agent.*` of `cfgs/off_policy.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AgentConfig {
    /// Adam learning rate of actor and critics.
    pub lr: f64,
    /// Width of the hidden layers of actor and critics.
    pub hidden_dim: usize,
    /// Ensemble size N.
    pub num_critics: usize,
    /// EMA rate τ of the target critics.
    pub critic_target_tau: f64,
    /// Fixed σ of the actor's TruncatedNormal.
    pub stddev: f64,
    /// Noise clip of sampled actions in the critic and actor updates.
    pub stddev_clip: f64,
    /// Threads of the learner (1 or 2): with 2, the two target critics, the
    /// two halves of the ensemble and the actor loss's critics run in parallel.
    /// The result equals that of 1 thread up to float rounding (tested).
    pub learner_threads: usize,
}

/// `cfgs/off_policy.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OffPolicyConfig {
    pub job: String,
    /// Seeds networks, replay sampling, exploration and the envs.
    pub seed: u64,
    pub env: HammerConfig,
    pub agent: AgentConfig,
    /// Critic updates per agent step (update-to-data ratio).
    pub utd: usize,
    pub batch_size: usize,
    /// n of the n-step return.
    pub nstep: usize,
    /// γ.
    pub discount: f64,
    /// Training length in frames (frames = action_repeat × agent steps).
    pub num_train_frames: u64,
    pub eval_every_frames: u64,
    pub num_eval_episodes: usize,
    /// One BC step every `bc_freq` agent steps (after `warmup`).
    pub bc_freq: u64,
    /// Frames before actor and BC updates start (critic updates start at once).
    pub warmup: u64,
    /// BC steps on the demos before RL.
    pub pretrain_steps: usize,
    pub replay_buffer_size: usize,
    /// Folder of `demo_*.npz` files.
    pub demos: String,
    /// Write an MP4 of one evaluation episode at each evaluation.
    pub save_video: bool,
    /// Threads for evaluation episodes (0 = all cores).
    pub eval_workers: usize,
    /// Learner metrics are averaged and written every this many frames.
    pub log_every_frames: u64,
    /// `false` (default): every evaluation starts from the same seeded start
    /// states; `true`: new ones per evaluation.
    #[serde(default)]
    pub eval_fresh_starts: bool,
}

impl JobConfig for OffPolicyConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        // (the target takes a min over two critics)
        at_least("agent.num_critics", self.agent.num_critics as f64, 2)?;
        let a = &self.agent;
        within("seed", self.seed as f64, "[0, inf)")?;
        within("agent.learner_threads", a.learner_threads as f64, "[1, 2]")?;
        let counts = [("utd", self.utd), ("batch_size", self.batch_size), ("nstep", self.nstep)];
        let more = [("agent.hidden_dim", a.hidden_dim), ("num_eval_episodes", self.num_eval_episodes)];
        for (key, v) in counts.into_iter().chain(more) {
            at_least(key, v as f64, 1)?;
        }
        // Frames; agent steps for bc_freq.
        for (key, v) in [("eval_every_frames", self.eval_every_frames), ("log_every_frames", self.log_every_frames)] {
            at_least(key, v as f64, 1)?;
        }
        at_least("bc_freq", self.bc_freq as f64, 1)?;
        for (key, v) in [("num_train_frames", self.num_train_frames), ("warmup", self.warmup)] {
            at_least(key, v as f64, 0)?;
        }
        at_least("pretrain_steps", self.pretrain_steps as f64, 0)?;
        at_least("eval_workers", self.eval_workers as f64, 0)?;
        at_least("replay_buffer_size", self.replay_buffer_size as f64, 1)?;
        require(self.replay_buffer_size >= self.batch_size, "replay_buffer_size", "must be ≥ batch_size")?;
        within("agent.lr", a.lr, "(0, inf)")?;
        within("agent.critic_target_tau", a.critic_target_tau, "(0, 1]")?;
        within("agent.stddev", a.stddev, "(0, inf)")?;
        within("agent.stddev_clip", a.stddev_clip, "[0, inf)")?;
        within("discount", self.discount, "[0, 1]")?;
        self.env.validate()
    }
}
