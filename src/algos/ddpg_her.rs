//! DDPG + hindsight experience replay on the Fetch tasks (`hammerlab --config
//! her`), with OpenAI baselines' HER defaults (`baselines/her/experiment/config.py`;
//! Andrychowicz et al. 2017), read top to bottom: the agent and its update,
//! exploration, the loop (the config is `ddpg_her/config.rs`; CSV rows,
//! checkpoint, resume state and evaluation `ddpg_her/io.rs`).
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

mod config;
mod io;

pub use config::{HerJobConfig, UpdateEvery};
pub use io::{eval_checkpoint, evaluate, render_checkpoint, trace, EvalOutcome, EvalRow, LearnerRow, TrainRow};

use crate::buffers::her::{Episode, HerBatch, HerBuffer, HerConfig};
use crate::envs::fetch::{compute_reward, FetchEnv, GoalObs, ACT_DIM, GOAL_DIM};
use crate::harness::{restore, say_done, Clock};
use crate::logging::{check_interrupt, CsvLog, Progress, Row, RunDir};
use crate::nets::mlp::{Mlp, MlpConfig};
use crate::nets::normalizer::Normalizer;
use crate::nets::tape::Tape;
use crate::nets::{ddpg, soft_update, Adam, AdamConfig, Backward, Grad};
use crate::seeding::derive;
use crate::snapshot::{CsvMarks, PlainState, Resumable};
use anyhow::{bail, Result};
use candle_core::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;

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
    /// The tapes (training) or the graph reference (tests): [`Agent::set_backward`].
    backward: Backward,
}

impl Agent {
    pub fn new(cfg: &HerJobConfig) -> Result<Self> {
        let device = Device::Cpu;
        let spaces = cfg.env.spaces();
        let (od, gd, ad) = (spaces.obs_dim, spaces.goal_dim.unwrap_or(0), spaces.action.dim());
        let mut init = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "init", 0));
        let actor_cfg = MlpConfig {
            in_dim: od + gd,
            hidden: cfg.actor_hidden.clone(),
            out_dim: ad,
            layer_norm: cfg.actor_layer_norm,
        };
        let critic_cfg = MlpConfig {
            in_dim: od + gd + ad,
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
            backward: Backward::Taped,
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
    /// hand-differentiated ones of `nets::tape`, without candle's graph
    /// (bitwise the graph's: [`Backward::Graph`] runs the reference, for the tests).
    pub fn update(&mut self, b: &HerBatch) -> Result<UpdateInfo> {
        let mut tapes = std::mem::take(&mut self.tapes);
        // (Empty only if an earlier update panicked with them out.)
        tapes.resize_with(2, Tape::default);
        let out = self.update_on(b, (self.backward == Backward::Taped).then_some(&mut tapes));
        self.tapes = tapes;
        out
    }

    /// Which backward pass the updates take: the tapes (every run) or the
    /// graph reference of `nets::reference` (the tests).
    pub fn set_backward(&mut self, backward: Backward) {
        self.backward = backward;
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
        // Critic: mean (Q(o, g, u) − y)² against the target y.
        let mut critic_side = || -> Result<_> {
            let (y, clipped) = this.td_target(&x2, &r)?;
            let (q, loss, grads) = ddpg::q_regression(&this.critic, &x, &u, &y, t_critic.as_deref_mut())?;
            let (qm, ym) = (q.mean_all()?.to_scalar::<f32>()? as f64, y.mean_all()?.to_scalar::<f32>()? as f64);
            Ok(((loss, grads), qm, ym, clipped))
        };
        // Actor: −mean Q(o, g, π(o, g)) + action_l2·mean π², through the same critic.
        let mut actor_side = || -> Result<_> {
            let pi = Self::pi(&this.actor, &x, Grad::Track)?;
            let l2 = (pi.sqr()?.mean_all()? * this.action_l2)?;
            Ok(ddpg::q_ascent(&this.critic, &x, &pi, &l2, t_actor.as_deref_mut())?)
        };
        let (c, a) =
            if self.threads == 2 { crate::nets::join(critic_side, actor_side) } else { (critic_side(), actor_side()) };
        let (((cl, cg), q_mean, target_mean, clipped), (al, ag)) = (c?, a?);
        let (cl, al) = (f64::from(cl), f64::from(al));
        let (Some(cg), Some(ag)) = (cg, ag) else {
            bail!("her: critic loss {cl}, actor loss {al}: training diverged (NaN/inf in a loss)");
        };
        cg.step(&mut self.critic_opt, t_critic.as_deref())?;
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

/// Loop counters (a snapshot is taken between epochs, never inside an episode).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct LoopState {
    epoch: u64,
    step: u64,
    episode: u64,
    last_success: f64,
}
impl PlainState for LoopState {}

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

/// What a snapshot holds: the learner, its buffer, both envs, the streams, the counters.
struct Job {
    agent: Agent,
    buffer: HerBuffer,
    env: FetchEnv,
    eval_env: FetchEnv,
    explore_rng: ChaCha8Rng,
    sample_rng: ChaCha8Rng,
    ls: LoopState,
}

impl Job {
    fn new(cfg: &HerJobConfig, model: &Arc<crate::sim::Model>) -> Result<Self> {
        let agent = Agent::new(cfg)?;
        let buffer = HerBuffer::new(cfg.obs_dim(), ACT_DIM, cfg.env.max_episode_steps, cfg.buffer_size);
        let env = FetchEnv::with_model(Arc::clone(model), &cfg.env, derive(cfg.seed, "train_env", 0))?;
        let eval_env = FetchEnv::with_model(Arc::clone(model), &cfg.env, derive(cfg.seed, "eval_env", 0))?;
        let explore_rng = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "explore", 0));
        let sample_rng = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "her_sample", 0));
        let ls = LoopState { last_success: f64::NAN, ..Default::default() };
        Ok(Job { agent, buffer, env, eval_env, explore_rng, sample_rng, ls })
    }

    /// The resumable parts, named once: restored at the start, saved after each epoch.
    fn parts(&mut self) -> [(&'static str, &mut dyn Resumable); 7] {
        [
            ("agent", &mut self.agent),
            ("buffer", &mut self.buffer),
            ("explore_rng", &mut self.explore_rng),
            ("sample_rng", &mut self.sample_rng),
            ("env", &mut self.env),
            ("eval_env", &mut self.eval_env),
            ("loop", &mut self.ls),
        ]
    }

    /// One cycle: `rollouts_per_cycle` exploring episodes, each stored (the
    /// normalisers fed) and written to `train.csv`; with `update_every: step` an
    /// update and a target update after every env step, with `cycle`
    /// `batches_per_cycle` updates after the episodes, then one target update.
    /// Adds the updates to `epoch`; returns the seconds spent stepping, learning.
    fn cycle(
        &mut self,
        cfg: &HerJobConfig,
        train: &mut CsvLog,
        epoch: &mut LearnerRow,
        clock: &Clock,
    ) -> Result<(f64, f64)> {
        let threshold = cfg.env.distance_threshold;
        let reward = |ag: &[f32], g: &[f32]| compute_reward(ag, g, threshold);
        let Job { agent, buffer, env, explore_rng, sample_rng, ls, .. } = self;
        let t0 = Instant::now();
        let mut step_learn = 0.0;
        for _ in 0..cfg.rollouts_per_cycle {
            let per_step = cfg.update_every == UpdateEvery::Step;
            let mut learn = |agent: &mut Agent| -> Result<()> {
                if !per_step || buffer.transitions() <= cfg.batch_size {
                    return Ok(());
                }
                let t = Instant::now();
                let b = buffer.sample(cfg.batch_size, &cfg.her, None, &mut *sample_rng, reward);
                let info = agent.update(&b)?;
                agent.update_targets()?;
                epoch.add(&info);
                step_learn += t.elapsed().as_secs_f64();
                Ok(())
            };
            let (ep, ret, success, dist) = rollout(agent, env, cfg, explore_rng, &mut learn)?;
            ls.step += cfg.env.max_episode_steps as u64;
            ls.episode += 1;
            store_episode(agent, buffer, &ep, &cfg.her, &mut *sample_rng, reward);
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
        let t1 = Instant::now();
        let (stepping, mut learning) = ((t1 - t0).as_secs_f64() - step_learn, step_learn);
        if cfg.update_every == UpdateEvery::Cycle {
            for _ in 0..cfg.batches_per_cycle {
                let b = buffer.sample(cfg.batch_size, &cfg.her, None, &mut *sample_rng, reward);
                epoch.add(&agent.update(&b)?);
            }
            agent.update_targets()?;
            learning += t1.elapsed().as_secs_f64();
        }
        Ok((stepping, learning))
    }
}

/// The `her` job.
pub fn run(cfg: &HerJobConfig, run: &mut RunDir) -> Result<()> {
    let mut clock = Clock::start();
    let model = crate::envs::fetch::load_model(cfg.env.name)?;
    let mut job = Job::new(cfg, &model)?;
    let marks = restore(run, &mut clock, &mut job.parts())?;
    if marks.is_some() {
        crate::snapshot::ensure_before_end(job.ls.epoch, cfg.n_epochs)?;
        let snap = run.file(crate::snapshot::FILE);
        run.say(&format!("resuming at frame {} (epoch {}) from {}", job.ls.step, job.ls.epoch, snap.display()))?;
    }
    let mut train = CsvMarks::open(marks.as_ref(), run, "train.csv", TrainRow::COLUMNS)?;
    let mut eval = CsvMarks::open(marks.as_ref(), run, "eval.csv", EvalRow::COLUMNS)?;
    let mut learner = CsvMarks::open(marks.as_ref(), run, "learner.csv", LearnerRow::COLUMNS)?;
    let (name, strategy) = (cfg.env.name.name(), format!("{:?}", cfg.her.strategy).to_lowercase());
    let (k, epochs, per_epoch) = (cfg.her.k, cfg.n_epochs, cfg.steps_per_epoch());
    run.say(&format!("her: {name} DDPG + HER ({strategy}, k={k}), {epochs} epochs × {per_epoch} env steps"))?;
    let mut bar = Progress::new("her", cfg.n_epochs * cfg.steps_per_epoch(), "steps");
    bar.set(job.ls.step);
    while job.ls.epoch < cfg.n_epochs {
        let mut epoch = LearnerRow::default();
        let (mut env_time, mut learn_time) = (0.0, 0.0);
        for _cycle in 0..cfg.n_cycles {
            check_interrupt()?;
            let (stepping, learning) = job.cycle(cfg, &mut train, &mut epoch, &clock)?;
            env_time += stepping;
            learn_time += learning;
            bar.set(job.ls.step);
        }
        let ls = &mut job.ls;
        ls.epoch += 1;
        let updates = epoch.updates;
        learner.write(&LearnerRow {
            frame: ls.step,
            step: ls.step,
            epoch: ls.epoch,
            env_steps_per_s: cfg.steps_per_epoch() as f64 / env_time.max(1e-9),
            updates_per_s: if updates > 0 { updates as f64 / learn_time.max(1e-9) } else { 0.0 },
            ..epoch
        })?;
        let eval_t0 = Instant::now();
        let out = io::evaluate_epoch(&job.agent, &mut job.eval_env, cfg, job.ls.epoch, &model, run)?;
        let ls = &mut job.ls;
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
        let (e, step, success, any, dist) = (ls.epoch, ls.step, out.success, out.any_success, out.final_distance);
        run.note(&format!(
            "eval epoch {e} (step {step}): success {success:.3} (any step {any:.3}), final distance {dist:.3} m"
        ))?;
        bar.message(format!("epoch {} eval success {:.2}", ls.epoch, out.success));
        job.agent.save(&run.file("checkpoint.safetensors"))?;
        if job.ls.epoch < cfg.n_epochs {
            let marks = CsvMarks::of(&[&train, &eval, &learner])?;
            crate::harness::save_snapshot_of(run, marks, &clock, &mut job.parts())?;
        }
    }
    bar.finish();
    say_done(run, "her", job.ls.step, &clock, job.ls.last_success, "")
}
