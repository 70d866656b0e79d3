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
//!
//! The config is `ppo/config.rs`; `ppo.csv`'s row, checkpoint, resume state, evaluation `ppo/io.rs`.

mod config;
mod io;

pub use config::{AgentConfig, KlEstimator, OnPolicyConfig, PpoChoices};
use io::mean_std;
pub use io::{eval_checkpoint, eval_frames, render_checkpoint, std_profile, AgentState, PpoRow};

use crate::buffers::rollout::{ppo_clip_loss, RolloutBatch, RolloutBuffer, RolloutStep};
use crate::envs::hammer::{HammerEnv, ACT, OBS};
use crate::envs::recorded::RecordedEnv;
use crate::envs::vec::{VecEnv, Workers};
use crate::harness::demos::{pretrain, Demos};
use crate::harness::episodes::Episodes;
use crate::harness::eval::{At, Evaluator};
use crate::harness::evaluate::mean_action;
use crate::harness::logs::HammerLogs;
use crate::harness::schedule::{Every, Until};
use crate::harness::{restore, stall_hook, Clock};
use crate::logging::{check_interrupt, Progress, RunDir};
use crate::nets::{
    clip_grad_norm, Actor, ActorConfig, Adam, AdamConfig, Checkpoint, Grad, GradSum, Params, StdMode, ValueNet,
};
use crate::seeding::derive;
use crate::snapshot::{PlainState, Resumable};
use anyhow::{bail, Result};
use candle_core::{Device, Tensor, Var, D};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;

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
        let mut acc = GradSum::new(&self.params);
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
                acc.add(&grads)?;
            }
        }
        if cfg.ppo.step_per_minibatch {
            return Ok(());
        }
        if let Some(grads) = acc.total()? {
            let (norm, scale) = clip_grad_norm(&grads, &self.params, cfg.agent.max_grad_norm)?;
            sum.m.grad_norm += norm;
            sum.steps += 1;
            self.opt.step_scaled(&[&grads], scale)?;
        }
        Ok(())
    }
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

impl PlainState for LoopState {}

/// The `on_policy` job.
pub fn run(cfg: &OnPolicyConfig, run: &mut RunDir) -> Result<()> {
    let mut clock = Clock::start();
    let model = HammerEnv::load_model(&cfg.env)?;
    let mut agent = Agent::new(&cfg.agent, cfg.seed)?;
    let demos = Demos::load(&cfg.demos)?.pairs();
    let until = Until::frames(cfg.num_train_frames, cfg.env.action_repeat);
    let eval_every = Every::new(cfg.eval_every_frames);
    // One pool for the env workers and the evaluation episodes.
    let eval_threads = Evaluator::threads(cfg.eval_workers, cfg.num_eval_episodes);
    let pool = Arc::new(Workers::new(cfg.env_threads.min(cfg.num_envs).max(eval_threads))?);
    let envs = (0..cfg.num_envs)
        .map(|k| RecordedEnv::new(model.clone(), &cfg.env, derive(cfg.seed, "train_env", k as u64)))
        .collect::<Result<Vec<_>>>()?;
    let mut env = VecEnv::new(envs, pool.clone(), cfg.env_threads)?;
    let mut ls = LoopState::default();
    // Pretraining is skipped on resume; the reference comes from the snapshot too.
    let marks = restore(run, &mut clock, &mut [("agent", &mut agent), ("env", &mut env), ("loop", &mut ls)])?;
    let resumed = marks.is_some();
    if resumed {
        crate::snapshot::ensure_before_end(ls.step, until.total_steps)?;
    }
    let mut logs = HammerLogs::open::<PpoRow>(run, marks.as_ref(), "ppo.csv")?;
    io::announce(cfg, run, demos.1.len() / ACT, resumed.then_some((until.frame(ls.step), ls.step)))?;

    // 1. BC pretraining, then freeze the reference (done already when resuming).
    if !resumed {
        pretrain_reference(&mut agent, cfg, &demos, &mut logs)?;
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
        let steps = (cfg.rollout_length as u64).min(until.total_steps - ls.step) as usize;
        iteration(&mut agent, &mut env, &mut roll, steps, cfg, &mut ls, &mut logs, (&until, &clock))?;
        bar.set(until.frame(ls.step));
    }
    bar.finish();
    let collection =
        format!("; rollout collection {:.0} agent steps/s", ls.collected as f64 / ls.collect_time.max(1e-9));
    crate::harness::say_done(run, "on_policy", cfg.num_train_frames, &clock, last_success, &collection)?;
    Ok(())
}

/// `pretrain_steps` BC steps on minibatches of demo pairs drawn with
/// replacement, then the actor is frozen as the reference.
fn pretrain_reference(
    agent: &mut Agent,
    cfg: &OnPolicyConfig,
    (demo_obs, demo_act): &(Vec<f32>, Vec<f32>),
    logs: &mut HammerLogs,
) -> Result<()> {
    let n_demo = demo_act.len() / ACT;
    let mut bc_rng = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "bc", 0));
    let device = Device::Cpu;
    pretrain(cfg.pretrain_steps, &mut logs.pretrain, || {
        let idx: Vec<usize> =
            (0..cfg.pretrain_batch_size).map(|_| rand::Rng::gen_range(&mut bc_rng, 0..n_demo)).collect();
        let o: Vec<f32> = idx.iter().flat_map(|&k| demo_obs[k * OBS..(k + 1) * OBS].iter().copied()).collect();
        let a: Vec<f32> = idx.iter().flat_map(|&k| demo_act[k * ACT..(k + 1) * ACT].iter().copied()).collect();
        let b = idx.len();
        agent.bc(&Tensor::from_vec(o, (b, OBS), &device)?, &Tensor::from_vec(a, (b, ACT), &device)?)
    })?;
    agent.freeze_reference()
}

/// One PPO iteration: collect `steps` agent steps (sampled actions, old
/// log-probs), values under no gradient, GAE, normalised advantages, the
/// update; one `ppo.csv` row.
#[allow(clippy::too_many_arguments)]
fn iteration(
    agent: &mut Agent,
    env: &mut VecEnv<RecordedEnv>,
    roll: &mut RolloutBuffer,
    steps: usize,
    cfg: &OnPolicyConfig,
    ls: &mut LoopState,
    logs: &mut HammerLogs,
    (until, clock): (&Until, &Clock),
) -> Result<()> {
    let t0 = Instant::now();
    roll.clear();
    let segments = collect(agent, env, steps, ls, logs, (until, clock))?;
    let obs_all: Vec<f32> = segments.iter().flat_map(|s| s.rows.iter().flat_map(|r| r.0)).collect();
    let next_obs: Vec<f32> = segments.iter().flat_map(|s| s.next_obs.iter().copied()).collect();
    let values = agent.values(&obs_all)?;
    let next_values = agent.values(&next_obs)?;
    fill(roll, &segments, &values, &next_values, cfg.ppo.bootstrap_time_limit)?;
    ls.collect_time += t0.elapsed().as_secs_f64();
    ls.collected += steps as u64;

    let raw = roll.finish(cfg.agent.gamma as f32, cfg.agent.gae_lambda as f32).to_vec();
    let (raw_advantage_mean, raw_advantage_std) = mean_std(&raw);
    let (returns_mean, returns_std) = mean_std(roll.returns());
    let batch_reward = roll.rewards().iter().map(|&r| r as f64).sum::<f64>() / roll.len().max(1) as f64;
    roll.normalize_advantages();
    let (advantage_mean, advantage_std) = mean_std(roll.advantages());
    let m = agent.update(roll, cfg)?;
    let n_probe = roll.len().min(256);
    let probe = Tensor::from_slice(&roll.observations()[..OBS * n_probe], (n_probe, OBS), &Device::Cpu)?;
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
    env: &mut VecEnv<RecordedEnv>,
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
