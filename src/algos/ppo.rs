//! PPO on the hammer task with a behaviour-cloned reference policy
//! (CS224R HW2 2026 P2: the handout's Problem 2 and the course's starter code), top to bottom:
//!
//! 1. `pretrain_steps` BC steps on the demos (−log π(a|s), batch `pretrain_batch_size`);
//!    a frozen copy of the actor becomes the reference π_ref.
//! 2. Loop: collect `rollout_length` agent steps with sampled actions (spanning
//!    episodes), values and GAE under no gradient, normalised advantages, then
//!    `ppo_epochs` epochs of shuffled minibatches of
//!    `clip loss + value_coef·MSE − entropy_coef·H + reverse_kl_coef·KL(π‖π_ref)`,
//!    with reverse_KL = mean(ρ · (log π(a) − log π_ref(a))), grad-norm clip 1.0,
//!    one Adam over actor and value net.
//!
//! `ppo.step_per_minibatch` chooses the optimiser cadence: `false` (default)
//! reproduces the course code, which accumulates the gradients of every
//! minibatch and steps once per epoch; `true` is standard PPO, one step per
//! minibatch. The default is the course's because its success bar (≥ 25 %)
//! was measured with it.
//!
//! The actor's σ = exp(head).clamp(`agent.min_std`, `agent.max_std`). The
//! course clamps at 1e-5; the default here is 0.1, one of two defaults that are not
//! the course's: the demos' gripper action is exactly 0 or 0.8, and under a
//! 1e-5 floor BC shrinks that dimension's σ to a median of 0.003–0.004 on the
//! demo states (`hammerlab eval` prints it). Its 1/σ² weight then
//! dominates the BC loss (the arm dimensions fit worse: BC-only success 0.00–0.31
//! over six seeds against 0.29–0.45 with the floor), and in the reverse-KL
//! estimate log π_ref(a) of any sampled gripper action is hugely negative
//! (the estimate reaches 10²–10⁸), which wrecks standard-cadence PPO. `agent.min_std=1e-5`
//! is the course's actor.

use crate::buffers::rollout::{ppo_clip_loss, RolloutBatch, RolloutBuffer, RolloutStep};
use crate::envs::hammer::{HammerConfig, HammerEnv, ACT, OBS};
use crate::envs::tape::TapedEnv;
use crate::envs::vec::{VecEnv, Workers};
use crate::error::{at_least, within, ConfigError};
use crate::harness::evaluate::{mean_action, EpisodeStats, EvalResult, Filming};
use crate::harness::demos::{pretrain, Demos};
use crate::harness::episodes::Episodes;
use crate::harness::eval::{At, Evaluator};
use crate::harness::logs::HammerLogs;
use crate::harness::schedule::{Every, Until};
use crate::harness::{require, restore, stall_hook, Clock, JobConfig};
use crate::logging::{check_interrupt, Progress, RunDir};
use crate::nets::{
    clip_grad_norm, Actor, ActorConfig, Adam, AdamConfig, Checkpoint, Grad, Params, Std, StdBounds, StdMode, ValueNet,
};
use crate::seeding::{derive, RngState};
use crate::snapshot::{PlainState, Resumable, State};
use anyhow::{bail, Result};
use candle_core::{Device, Tensor, Var, D};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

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

/// Actor, value net, the frozen reference and one Adam over actor + value.
pub struct Agent {
    pub actor: Actor,
    pub value: ValueNet,
    pub reference: Actor,
    opt: Adam,
    params: Vec<Var>,
    rng: ChaCha8Rng,
    device: Device,
}

/// Metrics of one PPO update (means over minibatches).
#[derive(Debug, Clone, Copy, Default)]
pub struct UpdateMetrics {
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub reverse_kl: f64,
    pub grad_norm: f64,
}

/// Sums of an update's metrics over its minibatches (`count`) and optimiser steps.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sums {
    pub m: UpdateMetrics,
    pub count: usize,
    pub steps: usize,
}

/// The course's reverse-KL estimate on rollout actions: mean(ρ · (log π(a) − log π_ref(a))).
pub fn reverse_kl(ratio: &Tensor, logp: &Tensor, ref_logp: &Tensor) -> candle_core::Result<Tensor> {
    (ratio * (logp - ref_logp)?)?.mean_all()
}

fn scalar(t: &Tensor, name: &str) -> Result<f64> {
    let v = t.to_scalar::<f32>()? as f64;
    if !v.is_finite() {
        bail!("{name} is {v}: training diverged (NaN/inf in a loss)");
    }
    Ok(v)
}

impl Agent {
    pub fn new(cfg: &AgentConfig, seed: u64) -> Result<Self> {
        let device = Device::Cpu;
        let mut init = ChaCha8Rng::seed_from_u64(derive(seed, "init", 0));
        let actor_cfg = ActorConfig {
            hidden: cfg.hidden_dim,
            std: StdMode::Learned(cfg.std_bounds()?),
            ..ActorConfig::ppo(OBS, ACT)
        };
        let actor = Actor::new(&actor_cfg, &device, &mut init)?;
        let value = ValueNet::new(OBS, cfg.hidden_dim, &device, &mut init)?;
        let reference = actor.deep_clone()?;
        let mut params = actor.vars();
        params.extend(value.vars());
        let opt = Adam::new(params.clone(), AdamConfig::new(cfg.lr));
        let rng = ChaCha8Rng::seed_from_u64(derive(seed, "agent", 0));
        Ok(Agent { actor, value, reference, opt, params, rng, device })
    }

    /// BC step on (obs, act): −log π(a|s) summed over dims, batch mean.
    pub fn bc(&mut self, obs: &Tensor, act: &Tensor) -> Result<f64> {
        let loss = self.actor.dist(obs, None)?.log_prob(act)?.sum(D::Minus1)?.mean_all()?.neg()?;
        let v = scalar(&loss, "bc_loss")?;
        self.opt.step(&loss.backward()?)?;
        Ok(v)
    }

    /// Freeze the current actor as the reference policy.
    pub fn freeze_reference(&mut self) -> Result<()> {
        self.reference = self.actor.deep_clone()?;
        Ok(())
    }

    /// Sample an action for one observation: (action, log π(a|s) summed).
    pub fn sample(&mut self, obs: &[f32; OBS]) -> Result<([f32; ACT], f32)> {
        let o = Tensor::from_slice(obs, (1, OBS), &self.device)?;
        let dist = self.actor.dist_with(&o, None, Grad::Frozen)?;
        let a = dist.sample(None, &mut self.rng)?;
        let lp = dist.log_prob(&a)?.sum_all()?.to_scalar::<f32>()?;
        let v = a.squeeze(0)?.to_vec1::<f32>()?;
        let mut out = [0f32; ACT];
        out.copy_from_slice(&v);
        Ok((out, lp))
    }

    /// Sample an action for each of a batch of observations (row-major
    /// `[n, 39]`, one per env): the actions and their log π(a|s) summed, in
    /// row order. One row draws exactly what [`Agent::sample`] draws.
    pub fn sample_batch(&mut self, obs: &[f32]) -> Result<(Vec<[f32; ACT]>, Vec<f32>)> {
        let n = obs.len() / OBS;
        let o = Tensor::from_slice(obs, (n, OBS), &self.device)?;
        let dist = self.actor.dist_with(&o, None, Grad::Frozen)?;
        let a = dist.sample(None, &mut self.rng)?;
        let lp = dist.log_prob(&a)?.sum(D::Minus1)?.to_vec1::<f32>()?;
        let acts = a.to_vec2::<f32>()?.into_iter().map(|r| [r[0], r[1], r[2], r[3]]).collect();
        Ok((acts, lp))
    }

    /// V(s) of a batch of observations (row-major `[n, 39]`), no graph.
    pub fn values(&self, obs: &[f32]) -> Result<Vec<f32>> {
        let n = obs.len() / OBS;
        if n == 0 {
            return Ok(Vec::new());
        }
        let o = Tensor::from_slice(obs, (n, OBS), &self.device)?;
        Ok(self.value.forward(&o, Grad::Frozen)?.flatten_all()?.to_vec1::<f32>()?)
    }

    /// The loss of one minibatch and its metrics:
    /// `clip + value_coef·MSE(V, ret) − entropy_coef·H + reverse_kl_coef·KL`.
    pub fn minibatch_loss(&self, b: &RolloutBatch, cfg: &AgentConfig) -> Result<(Tensor, UpdateMetrics)> {
        let dist = self.actor.dist(&b.obs, None)?;
        let logp = dist.log_prob(&b.act)?.sum_keepdim(D::Minus1)?; // [B,1]
        let ratio = (&logp - &b.log_prob)?.exp()?;
        let policy_loss = ppo_clip_loss(&ratio, &b.adv, cfg.clip_eps)?;
        let v = self.value.forward(&b.obs, Grad::Track)?;
        let value_loss = (&v - &b.ret)?.sqr()?.mean_all()?;
        let entropy = dist.entropy()?.sum(D::Minus1)?.mean_all()?;
        let reference = self.reference.dist_with(&b.obs, None, Grad::Frozen)?;
        let reverse_kl = match cfg.kl_estimator {
            KlEstimator::Sampled => {
                let ref_logp = reference.log_prob(&b.act)?.sum_keepdim(D::Minus1)?.detach();
                reverse_kl(&ratio, &logp, &ref_logp)?
            }
            KlEstimator::Analytic => crate::nets::dist::kl_normal(&dist, &reference)?.sum(D::Minus1)?.mean_all()?,
        };
        let loss = (((&policy_loss + (&value_loss * cfg.value_coef)?)? - (&entropy * cfg.entropy_coef)?)?
            + (&reverse_kl * cfg.reverse_kl_coef)?)?;
        let m = UpdateMetrics {
            policy_loss: scalar(&policy_loss, "policy_loss")?,
            value_loss: scalar(&value_loss, "value_loss")?,
            entropy: scalar(&entropy, "entropy")?,
            reverse_kl: scalar(&reverse_kl, "reverse_kl")?,
            grad_norm: 0.0,
        };
        Ok((loss, m))
    }

    /// `ppo_epochs` epochs over shuffled minibatches of the rollout.
    pub fn update(&mut self, roll: &RolloutBuffer, cfg: &OnPolicyConfig) -> Result<UpdateMetrics> {
        let mut sum = Sums::default();
        for _ in 0..cfg.agent.ppo_epochs {
            let batches = roll.minibatches(cfg.batch_size, &mut self.rng, &self.device)?;
            self.epoch_step(&batches, cfg, &mut sum)?;
        }
        let n = sum.count.max(1) as f64;
        Ok(UpdateMetrics {
            policy_loss: sum.m.policy_loss / n,
            value_loss: sum.m.value_loss / n,
            entropy: sum.m.entropy / n,
            reverse_kl: sum.m.reverse_kl / n,
            grad_norm: sum.m.grad_norm / sum.steps.max(1) as f64,
        })
    }

    /// One epoch over `batches`: with `ppo.step_per_minibatch` one clipped
    /// Adam step per minibatch (standard PPO); without (the course), the
    /// minibatches' gradients summed, clipped as a whole, one step.
    pub fn epoch_step(&mut self, batches: &[RolloutBatch], cfg: &OnPolicyConfig, sum: &mut Sums) -> Result<()> {
        let mut acc: Vec<Option<Tensor>> = vec![None; self.params.len()];
        for b in batches {
            let (loss, m) = self.minibatch_loss(b, &cfg.agent)?;
            let grads = loss.backward()?;
            sum.m.policy_loss += m.policy_loss;
            sum.m.value_loss += m.value_loss;
            sum.m.entropy += m.entropy;
            sum.m.reverse_kl += m.reverse_kl;
            sum.count += 1;
            if cfg.ppo.step_per_minibatch {
                let (norm, scale) = clip_grad_norm(&grads, &self.params, cfg.agent.max_grad_norm)?;
                sum.m.grad_norm += norm;
                sum.steps += 1;
                self.opt.step_scaled(&[&grads], scale)?;
            } else {
                for (slot, var) in acc.iter_mut().zip(&self.params) {
                    if let Some(g) = grads.get(var.as_tensor()) {
                        *slot = Some(match slot.take() {
                            Some(s) => (s + g)?,
                            None => g.clone(),
                        });
                    }
                }
            }
        }
        if cfg.ppo.step_per_minibatch {
            return Ok(());
        }
        // A surrogate whose gradient is the accumulated one: Σ_v ⟨v, sg(g_v)⟩.
        let mut total: Option<Tensor> = None;
        for (g, var) in acc.iter().zip(&self.params) {
            if let Some(g) = g {
                let term = (var.as_tensor() * g.detach())?.sum_all()?;
                total = Some(match total {
                    Some(t) => (t + term)?,
                    None => term,
                });
            }
        }
        if let Some(total) = total {
            let grads = total.backward()?;
            let (norm, scale) = clip_grad_norm(&grads, &self.params, cfg.agent.max_grad_norm)?;
            sum.m.grad_norm += norm;
            sum.steps += 1;
            self.opt.step_scaled(&[&grads], scale)?;
        }
        Ok(())
    }

    /// The parameters the optimiser steps (actor, then value net).
    pub fn params(&self) -> &[Var] {
        &self.params
    }

    /// σ of the policy on a batch of observations: (mean over all, smallest
    /// per-dimension mean), the second to spot a dimension whose σ shrinks.
    pub fn actor_std(&self, obs: &Tensor) -> Result<(f64, f64)> {
        match self.actor.dist_with(obs, None, Grad::Frozen)?.std() {
            Std::Tensor(s) => {
                let per_dim = s.mean(0)?.to_vec1::<f32>()?;
                let min = per_dim.iter().copied().fold(f32::INFINITY, f32::min) as f64;
                Ok((s.mean_all()?.to_scalar::<f32>()? as f64, min))
            }
            Std::Fixed(s) => Ok((*s, *s)),
        }
    }
}

impl Checkpoint for Agent {
    fn nets(&self) -> Vec<(&'static str, &dyn Params)> {
        vec![("actor", &self.actor), ("value", &self.value), ("reference", &self.reference)]
    }
}

/// Networks (reference included), Adam moments and RNG.
impl Resumable for Agent {
    fn save_state(&self, st: &mut State, key: &str) -> Result<()> {
        st.put_nets(key, &self.nets());
        let adam = st.put_adam(&format!("{key}/adam"), &self.opt)?;
        st.put_meta(key, &AgentState { rng: RngState::of(&self.rng), adam })
    }

    fn load_state(&mut self, st: &State, key: &str) -> Result<()> {
        let s: AgentState = st.meta(key)?;
        st.load_nets(key, &self.nets())?;
        st.load_adam(&format!("{key}/adam"), &mut self.opt, &s.adam)?;
        self.rng = s.rng.restore()?;
        Ok(())
    }
}

/// The agent's non-array resume state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AgentState {
    rng: RngState,
    adam: Vec<u64>,
}

/// The loop's own counters (saved after each evaluation, which falls between rollouts).
#[derive(Debug, Default, Serialize, Deserialize)]
pub struct LoopState {
    step: u64,
    /// The first frame due for the next evaluation.
    next_eval: u64,
    episodes: Episodes,
    /// Seconds spent collecting rollouts, and the agent steps collected.
    collect_time: f64,
    collected: u64,
}

impl LoopState {
    /// Agent steps taken so far (over every env).
    pub fn step(&self) -> u64 {
        self.step
    }
}

impl PlainState for LoopState {}

crate::csv_row! {
    /// `ppo.csv`: one row per PPO update (means over its minibatches).
    pub struct PpoRow {
        pub frame: u64,
        pub step: u64,
        pub policy_loss: f64,
        pub value_loss: f64,
        pub entropy: f64,
        pub reverse_kl: f64,
        /// Mean reward per step of the rollout.
        pub batch_reward: f64,
        /// Of the normalised advantages.
        pub advantage_mean: f64,
        pub advantage_std: f64,
        /// Of the advantages before normalisation.
        pub raw_advantage_mean: f64,
        pub raw_advantage_std: f64,
        pub returns_mean: f64,
        pub returns_std: f64,
        /// σ of the policy on the rollout's first 256 observations (env 0's
        /// when `num_envs` > 1): the mean, and the smallest per-dimension mean.
        pub actor_std: f64,
        pub actor_std_min: f64,
        pub grad_norm: f64,
    }
}

fn mean_std(x: &[f32]) -> (f64, f64) {
    let n = x.len().max(1) as f64;
    let m = x.iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = x.iter().map(|&v| (v as f64 - m).powi(2)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// The `on_policy` job.
pub fn run(cfg: &OnPolicyConfig, run: &mut RunDir) -> Result<()> {
    let mut clock = Clock::start();
    let model = HammerEnv::load_model(&cfg.env)?;
    let mut agent = Agent::new(&cfg.agent, cfg.seed)?;
    let device = Device::Cpu;
    let (demo_obs, demo_act) = Demos::load(&cfg.demos)?.pairs();
    let n_demo = demo_act.len() / ACT;
    let until = Until::frames(cfg.num_train_frames, cfg.env.action_repeat);
    let eval_every = Every::new(cfg.eval_every_frames);
    // One pool for the env workers and the evaluation episodes.
    let eval_threads = Evaluator::threads(cfg.eval_workers, cfg.num_eval_episodes);
    let pool = Arc::new(Workers::new(cfg.env_threads.min(cfg.num_envs).max(eval_threads))?);
    let envs = (0..cfg.num_envs)
        .map(|k| TapedEnv::new(model.clone(), &cfg.env, derive(cfg.seed, "train_env", k as u64)))
        .collect::<Result<Vec<_>>>()?;
    let mut env = VecEnv::new(envs, pool.clone(), cfg.env_threads)?;
    let mut ls = LoopState::default();
    // Pretraining is skipped on resume; the reference comes from the snapshot too.
    let marks = restore(run, &mut clock, &mut [("agent", &mut agent), ("env", &mut env), ("loop", &mut ls)])?;
    let resumed = marks.is_some();
    if resumed {
        crate::snapshot::ensure_before_end(ls.step, until.total_steps)?;
    }
    let mut logs = HammerLogs::open::<PpoRow>(&run.path, marks.as_ref(), "ppo.csv")?;
    let envs = if cfg.num_envs > 1 {
        format!(
            " ({} envs × {} steps, env_threads={})",
            cfg.num_envs,
            cfg.rollout_length / cfg.num_envs,
            cfg.env_threads
        )
    } else {
        String::new()
    };
    run.say(&format!(
        "on_policy: {n_demo} demo pairs, rollout {} steps{envs}, {} frames",
        cfg.rollout_length, cfg.num_train_frames
    ))?;
    let rollout_frames = cfg.rollout_length as u64 * cfg.env.action_repeat as u64;
    if cfg.eval_every_frames % rollout_frames != 0 {
        let at = eval_frames(rollout_frames, cfg.eval_every_frames, cfg.num_train_frames, 4);
        let at: Vec<String> = at.iter().map(u64::to_string).collect();
        run.say(&format!(
            "note: eval_every_frames={} is not a multiple of a rollout ({rollout_frames} frames): evaluations fall \
             at the first rollout boundary at least that far after the last one, frames {}, …",
            cfg.eval_every_frames,
            at.join(", ")
        ))?;
    }
    if resumed {
        let at = (until.frame(ls.step), ls.step, crate::snapshot::FILE);
        run.say(&format!("resuming at frame {} (step {}) from {}", at.0, at.1, at.2))?;
    }

    // 1. BC pretraining, then freeze the reference (done already when resuming).
    let mut bc_rng = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "bc", 0));
    let steps = if resumed { 0 } else { cfg.pretrain_steps };
    pretrain(steps, &mut logs.pretrain, || {
        let idx: Vec<usize> =
            (0..cfg.pretrain_batch_size).map(|_| rand::Rng::gen_range(&mut bc_rng, 0..n_demo)).collect();
        let o: Vec<f32> = idx.iter().flat_map(|&k| demo_obs[k * OBS..(k + 1) * OBS].iter().copied()).collect();
        let a: Vec<f32> = idx.iter().flat_map(|&k| demo_act[k * ACT..(k + 1) * ACT].iter().copied()).collect();
        let b = idx.len();
        agent.bc(&Tensor::from_vec(o, (b, OBS), &device)?, &Tensor::from_vec(a, (b, ACT), &device)?)
    })?;
    if !resumed {
        agent.freeze_reference()?;
    }

    // 2. PPO.
    let (episodes, workers) = (cfg.num_eval_episodes, cfg.eval_workers);
    let evaluator = Evaluator::on_pool(model.clone(), &cfg.env, cfg.seed, episodes, workers, pool)
        .with(cfg.eval_fresh_starts, cfg.save_video);
    let mut last_success = f64::NAN;
    let mut roll = RolloutBuffer::new(OBS, ACT, cfg.rollout_length);
    let mut bar = Progress::new("on_policy", cfg.num_train_frames, "frames");
    bar.set(until.frame(ls.step));
    ls.episodes.start_clock(until.frame(ls.step));
    loop {
        check_interrupt()?;
        let frame = until.frame(ls.step);
        stall_hook(frame);
        let last = ls.step >= until.total_steps;
        if frame >= ls.next_eval || last {
            ls.next_eval = eval_every.after(frame);
            let at = At { frame, step: ls.step, episode: ls.episodes.count, last };
            let policy = mean_action(&agent.actor, None);
            let parts: [(&str, &dyn Resumable); 3] = [("agent", &agent), ("env", &env), ("loop", &ls)];
            let r = evaluator.step(run, &mut logs, &policy, at, &clock, |p| agent.save(p), &parts)?;
            if frame == 0 {
                run.say(&format!("BC-only policy (frame 0): eval success {:.2}", r.success_rate))?;
            }
            last_success = r.success_rate;
            bar.message(format!("eval success {:.2}", r.success_rate));
        }
        if last {
            break;
        }

        // Collect a rollout (sampled actions, old log-probs), then values under no gradient.
        let t0 = Instant::now();
        roll.clear();
        let steps_this = (cfg.rollout_length as u64).min(until.total_steps - ls.step) as usize;
        let segments = collect(&mut agent, &mut env, steps_this, &mut ls, &mut logs, (&until, &clock))?;
        let obs_all: Vec<f32> = segments.iter().flat_map(|s| s.rows.iter().flat_map(|r| r.0)).collect();
        let next_obs: Vec<f32> = segments.iter().flat_map(|s| s.next_obs.iter().copied()).collect();
        let values = agent.values(&obs_all)?;
        let next_values = agent.values(&next_obs)?;
        fill(&mut roll, &segments, &values, &next_values, cfg.ppo.bootstrap_time_limit)?;
        ls.collect_time += t0.elapsed().as_secs_f64();
        ls.collected += steps_this as u64;

        // GAE and the update.
        let raw = roll.finish(cfg.agent.gamma as f32, cfg.agent.gae_lambda as f32).to_vec();
        let (raw_advantage_mean, raw_advantage_std) = mean_std(&raw);
        let (returns_mean, returns_std) = mean_std(roll.returns());
        let batch_reward = roll.rewards().iter().map(|&r| r as f64).sum::<f64>() / roll.len().max(1) as f64;
        roll.normalize_advantages();
        let (advantage_mean, advantage_std) = mean_std(roll.advantages());
        let m = agent.update(&roll, cfg)?;
        let n_probe = roll.len().min(256);
        let probe = Tensor::from_slice(&roll.observations()[..OBS * n_probe], (n_probe, OBS), &device)?;
        let (actor_std, actor_std_min) = agent.actor_std(&probe)?;
        logs.learner.write(&PpoRow {
            frame: until.frame(ls.step),
            step: ls.step,
            policy_loss: m.policy_loss,
            value_loss: m.value_loss,
            entropy: m.entropy,
            reverse_kl: m.reverse_kl,
            batch_reward,
            advantage_mean,
            advantage_std,
            raw_advantage_mean,
            raw_advantage_std,
            returns_mean,
            returns_std,
            actor_std,
            actor_std_min,
            grad_norm: m.grad_norm,
        })?;
        bar.set(until.frame(ls.step));
    }
    bar.finish();
    let collection =
        format!("; rollout collection {:.0} agent steps/s", ls.collected as f64 / ls.collect_time.max(1e-9));
    crate::harness::say_done(run, "on_policy", cfg.num_train_frames, &clock, last_success, &collection)?;
    Ok(())
}

/// One collected step: observation, action, log-prob, reward, episode end.
pub type Collected = ([f32; OBS], [f32; ACT], f32, f32, bool);

/// One env's part of a rollout: its steps and the observation each led to
/// (before any reset).
pub struct Segment {
    pub rows: Vec<Collected>,
    pub next_obs: Vec<f32>,
}

/// Put the envs' segments into `roll`, one env's stream after the other, with
/// V(s) and V(s′) of each step (`values`, `next_values`: the same order). GAE's
/// recursion stops at each stream's end, whose step bootstraps from V of its
/// next observation (unless the episode ended there and time limits mask it).
pub fn fill(
    roll: &mut RolloutBuffer,
    segments: &[Segment],
    values: &[f32],
    next_values: &[f32],
    bootstrap_time_limit: bool,
) -> Result<()> {
    let rows = segments.iter().flat_map(|s| s.rows.iter().enumerate().map(move |(t, r)| (r, t + 1 == s.rows.len())));
    for (k, ((o, a, logp, rew, done), stream_end)) in rows.enumerate() {
        roll.push(RolloutStep {
            obs: o,
            act: a,
            log_prob: *logp,
            rew: *rew,
            value: values[k],
            next_value: next_values[k],
            terminal: *done && !bootstrap_time_limit,
            episode_end: *done || stream_end,
        })?;
    }
    Ok(())
}

/// Collect `steps` agent steps over the envs in lockstep (env k takes
/// `steps / num_envs` of them, one more for the first `steps % num_envs`),
/// counting steps and writing `train.csv` rows in (time, env) order.
pub fn collect(
    agent: &mut Agent,
    env: &mut VecEnv<TapedEnv>,
    steps: usize,
    ls: &mut LoopState,
    logs: &mut HammerLogs,
    (until, clock): (&Until, &Clock),
) -> Result<Vec<Segment>> {
    let n = env.len();
    let (per, extra) = (steps / n, steps % n);
    let mut segments: Vec<Segment> = (0..n)
        .map(|k| {
            let len = per + usize::from(k < extra);
            Segment { rows: Vec::with_capacity(len), next_obs: Vec::with_capacity(len * OBS) }
        })
        .collect();
    let mut collected = 0;
    for t in 0..per + usize::from(extra > 0) {
        let active = if t < per { n } else { extra };
        ls.episodes.new_tick();
        let obs: Vec<[f32; OBS]> = env.envs()[..active].iter().map(|e| *e.obs()).collect();
        let (acts, logps) = agent.sample_batch(obs.as_flattened())?;
        let outs = env.step(&acts)?;
        for (k, out) in outs.into_iter().enumerate() {
            let seg = &mut segments[k];
            seg.rows.push((obs[k], acts[k], logps[k], out.reward, out.done));
            seg.next_obs.extend_from_slice(&out.obs);
            collected += 1;
            ls.episodes.step_env(k, out.reward);
            ls.step += 1;
            if out.done {
                let at = (until.frame(ls.step), ls.step);
                ls.episodes.end_env(k, &mut logs.train, at, until.repeat, clock.elapsed(), collected)?;
            }
        }
    }
    Ok(segments)
}

/// Per action dimension, the median and the minimum of σ(s) over observations
/// `obs` (row-major `[n, 39]`): how far BC shrank each dimension's σ.
pub fn std_profile(actor: &Actor, obs: &[f32]) -> Result<Vec<(f64, f64)>> {
    let n = obs.len() / OBS;
    if n == 0 {
        bail!("no observations to measure σ on");
    }
    let o = Tensor::from_slice(&obs[..n * OBS], (n, OBS), &Device::Cpu)?;
    let s = match actor.dist_with(&o, None, Grad::Frozen)?.std() {
        Std::Tensor(t) => t.broadcast_as((n, ACT))?.to_vec2::<f32>()?,
        Std::Fixed(v) => vec![vec![*v as f32; ACT]; n],
    };
    Ok((0..ACT)
        .map(|d| {
            let mut col: Vec<f32> = s.iter().map(|row| row[d]).collect();
            col.sort_by(f32::total_cmp);
            (col[col.len() / 2] as f64, col[0] as f64)
        })
        .collect())
}

/// The first `n` frames PPO evaluates at: 0, then the first rollout boundary
/// (every `rollout_frames`) at least `every` frames after the previous evaluation.
pub fn eval_frames(rollout_frames: u64, every: u64, total: u64, n: usize) -> Vec<u64> {
    let (mut f, mut next, mut at) = (0u64, every, vec![0]);
    while at.len() < n && f < total {
        f = (f + rollout_frames).min(total);
        if f >= next || f == total {
            at.push(f);
            next = f + every;
        }
    }
    at
}

/// `hammerlab eval RUN_DIR` for PPO runs; also prints σ per action dimension
/// of the policy and of the BC reference on the demo states.
pub fn eval_checkpoint(cfg: &OnPolicyConfig, run_dir: &Path) -> Result<EvalResult> {
    let agent = Agent::new(&cfg.agent, cfg.seed)?;
    agent.load(&run_dir.join("checkpoint.safetensors"))?;
    // The σ lines are extra information: without the demos they are skipped
    // with a warning, and the evaluation itself still runs.
    match Demos::load(&cfg.demos) {
        Ok(demos) => {
            let (demo_obs, _) = demos.pairs();
            for (name, actor) in [("policy", &agent.actor), ("reference", &agent.reference)] {
                let cells: Vec<String> = std_profile(actor, &demo_obs)?
                    .iter()
                    .zip(["x", "y", "z", "grip"])
                    .map(|((med, min), d)| format!("{d} {med:.4} (min {min:.5})"))
                    .collect();
                println!("{name} σ on the demo states, median per dimension: {}", cells.join(", "));
            }
        }
        Err(e) => eprintln!("hammerlab: σ per dimension skipped: {}", crate::error::one_line(&e)),
    }
    let evaluator =
        Evaluator::new(HammerEnv::load_model(&cfg.env)?, &cfg.env, cfg.seed, cfg.num_eval_episodes, cfg.eval_workers)?
            .with(cfg.eval_fresh_starts, cfg.save_video);
    let r = evaluator.reevaluate(run_dir, &mean_action(&agent.actor, None));
    r
}

/// `hammerlab render --policy RUN_DIR`: the checkpoint's mean action filmed
/// on the run's first evaluation episodes.
pub fn render_checkpoint(cfg: &OnPolicyConfig, run_dir: &Path, film: &Filming) -> Result<Vec<EpisodeStats>> {
    let agent = Agent::new(&cfg.agent, cfg.seed)?;
    agent.load(&run_dir.join("checkpoint.safetensors"))?;
    let evaluator = Evaluator::new(HammerEnv::load_model(&cfg.env)?, &cfg.env, cfg.seed, film.episodes, 1)?
        .with(cfg.eval_fresh_starts, false);
    let stats = evaluator.film(&mean_action(&agent.actor, None), film);
    stats
}

#[cfg(test)]
mod tests {
    use super::{fill, Segment, ACT, OBS};
    use crate::buffers::rollout::RolloutBuffer;

    fn segment(rewards: &[f32], done_at: Option<usize>) -> Segment {
        let rows =
            rewards.iter().enumerate().map(|(t, &r)| ([0.0; OBS], [0.0; ACT], 0.0, r, done_at == Some(t))).collect();
        Segment { rows, next_obs: vec![0.0; rewards.len() * OBS] }
    }

    /// Two env streams of two steps, V ≡ 0 except V(s′) = 10 at the first
    /// stream's last step, γ = λ = 1: each stream's advantages are its own
    /// rewards-to-go plus its own bootstrap; the second stream's rewards never
    /// reach the first one.
    #[test]
    fn gae_runs_per_env_stream() {
        let segs = [segment(&[0.0, 0.0], None), segment(&[1.0, 1.0], None)];
        let mut roll = RolloutBuffer::new(OBS, ACT, 4);
        fill(&mut roll, &segs, &[0.0; 4], &[0.0, 10.0, 0.0, 0.0], false).unwrap();
        let adv = roll.finish(1.0, 1.0).to_vec();
        assert_eq!(adv, [10.0, 10.0, 2.0, 1.0]);
        // An episode end inside a stream masks its bootstrap (course: time limits too) and cuts the recursion.
        let segs = [segment(&[0.0, 3.0, 0.0], Some(1))];
        let mut roll = RolloutBuffer::new(OBS, ACT, 3);
        fill(&mut roll, &segs, &[0.0; 3], &[0.0, 5.0, 7.0], false).unwrap();
        assert_eq!(roll.finish(1.0, 1.0).to_vec(), [3.0, 3.0, 7.0]);
        let mut roll = RolloutBuffer::new(OBS, ACT, 3);
        fill(&mut roll, &segs, &[0.0; 3], &[0.0, 5.0, 7.0], true).unwrap();
        assert_eq!(roll.finish(1.0, 1.0).to_vec(), [8.0, 8.0, 7.0], "bootstrap_time_limit bootstraps at the end");
    }
}
