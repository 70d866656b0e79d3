//! The `on_policy` job's config (`cfgs/on_policy.yaml`) and its checks.

use crate::envs::hammer::HammerConfig;
use crate::error::{at_least, within, ConfigError};
use crate::harness::{require, JobConfig};
use crate::nets::StdBounds;
use anyhow::Result;
use serde::{Deserialize, Serialize};

/// `agent.*` of `cfgs/on_policy.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AgentConfig {
    pub lr: f64,
    /// Hidden width of actor and value net.
    pub hidden_dim: usize,
    /// PPO ratio clip ε.
    pub clip_eps: f64,
    pub ppo_epochs: usize,
    pub value_coef: f64,
    pub entropy_coef: f64,
    pub reverse_kl_coef: f64,
    pub gae_lambda: f64,
    pub gamma: f64,
    pub max_grad_norm: f64,
    /// Lower bound of the learned σ (course: 1e-5). Absent in run configs
    /// written before the key existed: the course's value.
    #[serde(default = "course_min_std")]
    pub min_std: f64,
    /// Upper bound of the learned σ (course: 1).
    #[serde(default = "course_max_std")]
    pub max_std: f64,
    /// `false`: σ = exp(head).clamp(min_std, max_std) (course); `true`: a
    /// sigmoid between the bounds in log space, which keeps a gradient over a
    /// far wider range of the head than the clamp (see `nets::StdBounds`).
    #[serde(default)]
    pub soft_std_bounds: bool,
    /// How the reverse-KL term is computed: `sampled` (the course's estimate
    /// on rollout actions, mean(ρ·(log π(a) − log π_ref(a)))) or `analytic`
    /// (the closed-form KL between the two diagonal Gaussians, summed over
    /// dimensions: finite for any actions, no sampling noise). Absent in run
    /// configs written before the key existed: `sampled`.
    #[serde(default)]
    pub kl_estimator: KlEstimator,
    /// `true`: the σ clamp passes its gradient through at `max_std` (a
    /// dimension whose head starts above it is pulled back instead of staying
    /// at σ = max_std for good, which weakens BC on some seeds); `false`: the
    /// course's clamp.
    /// Absent in run configs written before the key existed: `false`.
    #[serde(default)]
    pub std_straight_through: bool,
}

/// See [`AgentConfig::kl_estimator`].
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum KlEstimator {
    #[default]
    Sampled,
    Analytic,
}

fn course_min_std() -> f64 {
    StdBounds::COURSE.min
}

fn course_max_std() -> f64 {
    StdBounds::COURSE.max
}

impl AgentConfig {
    /// The actor's σ bounds, checked (see [`StdBounds::checked`]).
    pub fn std_bounds(&self) -> Result<StdBounds> {
        Ok(StdBounds::checked(self.min_std, self.max_std, self.soft_std_bounds)?
            .with_straight_through(self.std_straight_through))
    }
}

/// `ppo.*`: implementation choices the course fixes one way.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PpoChoices {
    /// `false`: accumulate all minibatches' gradients, one step per epoch (course);
    /// `true`: one step per minibatch (standard PPO).
    pub step_per_minibatch: bool,
    /// `false`: a time-limit end masks the bootstrap too (course: done = episode end);
    /// `true`: bootstrap from V(s_T) at time limits.
    pub bootstrap_time_limit: bool,
}

/// `cfgs/on_policy.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OnPolicyConfig {
    pub job: String,
    pub seed: u64,
    pub env: HammerConfig,
    pub agent: AgentConfig,
    pub ppo: PpoChoices,
    /// Agent steps per rollout (spanning episodes).
    pub rollout_length: usize,
    /// PPO minibatch size.
    pub batch_size: usize,
    pub pretrain_steps: usize,
    pub pretrain_batch_size: usize,
    pub num_train_frames: u64,
    pub eval_every_frames: u64,
    pub num_eval_episodes: usize,
    pub demos: String,
    pub save_video: bool,
    pub eval_workers: usize,
    /// `false` (default): every evaluation starts from the same seeded start
    /// states; `true`: new ones per evaluation.
    #[serde(default)]
    pub eval_fresh_starts: bool,
    /// Envs stepped in lockstep, each with its own seed (1 = the course). A
    /// rollout's `rollout_length` steps are split evenly across them, one
    /// stream each for GAE; acting for all of them is one batched forward.
    /// Part of the algorithm: it changes the data. Absent in run configs
    /// written before the key existed: 1.
    #[serde(default = "one")]
    pub num_envs: usize,
    /// Threads stepping the envs (shared with the evaluation): speed only,
    /// the CSVs are the same for any value. Absent in older run configs: 1.
    #[serde(default = "one")]
    pub env_threads: usize,
}

fn one() -> usize {
    1
}

impl JobConfig for OnPolicyConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        let a = &self.agent;
        let counts = [("rollout_length", self.rollout_length), ("batch_size", self.batch_size)];
        let more = [("agent.ppo_epochs", a.ppo_epochs), ("agent.hidden_dim", a.hidden_dim)];
        let rest = [("pretrain_batch_size", self.pretrain_batch_size), ("num_eval_episodes", self.num_eval_episodes)];
        within("seed", self.seed as f64, "[0, inf)")?;
        for (key, v) in counts.into_iter().chain(more).chain(rest) {
            at_least(key, v as f64, 1)?;
        }
        at_least("eval_every_frames", self.eval_every_frames as f64, 1)?;
        at_least("num_train_frames", self.num_train_frames as f64, 0)?;
        at_least("pretrain_steps", self.pretrain_steps as f64, 0)?;
        at_least("eval_workers", self.eval_workers as f64, 0)?;
        within("num_envs", self.num_envs as f64, "[1, 1024]")?;
        within("env_threads", self.env_threads as f64, "[1, 1024]")?;
        require(
            self.rollout_length.is_multiple_of(self.num_envs),
            "num_envs",
            &format!(
                "must divide rollout_length ({}) so that every env gets the same share of a rollout",
                self.rollout_length
            ),
        )?;
        within("agent.lr", a.lr, "(0, inf)")?;
        within("agent.clip_eps", a.clip_eps, "(0, 1)")?;
        for (key, v) in [("agent.value_coef", a.value_coef), ("agent.entropy_coef", a.entropy_coef)] {
            within(key, v, "[0, inf)")?;
        }
        within("agent.reverse_kl_coef", a.reverse_kl_coef, "[0, inf)")?;
        within("agent.gae_lambda", a.gae_lambda, "[0, 1]")?;
        within("agent.gamma", a.gamma, "[0, 1]")?;
        within("agent.max_grad_norm", a.max_grad_norm, "(0, inf)")?;
        let key = Some("agent.min_std".to_string());
        self.agent.std_bounds().map_err(|e| ConfigError { key, message: e.to_string() })?;
        let both = a.std_straight_through && a.soft_std_bounds;
        require(
            !both,
            "agent.std_straight_through",
            "applies to the clamp: it cannot be combined with agent.soft_std_bounds=true",
        )?;
        // std_bounds() said what is wrong with the two together; these record their ranges.
        within("agent.min_std", a.min_std, "(0, inf)")?;
        within("agent.max_std", a.max_std, "(0, inf)")?;
        self.env.validate()
    }
}
