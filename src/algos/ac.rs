//! BC + off-policy actor-critic on the hammer task (CS224R HW2 2026 P3,
//! the handout's Problem 3 and the course's starter code), read top to bottom:
//! the agent (act / bc / update_critic / update_actor), then the training loop
//! (the config is `ac/config.rs`; CSV rows, checkpoint, resume state `ac/io.rs`).
//!
//! - Actor: obs → 256 → 256 → 4, tanh mean, TruncatedNormal with fixed σ.
//! - N critics on concat(obs, act) with LayerNorm; EMA targets (τ).
//! - Target y = r + γⁿ · min(Q̄_i, Q̄_j)(s′, a′), i ≠ j drawn at random,
//!   a′ ~ π(s′) with noise clip; loss Σ_i mean (Q_i − sg(y))².
//! - Actor loss −(1/N) Σ_i Q_i(s, a), a ~ π(s); BC loss −log π(a|s) on demos.
//! - 2000 BC steps first; then per agent step `utd` critic updates on fresh
//!   batches and, after `warmup` frames, one actor update, plus a BC step every
//!   `bc_freq` agent steps. The replay buffer starts with the demos.

mod config;
mod io;

pub use config::{AgentConfig, OffPolicyConfig};
pub use io::{eval_checkpoint, render_checkpoint, AgentState, LearnerRow};

use crate::buffers::replay::{Batch, ReplayBuffer, ReplayConfig};
use crate::envs::hammer::{HammerEnv, ACT, OBS};
use crate::envs::recorded::RecordedEnv;
use crate::harness::evaluate::mean_action;
use crate::harness::{
    demos::{pretrain, Demos},
    episodes::Episodes,
    eval::{At, Evaluator},
    logs::HammerLogs,
    restore,
    schedule::{Every, Until},
    stall_hook, Clock,
};
use crate::logging::{check_interrupt, Progress, RunDir};
use crate::nets::{
    ensemble::{self, Members},
    join,
    tape::Tape,
    Actor, ActorConfig, Adam, AdamConfig, Backward, Checkpoint, CriticConfig, CriticEnsemble, Grad, Params,
};
use crate::{seeding::derive, snapshot::PlainState, snapshot::Resumable};
use anyhow::{bail, Result};
use candle_core::{Device, Tensor, D};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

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
    /// The tapes (training) or the graph reference (tests): [`Agent::set_backward`].
    backward: Backward,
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
        let backward = Backward::Taped;
        Ok(Agent { actor, critics, targets, actor_opt, critic_opts, tapes, backward, cfg: cfg.clone(), rng, device })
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
    /// `backward_taped`) into reused buffers, without candle's graph (bitwise
    /// the graph's: [`Backward::Graph`] runs the reference, for the tests).
    pub fn update_critic(&mut self, batch: &Batch) -> Result<CriticMetrics> {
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
        let (data, taped) = (&data, self.backward == Backward::Taped);
        let update = move |lo: usize, opts: &mut [Adam], tape: &mut Tape| data.update(lo, opts, taped.then_some(tape));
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
    /// step only), through the frozen critics' taped passes
    /// ([`crate::nets::ensemble::q_ascent`]; with two learner threads, the
    /// members' halves on one each).
    pub fn update_actor(&mut self, obs: &Tensor) -> Result<f64> {
        let a = self.actor.dist(obs, Some(self.cfg.stddev))?.sample(Some(self.cfg.stddev_clip), &mut self.rng)?;
        let split = self.cfg.learner_threads >= 2 && self.critics.len() >= 2;
        let tapes = (self.backward == Backward::Taped).then_some(&mut self.tapes[..]);
        let (loss, grads) = ensemble::q_ascent(&self.critics, obs, &a, split, tapes)?;
        let Some(grads) = grads else { bail!("actor_loss is {loss}: training diverged (NaN/inf in a loss)") };
        self.actor_opt.step(&grads)?;
        Ok(loss)
    }

    /// Which backward pass the updates take: the tapes (every run) or the
    /// graph reference of `nets::reference` (the tests).
    pub fn set_backward(&mut self, backward: Backward) {
        self.backward = backward;
    }

    pub fn device(&self) -> &Device {
        &self.device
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

fn finite(t: &Tensor, name: &str) -> Result<f64> {
    let v = t.to_scalar::<f32>()? as f64;
    if !v.is_finite() {
        bail!("{name} is {v}: training diverged (NaN/inf in a loss)");
    }
    Ok(v)
}

/// The job's resumable parts, named once: `parts!(mut; agent, replay, demo_buf,
/// demos, env, loop_state)` for the restore at the start, `parts!(ref; …)` for the snapshot at each evaluation (the replay buffer's unfinished
/// episode with them; the demo buffer's sampling stream).
macro_rules! parts {
    (@r mut $x:expr) => { &mut $x };
    (@r ref $x:expr) => { &$x };
    (@dyn mut) => { &mut dyn Resumable };
    (@dyn ref) => { &dyn Resumable };
    (@rng mut $d:ident) => { $d.rng_mut() };
    (@rng ref $d:ident) => { $d.rng() };
    ($m:tt; $agent:ident, $replay:ident, $demo_buf:ident, $demos:ident, $env:ident, $ls:ident) => {
        [
            ("agent", parts!(@r $m $agent) as parts!(@dyn $m)),
            ("replay", parts!(@r $m $replay)),
            ("demo_rng", parts!(@rng $m $demo_buf)),
            ("demos", parts!(@r $m $demos)),
            ("env", parts!(@r $m $env)),
            ("loop", parts!(@r $m $ls)),
        ]
    };
}

/// The `off_policy` job.
pub fn run(cfg: &OffPolicyConfig, run: &mut RunDir) -> Result<()> {
    let mut clock = Clock::start();
    let model = HammerEnv::load_model(&cfg.env)?;
    let mut agent = Agent::new(&cfg.agent, cfg.seed)?;
    let mut demos = Demos::load(&cfg.demos)?;
    let (mut replay, mut demo_buf) = buffers(cfg, &demos)?;
    let mut env = RecordedEnv::new(model.clone(), &cfg.env, derive(cfg.seed, "train_env", 0))?;
    let until = Until::frames(cfg.num_train_frames, cfg.env.action_repeat);
    let (eval_every, log_every) = (Every::new(cfg.eval_every_frames), Every::new(cfg.log_every_frames));
    let mut ls = LoopState::default();
    let marks = restore(run, &mut clock, &mut parts!(mut; agent, replay, demo_buf, demos, env, ls))?;
    let resumed = marks.is_some();
    if resumed {
        crate::snapshot::ensure_before_end(ls.step, until.total_steps)?;
    } else {
        replay.start_episode(env.obs())?;
    }
    let mut logs = HammerLogs::open::<LearnerRow>(run, marks.as_ref(), "learner.csv")?;
    io::announce(cfg, run, &demo_buf, resumed.then_some((until.frame(ls.step), ls.step)))?;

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
            let parts = parts!(ref; agent, replay, demo_buf, demos, env, ls);
            let r = evaluator.step(run, &mut logs, &policy, at, &clock, |p| agent.save(p), &parts)?;
            last_success = r.success_rate;
            bar.message(format!("eval success {:.2}", r.success_rate));
        }
        if step == until.total_steps {
            break;
        }

        // Act and store (an episode's end writes its train.csv row), then learn.
        let next = until.frame(step + 1);
        let a = agent.act(env.obs(), false)?;
        let out = env.step(&a)?;
        replay.push(&a, out.reward, 1.0, &out.obs, out.done)?;
        ls.episodes.step(out.reward);
        if out.done {
            ls.episodes.end(&mut logs.train, (next, step + 1), until.repeat, clock.elapsed(), replay.len())?;
            replay.start_episode(env.reset()?)?;
        }

        learn(&mut agent, &mut replay, &mut demo_buf, &mut ls.means, cfg, (frame, step))?;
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

/// The replay buffer (the demos first, n-step windows) and the demo buffer BC
/// samples from (the demos only; one-step windows: only (s, a) is used).
fn buffers(cfg: &OffPolicyConfig, demos: &Demos) -> Result<(ReplayBuffer, ReplayBuffer)> {
    let replay_cfg = |stream: &str, nstep: usize| ReplayConfig {
        obs_dim: OBS,
        act_dim: ACT,
        capacity: cfg.replay_buffer_size,
        nstep,
        gamma: cfg.discount,
        seed: derive(cfg.seed, stream, 0),
    };
    Ok((demos.replay_buffer(replay_cfg("replay", cfg.nstep))?, demos.replay_buffer(replay_cfg("demos", 1))?))
}

/// The updates of one agent step: `utd` critic updates on fresh replay batches;
/// from `warmup` frames on, one actor update on the last of them and, every
/// `bc_freq` agent steps, a BC step on a demo batch. Their metrics go to `means`.
fn learn(
    agent: &mut Agent,
    replay: &mut ReplayBuffer,
    demo_buf: &mut ReplayBuffer,
    means: &mut LearnerRow,
    cfg: &OffPolicyConfig,
    (frame, step): (u64, u64),
) -> Result<()> {
    let device = agent.device().clone();
    let mut last_batch = None;
    for _ in 0..cfg.utd {
        let batch = replay.sample(cfg.batch_size, &device)?;
        let m = agent.update_critic(&batch)?;
        means.critic_loss.add(m.critic_loss);
        means.critic_q_mean.add(m.critic_q_mean);
        means.target_q_mean.add(m.target_q_mean);
        last_batch = Some(batch);
    }
    if frame >= cfg.warmup {
        let batch = last_batch.expect("utd ≥ 1");
        means.actor_loss.add(agent.update_actor(&batch.obs)?);
        if step % cfg.bc_freq.max(1) == 0 {
            means.bc_loss.add(agent.bc(&demo_buf.sample(cfg.batch_size, &device)?)?);
        }
    }
    Ok(())
}
