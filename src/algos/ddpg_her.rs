//! DDPG + hindsight experience replay on the Fetch tasks (`hammerlab --config
//! her`), with OpenAI baselines' HER defaults (`baselines/her/experiment/config.py`;
//! Andrychowicz et al. 2017), read top to bottom:
//! config, agent, loop.
//!
//! - Inputs: observation and goal, each clipped to ±`clip_obs`, normalised by
//!   running statistics ([`Normalizer`]) and clipped to ±`norm_clip`.
//! - Actor π(o, g) = max_u·tanh(MLP); critic Q(o, g, u/max_u) an MLP.
//! - Target y = r + γ·Q̄(o′, g, π̄(o′, g)), clipped to [−1/(1−γ), 0]
//!   (`clip_return`, off: unclipped); critic loss mean (Q − y)²; actor loss −mean Q(o, g, π) +
//!   `action_l2`·mean (π/max_u)². Both gradients come from the same critic
//!   (baselines computes them together), Adam each.
//! - Exploration: π + `noise_eps`·max_u·N(0, 1), clipped, replaced by a uniform
//!   random action with probability `random_eps`.
//! - Epochs of `n_cycles` cycles: `rollouts_per_cycle` episodes stored whole in
//!   the HER buffer (the normaliser updated from a relabelled sample of each),
//!   then `batches_per_cycle` updates, then the targets θ̄ ← p·θ̄ + (1 − p)·θ
//!   (`polyak`); with `update_every: step` instead one update after every env
//!   step, each followed by the targets' (the DDPG paper's loop). After each epoch: `num_eval_episodes` deterministic episodes
//!   (success = the last step's), `eval.csv`, a checkpoint, a resume snapshot.

use crate::buffers::her::{Episode, HerBatch, HerBuffer, HerConfig, HerStrategy};
use crate::envs::fetch::{compute_reward, FetchConfig, FetchEnv, GoalObs, ACT_DIM, GOAL_DIM};
use crate::error::{within, ConfigError};
use crate::harness::evaluate::{EpisodeStats, EvalResult};
use crate::harness::{require, restore, save_snapshot, say_done, Clock, JobConfig};
use crate::logging::{check_interrupt, Mean, Progress, Row, RunDir};
use crate::nets::mlp::{Mlp, MlpConfig};
use crate::nets::normalizer::Normalizer;
use crate::nets::tape::{Tape, Want};
use crate::nets::{soft_update, Adam, AdamConfig, Grad, Params};
use crate::seeding::derive;
use crate::snapshot::{CsvMarks, PlainState, Resumable, State};
use anyhow::{bail, Context, Result};
use candle_core::{Device, Tensor, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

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

/// What one update did.
#[derive(Debug, Clone, Copy)]
pub struct UpdateInfo {
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub q_mean: f64,
    pub target_mean: f64,
    /// Share of targets the return clip changed.
    pub clipped: f64,
}

/// Actor, critic, their targets and optimisers, the normalisers.
pub struct Agent {
    pub actor: Mlp,
    pub critic: Mlp,
    pub actor_target: Mlp,
    pub critic_target: Mlp,
    actor_opt: Adam,
    critic_opt: Adam,
    pub o_norm: Normalizer,
    pub g_norm: Normalizer,
    obs_dim: usize,
    gamma: f64,
    clip_range: Option<f64>,
    clip_obs: f64,
    action_l2: f64,
    polyak: f64,
    threads: usize,
    device: Device,
    /// The critic's hand-differentiated passes: one for its loss, one for the
    /// actor's (the two run at once with `learner_threads: 2`).
    tapes: Vec<Tape>,
}

/// Where the critic's gradients of one update are.
enum Grads {
    /// candle's backward (the graph path).
    Store(candle_core::backprop::GradStore),
    /// The critic tape's `grads` (the taped path).
    Taped,
}

/// A normaliser's mean and std as parameters, so the checkpoint carries them.
struct NormVars {
    mean: Var,
    std: Var,
}

impl NormVars {
    fn of(n: &Normalizer) -> Result<Self> {
        let v = |x: &[f64]| -> Result<Var> {
            let f: Vec<f32> = x.iter().map(|&v| v as f32).collect();
            Ok(Var::from_tensor(&Tensor::from_vec(f, x.len(), &Device::Cpu)?)?)
        };
        Ok(NormVars { mean: v(&n.mean)?, std: v(&n.std)? })
    }
    fn into(self, n: &mut Normalizer) -> Result<()> {
        n.mean = self.mean.as_tensor().to_vec1::<f32>()?.into_iter().map(f64::from).collect();
        n.std = self.std.as_tensor().to_vec1::<f32>()?.into_iter().map(f64::from).collect();
        Ok(())
    }
}

impl Params for NormVars {
    fn named_vars(&self) -> Vec<(String, Var)> {
        vec![("mean".into(), self.mean.clone()), ("std".into(), self.std.clone())]
    }
}

impl Params for Mlp {
    fn named_vars(&self) -> Vec<(String, Var)> {
        Mlp::named_vars(self, "")
    }
}

impl Agent {
    pub fn new(cfg: &HerJobConfig) -> Result<Self> {
        let device = Device::Cpu;
        let od = cfg.obs_dim();
        let mut init = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "init", 0));
        let actor_cfg = MlpConfig {
            in_dim: od + GOAL_DIM,
            hidden: cfg.actor_hidden.clone(),
            out_dim: ACT_DIM,
            layer_norm: cfg.actor_layer_norm,
        };
        let critic_cfg = MlpConfig {
            in_dim: od + GOAL_DIM + ACT_DIM,
            hidden: cfg.critic_hidden.clone(),
            out_dim: 1,
            layer_norm: cfg.critic_layer_norm,
        };
        let actor = Mlp::new(&actor_cfg, &device, &mut init)?;
        let critic = Mlp::new(&critic_cfg, &device, &mut init)?;
        let (actor_target, critic_target) = (actor.deep_clone()?, critic.deep_clone()?);
        let actor_opt = Adam::new(actor.vars(), AdamConfig::new(cfg.actor_lr));
        let critic_opt = Adam::new(critic.vars(), AdamConfig::new(cfg.critic_lr));
        Ok(Agent {
            actor,
            critic,
            actor_target,
            critic_target,
            actor_opt,
            critic_opt,
            o_norm: Normalizer::new(od, cfg.norm_eps, cfg.norm_clip),
            g_norm: Normalizer::new(GOAL_DIM, cfg.norm_eps, cfg.norm_clip),
            obs_dim: od,
            gamma: cfg.gamma,
            clip_range: cfg.clip_return.then(|| cfg.clip_range()),
            clip_obs: cfg.clip_obs,
            action_l2: cfg.action_l2,
            polyak: cfg.polyak,
            threads: cfg.learner_threads,
            device,
            tapes: vec![Tape::default(), Tape::default()],
        })
    }

    /// `[n, obs + goal]`: both clipped, normalised, concatenated.
    pub fn inputs(&self, obs: &[f32], goal: &[f32]) -> Result<Tensor> {
        let n = goal.len() / GOAL_DIM;
        let c = self.clip_obs as f32;
        let mut o: Vec<f32> = obs.iter().map(|v| v.clamp(-c, c)).collect();
        let mut g: Vec<f32> = goal.iter().map(|v| v.clamp(-c, c)).collect();
        self.o_norm.normalize(&mut o);
        self.g_norm.normalize(&mut g);
        let w = self.obs_dim + GOAL_DIM;
        let mut x = Vec::with_capacity(n * w);
        for i in 0..n {
            x.extend_from_slice(&o[i * self.obs_dim..(i + 1) * self.obs_dim]);
            x.extend_from_slice(&g[i * GOAL_DIM..(i + 1) * GOAL_DIM]);
        }
        Ok(Tensor::from_vec(x, (n, w), &self.device)?)
    }

    /// π(x) of `net` (the actor or its target), `[n, ACT_DIM]`.
    pub fn pi(net: &Mlp, x: &Tensor, grad: Grad) -> Result<Tensor> {
        Ok(net.forward(x, grad)?.tanh()?)
    }

    /// Q(x, u) of `net` (the critic or its target), `[n, 1]`.
    pub fn q(net: &Mlp, x: &Tensor, u: &Tensor, grad: Grad) -> Result<Tensor> {
        Ok(net.forward(&Tensor::cat(&[x, u], 1)?, grad)?)
    }

    /// The deterministic action π(o, g).
    pub fn act(&self, obs: &GoalObs) -> Result<[f32; ACT_DIM]> {
        let x = self.inputs(&obs.observation, &obs.desired_goal)?;
        let u = Self::pi(&self.actor, &x, Grad::Frozen)?.flatten_all()?.to_vec1::<f32>()?;
        Ok(u.try_into().expect("actor output has ACT_DIM values"))
    }

    /// y = clip(r + γ·Q̄(o′, g, π̄(o′, g))), `[B, 1]`, and the share clipped.
    pub fn td_target(&self, x2: &Tensor, reward: &Tensor) -> Result<(Tensor, f64)> {
        let a2 = Self::pi(&self.actor_target, x2, Grad::Frozen)?;
        let q2 = Self::q(&self.critic_target, x2, &a2, Grad::Frozen)?;
        let y = (reward + (q2 * self.gamma)?)?;
        match self.clip_range {
            None => Ok((y.detach(), 0.0)),
            Some(c) => {
                let clipped = y.clamp(-c, 0.0)?;
                let changed = y.ne(&clipped)?.to_dtype(candle_core::DType::F32)?.mean_all()?.to_scalar::<f32>()?;
                Ok((clipped.detach(), f64::from(changed)))
            }
        }
    }

    /// One update of actor and critic on a HER minibatch. The two losses use
    /// the same (pre-update) critic, so with `learner_threads: 2` they are
    /// computed on the two threads of [`crate::nets::join`] (the critic's with
    /// its target on one, the actor's on the other); then both optimisers step.
    /// The critic's passes (its loss, and ∂Q/∂a inside the actor's) are the
    /// hand-differentiated ones of `nets::tape`: bitwise the gradients of
    /// [`Agent::update_autograd`] (tested), without candle's graph.
    pub fn update(&mut self, b: &HerBatch) -> Result<UpdateInfo> {
        let mut tapes = std::mem::take(&mut self.tapes);
        // (Empty only if an earlier update panicked with them out.)
        tapes.resize_with(2, Tape::default);
        let out = self.update_on(b, Some(&mut tapes));
        self.tapes = tapes;
        out
    }

    /// The same update with both losses as candle graphs and `backward()`.
    pub fn update_autograd(&mut self, b: &HerBatch) -> Result<UpdateInfo> {
        self.update_on(b, None)
    }

    fn update_on(&mut self, b: &HerBatch, tapes: Option<&mut Vec<Tape>>) -> Result<UpdateInfo> {
        let n = b.reward.len();
        let x = self.inputs(&b.obs, &b.goal)?;
        let x2 = self.inputs(&b.next_obs, &b.goal)?;
        let u = Tensor::from_slice(&b.act, (n, ACT_DIM), &self.device)?;
        let r = Tensor::from_slice(&b.reward, (n, 1), &self.device)?;
        let (mut t_critic, mut t_actor) = match tapes {
            Some(t) => {
                let (a, b) = t.split_at_mut(1);
                (Some(&mut a[0]), Some(&mut b[0]))
            }
            None => (None, None),
        };
        let this = &*self;
        let mut critic_side = || -> Result<_> {
            let (y, clipped) = this.td_target(&x2, &r)?;
            let (q, grads) = match t_critic.as_deref_mut() {
                Some(tape) => {
                    let xs = Tensor::cat(&[&x, &u], 1)?.flatten_all()?.to_vec1::<f32>()?;
                    let qs = this.critic.forward_taped(&xs, n, tape)?;
                    // ∂/∂q of mean (q − y)² as candle's backward forms it (as `algos::ac`).
                    let rate = 1.0f32 * (1.0 / n as f64) as f32 + 0.0;
                    let ys = y.flatten_all()?.to_vec1::<f32>()?;
                    let dq: Vec<f32> = qs.iter().zip(&ys).map(|(&q, &y)| ((q - y) * rate) * 2.0 + 0.0).collect();
                    let q = Tensor::from_slice(qs, (n, 1), &this.device)?;
                    let v = (&q - &y)?.sqr()?.mean_all()?.to_scalar::<f32>()?;
                    let grads = if v.is_finite() {
                        this.critic.backward_taped(&xs, &dq, tape, Want::Params)?;
                        Some(Grads::Taped)
                    } else {
                        None
                    };
                    (q, (v, grads))
                }
                None => {
                    let q = Self::q(&this.critic, &x, &u, Grad::Track)?;
                    let loss = (&q - &y)?.sqr()?.mean_all()?;
                    let v = loss.to_scalar::<f32>()?;
                    (q, (v, v.is_finite().then(|| loss.backward()).transpose()?.map(Grads::Store)))
                }
            };
            let (qm, ym) = (q.mean_all()?.to_scalar::<f32>()? as f64, y.mean_all()?.to_scalar::<f32>()? as f64);
            Ok((grads, qm, ym, clipped))
        };
        let mut actor_side = || -> Result<_> {
            let pi = Self::pi(&this.actor, &x, Grad::Track)?;
            let l2 = (pi.sqr()?.mean_all()? * this.action_l2)?;
            let grads = match t_actor.as_deref_mut() {
                Some(tape) => {
                    // −mean Q(x, π) through the frozen critic by hand: ∂/∂π of it is
                    // the action columns of the critic's input gradient for
                    // ∂loss/∂Q = −1/B; the actor's graph then takes Σ π ⊙ sg(that).
                    let xs = Tensor::cat(&[&x, &pi.detach()], 1)?.flatten_all()?.to_vec1::<f32>()?;
                    let q = Tensor::from_slice(this.critic.forward_taped(&xs, n, tape)?, (n, 1), &this.device)?;
                    let v = ((q.mean_all()? * -1.0)? + &l2)?.to_scalar::<f32>()?;
                    if !v.is_finite() {
                        return Ok((v, None));
                    }
                    let dq = vec![(1.0f32 * -1.0 + 0.0) * (1.0 / n as f64) as f32 + 0.0; n];
                    let dx = this.critic.backward_taped(&xs, &dq, tape, Want::Input)?;
                    let w = xs.len() / n;
                    let g: Vec<f32> = dx.chunks_exact(w).flat_map(|row| row[w - ACT_DIM..].iter().copied()).collect();
                    let g = Tensor::from_vec(g, (n, ACT_DIM), &this.device)?;
                    (v, Some(((&pi * g)?.sum_all()? + &l2)?.backward()?))
                }
                None => {
                    let q_pi = Self::q(&this.critic, &x, &pi, Grad::Frozen)?;
                    let loss = ((q_pi.mean_all()? * -1.0)? + &l2)?;
                    let v = loss.to_scalar::<f32>()?;
                    (v, v.is_finite().then(|| loss.backward()).transpose()?)
                }
            };
            Ok(grads)
        };
        let (c, a) =
            if self.threads == 2 { crate::nets::join(critic_side, actor_side) } else { (critic_side(), actor_side()) };
        let (((cl, cg), q_mean, target_mean, clipped), (al, ag)) = (c?, a?);
        let (cl, al) = (f64::from(cl), f64::from(al));
        let (Some(cg), Some(ag)) = (cg, ag) else {
            bail!("her: critic loss {cl}, actor loss {al}: training diverged (NaN/inf in a loss)");
        };
        match cg {
            Grads::Store(g) => self.critic_opt.step(&g)?,
            Grads::Taped => {
                let Some(tape) = t_critic else { bail!("her: no gradient of the critic") };
                self.critic_opt.step_slices(&tape.grads)?;
            }
        }
        self.actor_opt.step(&ag)?;
        Ok(UpdateInfo { critic_loss: cl, actor_loss: al, q_mean, target_mean, clipped })
    }

    /// θ̄ ← polyak·θ̄ + (1 − polyak)·θ.
    pub fn update_targets(&self) -> Result<()> {
        let tau = 1.0 - self.polyak;
        soft_update(&self.actor.vars(), &self.actor_target.vars(), tau)?;
        soft_update(&self.critic.vars(), &self.critic_target.vars(), tau)?;
        Ok(())
    }

    fn nets(&self) -> Vec<(&'static str, &dyn Params)> {
        vec![
            ("actor", &self.actor),
            ("critic", &self.critic),
            ("actor_target", &self.actor_target),
            ("critic_target", &self.critic_target),
        ]
    }

    /// The checkpoint: the four networks and the normalisers' mean and std.
    pub fn save(&self, path: &std::path::Path) -> Result<()> {
        let (o, g) = (NormVars::of(&self.o_norm)?, NormVars::of(&self.g_norm)?);
        let mut nets = self.nets();
        nets.push(("o_norm", &o));
        nets.push(("g_norm", &g));
        crate::nets::save_checkpoint(path, &nets).with_context(|| format!("cannot write checkpoint {}", path.display()))
    }

    /// Loads what [`Agent::save`] wrote into an agent of the same config.
    pub fn load(&mut self, path: &std::path::Path) -> Result<()> {
        let (o, g) = (NormVars::of(&self.o_norm)?, NormVars::of(&self.g_norm)?);
        let mut nets = self.nets();
        nets.push(("o_norm", &o));
        nets.push(("g_norm", &g));
        crate::nets::load_checkpoint(path, &nets)
            .with_context(|| format!("cannot load checkpoint {}", path.display()))?;
        o.into(&mut self.o_norm)?;
        g.into(&mut self.g_norm)
    }

    /// Adds a relabelled sample of an episode's observations and goals to the normalisers.
    pub fn update_normalizers(&mut self, b: &HerBatch) {
        let c = self.clip_obs as f32;
        let clip = |v: &[f32]| v.iter().map(|x| x.clamp(-c, c)).collect::<Vec<_>>();
        self.o_norm.update(&clip(&b.obs));
        self.g_norm.update(&clip(&b.goal));
        self.o_norm.recompute();
        self.g_norm.recompute();
    }
}

/// Networks, optimiser moments, normalisers.
impl Resumable for Agent {
    fn save_state(&self, st: &mut State, key: &str) -> Result<()> {
        st.put_nets(key, &self.nets());
        let actor = st.put_adam(&format!("{key}/adam/actor"), &self.actor_opt)?;
        let critic = st.put_adam(&format!("{key}/adam/critic"), &self.critic_opt)?;
        st.put_meta(key, &AgentState { actor, critic, o_norm: self.o_norm.clone(), g_norm: self.g_norm.clone() })
    }

    fn load_state(&mut self, st: &State, key: &str) -> Result<()> {
        let s: AgentState = st.meta(key)?;
        st.load_nets(key, &self.nets())?;
        st.load_adam(&format!("{key}/adam/actor"), &mut self.actor_opt, &s.actor)?;
        st.load_adam(&format!("{key}/adam/critic"), &mut self.critic_opt, &s.critic)?;
        if s.o_norm.dim != self.o_norm.dim || s.g_norm.dim != self.g_norm.dim {
            bail!("resume state: normaliser sizes differ from this agent's");
        }
        (self.o_norm, self.g_norm) = (s.o_norm, s.g_norm);
        Ok(())
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct AgentState {
    actor: Vec<u64>,
    critic: Vec<u64>,
    o_norm: Normalizer,
    g_norm: Normalizer,
}

/// The stored episodes.
impl Resumable for HerBuffer {
    fn save_state(&self, st: &mut State, key: &str) -> Result<()> {
        let (obs, ag, g, u, len, next) = self.parts();
        st.put(&format!("{key}/obs"), obs)?;
        st.put(&format!("{key}/ag"), ag)?;
        st.put(&format!("{key}/g"), g)?;
        st.put(&format!("{key}/u"), u)?;
        st.put_meta(key, &(len, next))
    }

    fn load_state(&mut self, st: &State, key: &str) -> Result<()> {
        let (len, next): (usize, usize) = st.meta(key)?;
        let get = |k: &str| st.get(&format!("{key}/{k}"));
        self.set_parts(get("obs")?, get("ag")?, get("g")?, get("u")?, len, next)
    }
}

crate::csv_row! {
    /// `train.csv`: one row per training episode (exploration on).
    pub struct TrainRow {
        pub frame: u64,
        pub step: u64,
        pub episode: u64,
        pub epoch: u64,
        pub episode_reward: f64,
        /// The last step's success.
        pub success: bool,
        /// ‖achieved − desired‖ at the end, metres.
        pub final_distance: f64,
        pub total_time: f64,
    }
}

crate::csv_row! {
    /// `eval.csv`: deterministic episodes after each epoch, means.
    pub struct EvalRow {
        pub frame: u64,
        pub step: u64,
        pub episode: u64,
        pub epoch: u64,
        pub episode_reward: f64,
        /// The share of episodes whose last step succeeded (baselines' test/success_rate).
        pub episode_success: f64,
        /// The share that succeeded at any step.
        pub any_success: f64,
        pub final_distance: f64,
        /// The run's wall time so far, s (as `train.csv`'s `total_time`).
        pub total_time: f64,
        /// Seconds this evaluation took.
        pub eval_time: f64,
    }
}

crate::csv_row! {
    /// `learner.csv`: means over one epoch's updates.
    #[derive(Default)]
    pub struct LearnerRow {
        pub frame: u64,
        pub step: u64,
        pub epoch: u64,
        pub updates: u64,
        pub critic_loss: Mean,
        pub actor_loss: Mean,
        pub q_mean: Mean,
        pub target_mean: Mean,
        pub target_clipped: Mean,
        /// Env steps/s and updates/s of the epoch (wall time of stepping, of updating).
        pub env_steps_per_s: f64,
        pub updates_per_s: f64,
    }
}

/// Loop counters (a snapshot is taken between epochs, never inside an episode).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct LoopState {
    epoch: u64,
    step: u64,
    episode: u64,
    last_success: f64,
}
impl PlainState for LoopState {}

/// What an evaluation of `num_eval_episodes` gives.
pub struct EvalOutcome {
    pub success: f64,
    pub any_success: f64,
    pub reward: f64,
    pub final_distance: f64,
}

/// Deterministic episodes on the evaluation env; the first one filmed when `video` is given.
pub fn evaluate(
    agent: &Agent,
    env: &mut FetchEnv,
    n: usize,
    mut video: Option<&mut dyn FnMut(&mut FetchEnv) -> Result<()>>,
) -> Result<EvalOutcome> {
    let (mut succ, mut any, mut ret, mut dist) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..n {
        crate::logging::check_interrupt()?;
        let mut obs = env.reset()?;
        let mut hit = false;
        if k == 0 {
            if let Some(v) = video.as_mut() {
                v(env)?;
            }
        }
        loop {
            let s = env.step(&agent.act(&obs)?)?;
            ret += f64::from(s.reward);
            hit |= s.success;
            if k == 0 {
                if let Some(v) = video.as_mut() {
                    v(env)?;
                }
            }
            obs = s.obs;
            if s.truncated {
                succ += f64::from(u8::from(s.success));
                any += f64::from(u8::from(hit));
                dist += f64::from(crate::envs::fetch::goal_distance(&obs.achieved_goal, &obs.desired_goal));
                break;
            }
        }
    }
    let nf = n as f64;
    Ok(EvalOutcome { success: succ / nf, any_success: any / nf, reward: ret / nf, final_distance: dist / nf })
}

/// The exploring action for π(o, g) = `u` (max_u = 1 on Fetch): u +
/// `noise_eps`·N(0, 1) per dimension, clipped to ±1, or with probability
/// `random_eps` a uniform random action in [−1, 1] (baselines' `_random_action`).
pub fn explore(u: [f32; ACT_DIM], random_eps: f64, noise_eps: f64, rng: &mut impl Rng) -> [f32; ACT_DIM] {
    let mut u = u;
    // The noise and the coin are drawn every step, used or not: the stream stays aligned.
    let coin = rng.gen::<f64>();
    for v in &mut u {
        let z: f64 = rng.sample(StandardNormal);
        *v = (f64::from(*v) + noise_eps * z).clamp(-1.0, 1.0) as f32;
    }
    let random: [f32; ACT_DIM] = std::array::from_fn(|_| rng.gen_range(-1.0f32..=1.0));
    if coin < random_eps {
        u = random;
    }
    u
}

/// One exploring episode: (the episode, its return, last success, final
/// distance). `after_step` runs after every env step (the per-step updates).
fn rollout(
    agent: &mut Agent,
    env: &mut FetchEnv,
    cfg: &HerJobConfig,
    rng: &mut ChaCha8Rng,
    after_step: &mut dyn FnMut(&mut Agent) -> Result<()>,
) -> Result<(Episode, f64, bool, f64)> {
    let mut obs = env.reset()?;
    let mut ep = Episode::default();
    let mut ret = 0.0;
    loop {
        ep.obs.extend_from_slice(&obs.observation);
        ep.ag.extend_from_slice(&obs.achieved_goal);
        ep.g.extend_from_slice(&obs.desired_goal);
        let u = explore(agent.act(&obs)?, cfg.random_eps, cfg.noise_eps, rng);
        ep.u.extend_from_slice(&u);
        let s = env.step(&u)?;
        after_step(agent)?;
        ret += f64::from(s.reward);
        obs = s.obs;
        if s.truncated {
            ep.obs.extend_from_slice(&obs.observation);
            ep.ag.extend_from_slice(&obs.achieved_goal);
            let d = f64::from(crate::envs::fetch::goal_distance(&obs.achieved_goal, &obs.desired_goal));
            return Ok((ep, ret, s.success, d));
        }
    }
}

/// Stores an episode, then feeds the normalisers a HER-relabelled sample of it
/// (`horizon` transitions, the goals the sampler gives): baselines her/ddpg.py
/// `_update_normalizer`.
pub fn store_episode(
    agent: &mut Agent,
    buffer: &mut HerBuffer,
    ep: &Episode,
    her: &HerConfig,
    rng: &mut impl Rng,
    reward: impl Fn(&[f32], &[f32]) -> f32,
) {
    buffer.store(ep);
    let b = buffer.sample(buffer.horizon, her, buffer.newest(), rng, reward);
    agent.update_normalizers(&b);
}

impl LearnerRow {
    fn add(&mut self, info: &UpdateInfo) {
        self.critic_loss.add(info.critic_loss);
        self.actor_loss.add(info.actor_loss);
        self.q_mean.add(info.q_mean);
        self.target_mean.add(info.target_mean);
        self.target_clipped.add(info.clipped);
    }
}

/// Films frames of the evaluation env into an MP4 with the goal drawn.
struct Film {
    renderer: crate::sim::render::Renderer,
    writer: crate::sim::video::VideoWriter,
    rgb: Vec<u8>,
}

impl Film {
    fn new(model: &crate::sim::Model, path: &std::path::Path) -> Result<Self> {
        let rcfg = crate::sim::render::RenderConfig {
            width: 480,
            height: 480,
            azimuth: 132.0,
            elevation: -14.0,
            distance: 1.3,
            lookat: [1.3, 0.75, 0.5],
            ..Default::default()
        };
        let renderer = crate::sim::render::Renderer::new(model, &rcfg)?;
        let writer = crate::sim::video::VideoWriter::new(path, rcfg.width, rcfg.height, 25)?;
        Ok(Film { renderer, writer, rgb: vec![0; rcfg.width * rcfg.height * 3] })
    }
    fn frame(&mut self, env: &mut FetchEnv) -> Result<()> {
        env.show_goal();
        self.renderer.render_into(env.data_mut(), &mut self.rgb)?;
        self.writer.push(&self.rgb)
    }
}

/// The `her` job.
pub fn run(cfg: &HerJobConfig, run: &mut RunDir) -> Result<()> {
    let mut clock = Clock::start();
    let model = crate::envs::fetch::load_model(cfg.env.name)?;
    let mut agent = Agent::new(cfg)?;
    let horizon = cfg.env.max_episode_steps;
    let mut buffer = HerBuffer::new(cfg.obs_dim(), ACT_DIM, horizon, cfg.buffer_size);
    let mut env = FetchEnv::with_model(Arc::clone(&model), &cfg.env, derive(cfg.seed, "train_env", 0))?;
    let mut eval_env = FetchEnv::with_model(Arc::clone(&model), &cfg.env, derive(cfg.seed, "eval_env", 0))?;
    let mut explore_rng = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "explore", 0));
    let mut sample_rng = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "her_sample", 0));
    let mut ls = LoopState { last_success: f64::NAN, ..Default::default() };
    // The loop's resumable parts, named once: restored here, saved after each epoch's evaluation.
    macro_rules! parts {
        ($($m:tt)?) => {
            [
                ("agent", &$($m)? agent as &$($m)? dyn crate::snapshot::Resumable),
                ("buffer", &$($m)? buffer),
                ("explore_rng", &$($m)? explore_rng),
                ("sample_rng", &$($m)? sample_rng),
                ("env", &$($m)? env),
                ("eval_env", &$($m)? eval_env),
                ("loop", &$($m)? ls),
            ]
        };
    }
    let marks = restore(run, &mut clock, &mut parts!(mut))?;
    if marks.is_some() {
        crate::snapshot::ensure_before_end(ls.epoch, cfg.n_epochs)?;
        let snap = run.file(crate::snapshot::FILE);
        run.say(&format!("resuming at frame {} (epoch {}) from {}", ls.step, ls.epoch, snap.display()))?;
    }
    let dir = run.path.clone();
    let mut train = CsvMarks::open(marks.as_ref(), &dir, "train.csv", TrainRow::COLUMNS)?;
    let mut eval = CsvMarks::open(marks.as_ref(), &dir, "eval.csv", EvalRow::COLUMNS)?;
    let mut learner = CsvMarks::open(marks.as_ref(), &dir, "learner.csv", LearnerRow::COLUMNS)?;
    let total = cfg.n_epochs * cfg.steps_per_epoch();
    let strategy = format!("{:?}", cfg.her.strategy).to_lowercase();
    run.say(&format!(
        "her: {} DDPG + HER ({strategy}, k={}), {} epochs × {} env steps",
        cfg.env.name.name(),
        cfg.her.k,
        cfg.n_epochs,
        cfg.steps_per_epoch()
    ))?;
    let mut bar = Progress::new("her", total, "steps");
    bar.set(ls.step);
    let threshold = cfg.env.distance_threshold;
    let reward = |ag: &[f32], g: &[f32]| compute_reward(ag, g, threshold);
    while ls.epoch < cfg.n_epochs {
        let mut means = LearnerRow::default();
        let (mut env_time, mut learn_time, mut updates) = (0.0, 0.0, 0u64);
        for _cycle in 0..cfg.n_cycles {
            check_interrupt()?;
            let t0 = std::time::Instant::now();
            let mut step_learn = 0.0;
            for _ in 0..cfg.rollouts_per_cycle {
                let per_step = cfg.update_every == UpdateEvery::Step;
                let mut learn = |agent: &mut Agent| -> Result<()> {
                    if !per_step || buffer.transitions() <= cfg.batch_size {
                        return Ok(());
                    }
                    let t = std::time::Instant::now();
                    let b = buffer.sample(cfg.batch_size, &cfg.her, None, &mut sample_rng, reward);
                    let info = agent.update(&b)?;
                    agent.update_targets()?;
                    means.add(&info);
                    updates += 1;
                    step_learn += t.elapsed().as_secs_f64();
                    Ok(())
                };
                let (ep, ret, success, dist) = rollout(&mut agent, &mut env, cfg, &mut explore_rng, &mut learn)?;
                ls.step += horizon as u64;
                ls.episode += 1;
                store_episode(&mut agent, &mut buffer, &ep, &cfg.her, &mut sample_rng, reward);
                train.write(&TrainRow {
                    frame: ls.step,
                    step: ls.step,
                    episode: ls.episode,
                    epoch: ls.epoch,
                    episode_reward: ret,
                    success,
                    final_distance: dist,
                    total_time: clock.elapsed(),
                })?;
                crate::harness::stall_hook(ls.step);
            }
            let t1 = std::time::Instant::now();
            env_time += (t1 - t0).as_secs_f64() - step_learn;
            learn_time += step_learn;
            if cfg.update_every == UpdateEvery::Cycle {
                for _ in 0..cfg.batches_per_cycle {
                    let b = buffer.sample(cfg.batch_size, &cfg.her, None, &mut sample_rng, reward);
                    let info = agent.update(&b)?;
                    means.add(&info);
                    updates += 1;
                }
                agent.update_targets()?;
                learn_time += t1.elapsed().as_secs_f64();
            }
            bar.set(ls.step);
        }
        ls.epoch += 1;
        learner.write(&LearnerRow {
            frame: ls.step,
            step: ls.step,
            epoch: ls.epoch,
            updates,
            env_steps_per_s: cfg.steps_per_epoch() as f64 / env_time.max(1e-9),
            updates_per_s: if updates > 0 { updates as f64 / learn_time.max(1e-9) } else { 0.0 },
            ..means
        })?;
        let eval_t0 = std::time::Instant::now();
        let out = if cfg.save_video {
            std::fs::create_dir_all(run.file("videos"))?;
            let path = run.file(&format!("videos/epoch_{}.mp4", ls.epoch));
            let mut film = Film::new(&model, &path)?;
            let mut f = |e: &mut FetchEnv| film.frame(e);
            let out = evaluate(&agent, &mut eval_env, cfg.num_eval_episodes, Some(&mut f))?;
            film.writer.finish()?;
            run.note_video(&path)?;
            out
        } else {
            evaluate(&agent, &mut eval_env, cfg.num_eval_episodes, None)?
        };
        eval.write(&EvalRow {
            frame: ls.step,
            step: ls.step,
            episode: ls.episode,
            epoch: ls.epoch,
            episode_reward: out.reward,
            episode_success: out.success,
            any_success: out.any_success,
            final_distance: out.final_distance,
            total_time: clock.elapsed(),
            eval_time: eval_t0.elapsed().as_secs_f64(),
        })?;
        ls.last_success = out.success;
        run.note(&format!(
            "eval epoch {} (step {}): success {:.3} (any step {:.3}), final distance {:.3} m",
            ls.epoch, ls.step, out.success, out.any_success, out.final_distance
        ))?;
        bar.message(format!("epoch {} eval success {:.2}", ls.epoch, out.success));
        agent.save(&run.file("checkpoint.safetensors"))?;
        if ls.epoch < cfg.n_epochs {
            let marks = CsvMarks::of(&[&train, &eval, &learner])?;
            save_snapshot(run, marks, &clock, &parts!())?;
        }
    }
    bar.finish();
    say_done(run, "her", ls.step, &clock, ls.last_success, "")
}

/// `hammerlab trace` for the HER configs.
pub fn trace(cfg: &HerJobConfig, actions: &[(usize, Vec<f64>)]) -> Result<()> {
    crate::envs::fetch::trace(&cfg.env, cfg.seed, actions)
}

/// `hammerlab render --policy RUN_DIR`: the checkpoint's deterministic
/// episodes on the goals of `hammerlab eval`'s stream, filmed with the goal
/// drawn (the evaluation videos' camera), in one MP4.
pub fn render_checkpoint(
    cfg: &HerJobConfig,
    dir: &std::path::Path,
    film: &crate::harness::evaluate::Filming,
) -> Result<Vec<EpisodeStats>> {
    film.own_view("her", "from the Fetch table's fixed camera")?;
    let model = crate::envs::fetch::load_model(cfg.env.name)?;
    let mut camera = Film::new(&model, &film.out)?;
    let mut f = |e: &mut FetchEnv| camera.frame(e);
    let episodes = checkpoint_episodes(cfg, dir, &model, film.episodes, Some(&mut f))?;
    camera.writer.finish()?;
    Ok(episodes)
}

/// `hammerlab eval RUN_DIR`: the checkpoint's deterministic episodes on
/// goals of their own stream (`eval_checkpoint` of the seed), one line each.
pub fn eval_checkpoint(cfg: &HerJobConfig, dir: &std::path::Path) -> Result<EvalResult> {
    let model = crate::envs::fetch::load_model(cfg.env.name)?;
    Ok(EvalResult::of(checkpoint_episodes(cfg, dir, &model, cfg.num_eval_episodes, None)?))
}

/// The checkpoint's deterministic episodes 0..n on the `eval_checkpoint` goal
/// stream, every state passed to `video` when given.
fn checkpoint_episodes(
    cfg: &HerJobConfig,
    dir: &std::path::Path,
    model: &Arc<crate::sim::Model>,
    n: usize,
    mut video: Option<&mut dyn FnMut(&mut FetchEnv) -> Result<()>>,
) -> Result<Vec<EpisodeStats>> {
    let mut agent = Agent::new(cfg)?;
    agent.load(&dir.join("checkpoint.safetensors"))?;
    let mut env = FetchEnv::with_model(Arc::clone(model), &cfg.env, derive(cfg.seed, "eval_checkpoint", 0))?;
    let mut episodes = Vec::with_capacity(n);
    for _ in 0..n {
        let frame = video.as_mut().map(|v| &mut **v as &mut dyn FnMut(&mut FetchEnv) -> Result<()>);
        let out = evaluate(&agent, &mut env, 1, frame)?;
        episodes.push(EpisodeStats { reward: out.reward, success: out.success > 0.5, length: cfg.env.max_episode_steps });
    }
    Ok(episodes)
}
