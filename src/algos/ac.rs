//! BC + off-policy actor-critic on the hammer task (CS224R HW2 2026 P3,
//! the handout's Problem 3 and the course's starter code), read top to bottom:
//! config, agent (act / bc / update_critic / update_actor), then the training
//! loop.
//!
//! - Actor: obs → 256 → 256 → 4, tanh mean, TruncatedNormal with fixed σ.
//! - N critics on concat(obs, act) with LayerNorm; EMA targets (τ).
//! - Target y = r + γⁿ · min(Q̄_i, Q̄_j)(s′, a′), i ≠ j drawn at random,
//!   a′ ~ π(s′) with noise clip; loss Σ_i mean (Q_i − sg(y))².
//! - Actor loss −(1/N) Σ_i Q_i(s, a), a ~ π(s); BC loss −log π(a|s) on demos.
//! - 2000 BC steps first; then per agent step `utd` critic updates on fresh
//!   batches and, after `warmup` frames, one actor update, plus a BC step every
//!   `bc_freq` agent steps. The replay buffer starts with the demos.

use crate::buffers::replay::{Batch, ReplayConfig};
use crate::envs::hammer::{HammerConfig, HammerEnv, ACT, OBS};
use crate::envs::tape::TapedEnv;
use crate::error::{at_least, within, ConfigError};
use crate::harness::evaluate::{mean_action, EpisodeStats, EvalResult, Filming};
use crate::harness::{
    demos::{pretrain, Demos},
    episodes::Episodes,
    eval::{At, Evaluator},
    logs::HammerLogs,
    require, restore,
    schedule::{Every, Until},
    stall_hook, Clock, JobConfig,
};
use crate::logging::{check_interrupt, Mean, Progress, RunDir};
use crate::nets::{
    join, soft_update,
    tape::{Tape, Want},
    Actor, ActorConfig, Adam, AdamConfig, Checkpoint, CriticConfig, CriticEnsemble, Grad, Params,
};
use crate::{seeding::derive, seeding::RngState, snapshot::PlainState, snapshot::Resumable, snapshot::State};
use anyhow::{bail, Result};
use candle_core::{Device, Tensor, Var, D};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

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

/// Actor, critics, targets and their optimisers.
pub struct Agent {
    pub actor: Actor,
    pub critics: CriticEnsemble,
    pub targets: CriticEnsemble,
    actor_opt: Adam,
    /// One Adam per critic (Adam is elementwise: the same as one over all),
    /// so that halves of the ensemble can update on two threads.
    critic_opts: Vec<Adam>,
    /// Scratch of the critic and actor updates' hand-differentiated passes,
    /// one per learner thread.
    tapes: Vec<Tape>,
    cfg: AgentConfig,
    rng: ChaCha8Rng,
    device: Device,
}

/// The TD target of a batch (see [`Agent::td_target`]).
pub struct TdTarget {
    /// r + γⁿ·min(Q̄_i, Q̄_j)(s′, a′), `[B, 1]`, no gradient.
    pub y: Tensor,
    /// min(Q̄_i, Q̄_j)(s′, a′), `[B, 1]`.
    pub min_q: Tensor,
    /// a′ ~ π(s′), `[B, act]`.
    pub next_act: Tensor,
    pub pair: [usize; 2],
}

/// What one critic update measured.
#[derive(Debug, Clone, Copy, Default)]
pub struct CriticMetrics {
    pub critic_loss: f64,
    pub critic_q_mean: f64,
    pub target_q_mean: f64,
    /// The two target critics drawn for the min.
    pub pair: (usize, usize),
}

impl Agent {
    pub fn new(cfg: &AgentConfig, seed: u64) -> Result<Self> {
        let device = Device::Cpu;
        let mut init = ChaCha8Rng::seed_from_u64(derive(seed, "init", 0));
        let actor_cfg = ActorConfig { hidden: cfg.hidden_dim, ..ActorConfig::off_policy(OBS, ACT) };
        let actor = Actor::new(&actor_cfg, &device, &mut init)?;
        let critic_cfg =
            CriticConfig { obs_dim: OBS, act_dim: ACT, hidden: cfg.hidden_dim, num_critics: cfg.num_critics };
        let critics = CriticEnsemble::new(&critic_cfg, &device, &mut init)?;
        let targets = critics.deep_clone()?;
        let actor_opt = Adam::new(actor.vars(), AdamConfig::new(cfg.lr));
        let critic_opts =
            (0..cfg.num_critics).map(|i| Adam::new(critics.member_vars(i), AdamConfig::new(cfg.lr))).collect();
        let rng = ChaCha8Rng::seed_from_u64(derive(seed, "agent", 0));
        let tapes = vec![Tape::default(), Tape::default()];
        Ok(Agent { actor, critics, targets, actor_opt, critic_opts, tapes, cfg: cfg.clone(), rng, device })
    }

    /// An action for one observation: the mean (eval) or a sample (no clip).
    pub fn act(&mut self, obs: &[f32; OBS], eval: bool) -> Result<[f32; ACT]> {
        let a = self.actor.act(obs, Some(self.cfg.stddev), eval, &mut self.rng)?;
        let mut out = [0f32; ACT];
        out.copy_from_slice(&a);
        Ok(out)
    }

    /// One BC step: −log π(a|s) summed over action dims, mean over the batch.
    pub fn bc(&mut self, batch: &Batch) -> Result<f64> {
        let dist = self.actor.dist(&batch.obs, Some(self.cfg.stddev))?;
        let loss = dist.log_prob(&batch.act)?.sum(D::Minus1)?.mean_all()?.neg()?;
        let value = finite(&loss, "bc_loss")?;
        self.actor_opt.step(&loss.backward()?)?;
        Ok(value)
    }

    /// The TD target of `batch`: y = r + γⁿ·min(Q̄_i, Q̄_j)(s′, a′) with a′ ~ π(s′)
    /// (noise clipped) and i ≠ j drawn at random from the target critics;
    /// `[B, 1]`, with the min term, a′ and the pair.
    pub fn td_target(&mut self, batch: &Batch) -> Result<TdTarget> {
        let (std, clip) = (self.cfg.stddev, self.cfg.stddev_clip);
        let parallel = self.cfg.learner_threads > 1;
        let dist = if parallel {
            self.actor.dist_frozen_split(&batch.next_obs, Some(std))?
        } else {
            self.actor.dist_with(&batch.next_obs, Some(std), Grad::Frozen)?
        };
        let next_act = dist.sample(Some(clip), &mut self.rng)?;
        let (target_q, pair) = self.targets.min_of_random_pair(&batch.next_obs, &next_act, &mut self.rng, parallel)?;
        let y = (&batch.rew + (&batch.discount * &target_q)?)?.detach();
        Ok(TdTarget { y, min_q: target_q, next_act, pair })
    }

    /// One critic update on `batch`, then the EMA of the targets. Each member's
    /// gradient comes from a hand-differentiated pass (`Mlp::forward_taped`,
    /// `backward_taped`) into reused buffers: bitwise the result of
    /// [`Agent::update_critic_autograd`] (tested), without candle's graph.
    pub fn update_critic(&mut self, batch: &Batch) -> Result<CriticMetrics> {
        self.critic_update(batch, true)
    }

    /// The same update through candle's autograd: Σ_i MSE(Q_i, y) as one graph
    /// and one `backward()` (per half of the ensemble with two threads). The
    /// reference [`Agent::update_critic`] is tested against.
    pub fn update_critic_autograd(&mut self, batch: &Batch) -> Result<CriticMetrics> {
        self.critic_update(batch, false)
    }

    fn critic_update(&mut self, batch: &Batch, taped: bool) -> Result<CriticMetrics> {
        let (n, tau) = (self.critics.len(), self.cfg.critic_target_tau);
        let split = self.cfg.learner_threads > 1;
        let TdTarget { y, min_q: target_q, pair: [i, j], .. } = self.td_target(batch)?;
        let x = CriticEnsemble::input(&batch.obs, &batch.act)?;
        let data = Members {
            critics: &self.critics,
            targets: &self.targets,
            x: &x,
            y: &y,
            tau,
            xs: x.flatten_all()?.to_vec1::<f32>()?,
            ys: y.flatten_all()?.to_vec1::<f32>()?,
        };
        // Members lo..lo+k: MSE(Q_i, y), each member's Adam step and EMA.
        // Members are independent given y, so halves can run on two threads.
        let data = &data;
        let update = move |lo: usize, opts: &mut [Adam], tape: &mut Tape| {
            if taped {
                data.update_taped(lo, opts, tape)
            } else {
                data.update_graph(lo, opts)
            }
        };
        let (loss, qsum) = if split && n > 1 {
            let (first, second) = self.critic_opts.split_at_mut(n / 2);
            let (t1, t2) = self.tapes.split_at_mut(1);
            let (a, b) = join(|| update(0, first, &mut t1[0]), || update(n / 2, second, &mut t2[0]));
            let (a, b) = (a?, b?);
            (a.0 + b.0, a.1 + b.1)
        } else {
            update(0, &mut self.critic_opts, &mut self.tapes[0])?
        };
        if !loss.is_finite() {
            bail!("critic_loss is {loss}: training diverged (NaN/inf in a loss)");
        }
        Ok(CriticMetrics {
            critic_loss: loss,
            critic_q_mean: qsum / n as f64,
            target_q_mean: target_q.mean_all()?.to_scalar::<f32>()? as f64,
            pair: (i, j),
        })
    }

    /// One actor update: maximise the ensemble's mean Q of a ~ π(s) (policy
    /// step only). ∂loss/∂a through the frozen critics comes from their
    /// hand-differentiated passes (`Want::Input`), then the actor's backward
    /// from Σ a ⊙ sg(∂loss/∂a): bitwise [`Agent::update_actor_autograd`] (tested).
    pub fn update_actor(&mut self, obs: &Tensor) -> Result<f64> {
        self.actor_update(obs, true)
    }

    /// The same update with the critics inside candle's graph (the reference).
    pub fn update_actor_autograd(&mut self, obs: &Tensor) -> Result<f64> {
        self.actor_update(obs, false)
    }

    fn actor_update(&mut self, obs: &Tensor, taped: bool) -> Result<f64> {
        let a = self.actor.dist(obs, Some(self.cfg.stddev))?.sample(Some(self.cfg.stddev_clip), &mut self.rng)?;
        let n = self.critics.len();
        let bsz = obs.dim(0)?;
        if self.cfg.learner_threads < 2 || n < 2 {
            let loss = if taped {
                // loss = −mean over [N, B] of Q: each Q's gradient is (0 − 1)·(1/NB) + 0.
                let dq = (0.0f32 - 1.0) * (1.0 / (n * bsz) as f64) as f32 + 0.0;
                let xs = CriticEnsemble::input(obs, &a.detach())?.flatten_all()?.to_vec1::<f32>()?;
                let (g, qs) = action_grad(&self.critics, &xs, bsz, 0..n, dq, &mut self.tapes[0])?;
                let loss = Tensor::stack(&qs, 0)?.mean_all()?.neg()?;
                let value = finite(&loss, "actor_loss")?;
                self.actor_opt.step(&(&a * g)?.sum_all()?.backward()?)?;
                return Ok(value);
            } else {
                let all: Vec<usize> = (0..n).collect();
                self.critics.forward_members(obs, &a, &all, Grad::Frozen)?.mean_all()?.neg()?
            };
            let value = finite(&loss, "actor_loss")?;
            self.actor_opt.step(&loss.backward()?)?;
            return Ok(value);
        }
        // Two-stage backprop so the critics can run on two threads: first
        // G = ∂loss/∂a through the frozen critics (halves in parallel), then
        // the actor's gradient from the surrogate Σ a ⊙ sg(G).
        let a_leaf = Var::from_tensor(&a.detach())?;
        let x = CriticEnsemble::input(obs, a_leaf.as_tensor())?;
        let xs = x.flatten_all()?.to_vec1::<f32>()?;
        let (critics, x, a_leaf, xs) = (&self.critics, &x, &a_leaf, &xs);
        // Σ_{m in half} Σ_b Q_m and its gradient with respect to a.
        let half = move |lo: usize, hi: usize, tape: &mut Tape| -> candle_core::Result<(f32, Tensor)> {
            let mut total: Option<Tensor> = None;
            let g = if taped {
                let (g, qs) = action_grad(critics, xs, bsz, lo..hi, 1.0, tape)?;
                for q in qs {
                    let q = q.sum_all()?;
                    total = Some(match total {
                        None => q,
                        Some(t) => (t + q)?,
                    });
                }
                g
            } else {
                for m in lo..hi {
                    let q = critics.forward_member(m, x, Grad::Frozen)?.sum_all()?;
                    total = Some(match total {
                        None => q,
                        Some(t) => (t + q)?,
                    });
                }
                let g = total.as_ref().expect("non-empty half").backward()?;
                g.get(a_leaf.as_tensor()).expect("the gradient reaches the action").clone()
            };
            Ok((total.expect("non-empty half").to_scalar::<f32>()?, g))
        };
        let (t1, t2) = self.tapes.split_at_mut(1);
        let (r1, r2) = join(|| half(0, n / 2, &mut t1[0]), || half(n / 2, n, &mut t2[0]));
        let ((s1, g1), (s2, g2)) = (r1?, r2?);
        let scale = -1.0 / (n * bsz) as f64;
        let g = ((g1 + g2)? * scale)?;
        let surrogate = (&a * g)?.sum_all()?;
        self.actor_opt.step(&surrogate.backward()?)?;
        let value = (s1 + s2) as f64 * scale;
        if !value.is_finite() {
            bail!("actor_loss is {value}: training diverged (NaN/inf in a loss)");
        }
        Ok(value)
    }

    pub fn device(&self) -> &Device {
        &self.device
    }
}

/// What a critic update's members share: the networks, the input
/// `x = concat(obs, act)` and the target `y` (tensors, and as slices).
struct Members<'a> {
    critics: &'a CriticEnsemble,
    targets: &'a CriticEnsemble,
    x: &'a Tensor,
    y: &'a Tensor,
    xs: Vec<f32>,
    ys: Vec<f32>,
    tau: f64,
}

impl Members<'_> {
    /// Members lo..lo+opts.len(), each through its tape: (Σ losses, Σ mean Q).
    fn update_taped(&self, lo: usize, opts: &mut [Adam], tape: &mut Tape) -> candle_core::Result<(f64, f64)> {
        let bsz = self.ys.len();
        // ∂/∂q of mean (q − y)² as candle's backward forms it: the mean's
        // gradient 1·(1/B) + 0, times (q − y), times 2, plus 0.
        let r = 1.0f32 * (1.0 / bsz as f64) as f32 + 0.0;
        let mut dq = vec![0f32; bsz];
        let (mut total, mut qsum): (Option<Tensor>, f64) = (None, 0.0);
        for (k, opt) in opts.iter_mut().enumerate() {
            let member = self.critics.member(lo + k);
            let q = member.forward_taped(&self.xs, bsz, tape)?;
            for ((d, &q), &y) in dq.iter_mut().zip(q).zip(&self.ys) {
                *d = ((q - y) * r) * 2.0 + 0.0;
            }
            // The loss and mean Q from the same candle ops as the graph path.
            let q = Tensor::from_slice(q, (bsz, 1), self.x.device())?;
            qsum += q.mean_all()?.to_scalar::<f32>()? as f64;
            let l = (q - self.y)?.sqr()?.mean_all()?;
            total = Some(match total {
                None => l,
                Some(t) => (t + l)?,
            });
            member.backward_taped(&self.xs, &dq, tape, Want::Params)?;
            opt.step_slices_ema(&tape.grads, &self.targets.member_vars(lo + k), self.tau)?;
        }
        let Some(total) = total else { return Ok((0.0, 0.0)) };
        Ok((total.to_scalar::<f32>()? as f64, qsum))
    }

    /// The same through one candle graph and `backward()`.
    fn update_graph(&self, lo: usize, opts: &mut [Adam]) -> candle_core::Result<(f64, f64)> {
        let (mut total, mut qsum): (Option<Tensor>, f64) = (None, 0.0);
        for m in lo..lo + opts.len() {
            let q = self.critics.forward_member(m, self.x, Grad::Track)?;
            qsum += q.mean_all()?.to_scalar::<f32>()? as f64;
            let l = (q - self.y)?.sqr()?.mean_all()?;
            total = Some(match total {
                None => l,
                Some(t) => (t + l)?,
            });
        }
        let Some(total) = total else { return Ok((0.0, 0.0)) };
        let grads = total.backward()?;
        for (k, opt) in opts.iter_mut().enumerate() {
            opt.step(&grads)?;
            soft_update(&self.critics.member_vars(lo + k), &self.targets.member_vars(lo + k), self.tau)?;
        }
        Ok((total.to_scalar::<f32>()? as f64, qsum))
    }
}

/// Networks, targets, optimiser moments and RNG.
impl Resumable for Agent {
    fn save_state(&self, st: &mut State, key: &str) -> Result<()> {
        st.put_nets(key, &self.nets());
        let actor_adam = st.put_adam(&format!("{key}/adam/actor"), &self.actor_opt)?;
        let critic_adams = self
            .critic_opts
            .iter()
            .enumerate()
            .map(|(i, o)| st.put_adam(&format!("{key}/adam/critic{i}"), o))
            .collect::<Result<Vec<_>>>()?;
        st.put_meta(key, &AgentState { rng: RngState::of(&self.rng), actor_adam, critic_adams })
    }

    fn load_state(&mut self, st: &State, key: &str) -> Result<()> {
        let s: AgentState = st.meta(key)?;
        st.load_nets(key, &self.nets())?;
        st.load_adam(&format!("{key}/adam/actor"), &mut self.actor_opt, &s.actor_adam)?;
        if s.critic_adams.len() != self.critic_opts.len() {
            bail!("resume state has {} critic optimisers, the agent {}", s.critic_adams.len(), self.critic_opts.len());
        }
        for (i, (o, t)) in self.critic_opts.iter_mut().zip(&s.critic_adams).enumerate() {
            st.load_adam(&format!("{key}/adam/critic{i}"), o, t)?;
        }
        self.rng = s.rng.restore()?;
        Ok(())
    }
}

/// The agent's non-array resume state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AgentState {
    rng: RngState,
    actor_adam: Vec<u64>,
    critic_adams: Vec<Vec<u64>>,
}

impl Checkpoint for Agent {
    fn nets(&self) -> Vec<(&'static str, &dyn Params)> {
        vec![("actor", &self.actor), ("critic", &self.critics), ("critic_target", &self.targets)]
    }
}

crate::csv_row! {
    /// `learner.csv`: learner metrics, averaged over the steps since the last row.
    #[derive(Debug, Default, Clone, Serialize, Deserialize)]
    pub struct LearnerRow {
        pub frame: u64,
        pub step: u64,
        pub critic_loss: Mean,
        pub critic_q_mean: Mean,
        pub target_q_mean: Mean,
        pub actor_loss: Mean,
        pub bc_loss: Mean,
    }
}

/// The loop's own counters (saved after each evaluation).
#[derive(Debug, Default, Serialize, Deserialize)]
struct LoopState {
    /// The agent step whose evaluation was the last thing done.
    step: u64,
    episodes: Episodes,
    /// The learner metrics since the last `learner.csv` row.
    means: LearnerRow,
}

impl PlainState for LoopState {}

/// Σ over `members` of ∂(Σ_b dq·Q_m)/∂a at `xs = concat(obs, a)` (`[bsz, act]`;
/// the members' input gradients summed last member first, the order in which
/// candle's backward accumulates them), and each member's Q (`[bsz, 1]`, in
/// member order).
fn action_grad(
    critics: &CriticEnsemble,
    xs: &[f32],
    bsz: usize,
    members: std::ops::Range<usize>,
    dq: f32,
    tape: &mut Tape,
) -> candle_core::Result<(Tensor, Vec<Tensor>)> {
    let dq = vec![dq; bsz];
    let (mut acc, mut qs): (Vec<f32>, Vec<Tensor>) = (Vec::new(), Vec::new());
    for m in members.rev() {
        let member = critics.member(m);
        let q = member.forward_taped(xs, bsz, tape)?;
        qs.push(Tensor::from_slice(q, (bsz, 1), &Device::Cpu)?);
        let dx = member.backward_taped(xs, &dq, tape, Want::Input)?;
        if acc.is_empty() {
            acc = dx.iter().map(|&v| 0.0 + v).collect();
        } else {
            for (s, &v) in acc.iter_mut().zip(dx) {
                *s += v;
            }
        }
    }
    qs.reverse();
    let cols = xs.len() / bsz;
    let obs_dim = critics.config().obs_dim;
    let g: Vec<f32> = acc.chunks_exact(cols).flat_map(|row| row[obs_dim..].iter().copied()).collect();
    Ok((Tensor::from_vec(g, (bsz, cols - obs_dim), &Device::Cpu)?, qs))
}

fn finite(t: &Tensor, name: &str) -> Result<f64> {
    let v = t.to_scalar::<f32>()? as f64;
    if !v.is_finite() {
        bail!("{name} is {v}: training diverged (NaN/inf in a loss)");
    }
    Ok(v)
}

/// The `off_policy` job.
pub fn run(cfg: &OffPolicyConfig, run: &mut RunDir) -> Result<()> {
    let mut clock = Clock::start();
    let model = HammerEnv::load_model(&cfg.env)?;
    let mut agent = Agent::new(&cfg.agent, cfg.seed)?;
    let mut demos = Demos::load(&cfg.demos)?;
    let replay_cfg = |stream: &str, nstep: usize| ReplayConfig {
        obs_dim: OBS,
        act_dim: ACT,
        capacity: cfg.replay_buffer_size,
        nstep,
        gamma: cfg.discount,
        seed: derive(cfg.seed, stream, 0),
    };
    let mut replay = demos.replay_buffer(replay_cfg("replay", cfg.nstep))?;
    // BC batches come from the demos only (one-step windows: only (s, a) is used).
    let mut demo_buf = demos.replay_buffer(replay_cfg("demos", 1))?;
    let mut env = TapedEnv::new(model.clone(), &cfg.env, derive(cfg.seed, "train_env", 0))?;
    let until = Until::frames(cfg.num_train_frames, cfg.env.action_repeat);
    let (eval_every, log_every) = (Every::new(cfg.eval_every_frames), Every::new(cfg.log_every_frames));
    let mut ls = LoopState::default();
    // The replay buffer's unfinished episode is in the snapshot too.
    let marks = restore(
        run,
        &mut clock,
        &mut [
            ("agent", &mut agent),
            ("replay", &mut replay),
            ("demo_rng", demo_buf.rng_mut()),
            ("demos", &mut demos),
            ("env", &mut env),
            ("loop", &mut ls),
        ],
    )?;
    let resumed = marks.is_some();
    if resumed {
        crate::snapshot::ensure_before_end(ls.step, until.total_steps)?;
    } else {
        replay.start_episode(env.obs())?;
    }
    let mut logs = HammerLogs::open::<LearnerRow>(&run.path, marks.as_ref(), "learner.csv")?;
    run.say(&format!(
        "off_policy: {} demos ({} transitions), N={} critics, utd={}, {} frames",
        demo_buf.num_episodes(),
        demo_buf.len(),
        cfg.agent.num_critics,
        cfg.utd,
        cfg.num_train_frames
    ))?;
    if resumed {
        let at = (until.frame(ls.step), ls.step, crate::snapshot::FILE);
        run.say(&format!("resuming at frame {} (step {}) from {}", at.0, at.1, at.2))?;
    }

    // 1. Behaviour cloning on the demos (done already when resuming).
    let device = agent.device().clone();
    let steps = if resumed { 0 } else { cfg.pretrain_steps };
    pretrain(steps, &mut logs.pretrain, || agent.bc(&demo_buf.sample(cfg.batch_size, &device)?))?;

    // 2. RL with the replay buffer.
    let evaluator = Evaluator::new(model.clone(), &cfg.env, cfg.seed, cfg.num_eval_episodes, cfg.eval_workers)?
        .with(cfg.eval_fresh_starts, cfg.save_video);
    let (mut last_success, first_step) = (f64::NAN, ls.step);
    let mut bar = Progress::new("off_policy", cfg.num_train_frames, "frames");
    bar.set(until.frame(ls.step));
    ls.episodes.start_clock(until.frame(ls.step));
    for step in first_step..=until.total_steps {
        check_interrupt()?;
        let frame = until.frame(step);
        stall_hook(frame);
        // A resumed run's first step was evaluated before the snapshot.
        let evaluated = resumed && step == first_step;
        if (eval_every.at(frame) || step == until.total_steps) && !evaluated {
            let last = step == until.total_steps;
            ls.step = step;
            let at = At { frame, step, episode: ls.episodes.count, last };
            let policy = mean_action(&agent.actor, Some(cfg.agent.stddev));
            let parts: [(&str, &dyn Resumable); 6] = [
                ("agent", &agent),
                ("replay", &replay),
                ("demo_rng", demo_buf.rng()),
                ("demos", &demos),
                ("env", &env),
                ("loop", &ls),
            ];
            let r = evaluator.step(run, &mut logs, &policy, at, &clock, |p| agent.save(p), &parts)?;
            last_success = r.success_rate;
            bar.message(format!("eval success {:.2}", r.success_rate));
        }
        if step == until.total_steps {
            break;
        }

        // Act and store.
        let a = agent.act(env.obs(), false)?;
        let out = env.step(&a)?;
        replay.push(&a, out.reward, 1.0, &out.obs, out.done)?;
        ls.episodes.step(out.reward);
        let next = until.frame(step + 1);
        if out.done {
            ls.episodes.end(&mut logs.train, (next, step + 1), until.repeat, clock.elapsed(), replay.len())?;
            replay.start_episode(env.reset()?)?;
        }

        // Learn.
        let mut last_batch = None;
        for _ in 0..cfg.utd {
            let batch = replay.sample(cfg.batch_size, &device)?;
            let m = agent.update_critic(&batch)?;
            ls.means.critic_loss.add(m.critic_loss);
            ls.means.critic_q_mean.add(m.critic_q_mean);
            ls.means.target_q_mean.add(m.target_q_mean);
            last_batch = Some(batch);
        }
        if frame >= cfg.warmup {
            let batch = last_batch.expect("utd ≥ 1");
            ls.means.actor_loss.add(agent.update_actor(&batch.obs)?);
            if step % cfg.bc_freq.max(1) == 0 {
                ls.means.bc_loss.add(agent.bc(&demo_buf.sample(cfg.batch_size, &device)?)?);
            }
        }
        if log_every.crossed(frame, next) {
            let means = std::mem::take(&mut ls.means);
            logs.learner.write(&LearnerRow { frame: next, step: step + 1, ..means })?;
        }
        bar.set(next);
    }
    bar.finish();
    crate::harness::say_done(run, "off_policy", cfg.num_train_frames, &clock, last_success, "")?;
    Ok(())
}

/// `hammerlab eval RUN_DIR`: re-evaluate a run's checkpoint.
pub fn eval_checkpoint(cfg: &OffPolicyConfig, run_dir: &Path) -> Result<EvalResult> {
    let agent = Agent::new(&cfg.agent, cfg.seed)?;
    agent.load(&run_dir.join("checkpoint.safetensors"))?;
    let evaluator =
        Evaluator::new(HammerEnv::load_model(&cfg.env)?, &cfg.env, cfg.seed, cfg.num_eval_episodes, cfg.eval_workers)?
            .with(cfg.eval_fresh_starts, cfg.save_video);
    let r = evaluator.reevaluate(run_dir, &mean_action(&agent.actor, Some(cfg.agent.stddev)));
    r
}

/// `hammerlab render --policy RUN_DIR`: the checkpoint's mean action filmed
/// on the run's first evaluation episodes.
pub fn render_checkpoint(cfg: &OffPolicyConfig, run_dir: &Path, film: &Filming) -> Result<Vec<EpisodeStats>> {
    let agent = Agent::new(&cfg.agent, cfg.seed)?;
    agent.load(&run_dir.join("checkpoint.safetensors"))?;
    let evaluator = Evaluator::new(HammerEnv::load_model(&cfg.env)?, &cfg.env, cfg.seed, film.episodes, 1)?
        .with(cfg.eval_fresh_starts, false);
    let stats = evaluator.film(&mean_action(&agent.actor, Some(cfg.agent.stddev)), film);
    stats
}
