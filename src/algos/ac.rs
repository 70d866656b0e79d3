//! BC + off-policy actor-critic on the hammer task (CS224R HW2 2026 P3,
//! SPEC §5), read top to bottom: config, agent (act / bc / update_critic /
//! update_actor), then the training loop.
//!
//! - Actor: obs → 256 → 256 → 4, tanh mean, TruncatedNormal with fixed σ.
//! - N critics on concat(obs, act) with LayerNorm; EMA targets (τ).
//! - Target y = r + γⁿ · min(Q̄_i, Q̄_j)(s′, a′), i ≠ j drawn at random,
//!   a′ ~ π(s′) with noise clip; loss Σ_i mean (Q_i − sg(y))².
//! - Actor loss −(1/N) Σ_i Q_i(s, a), a ~ π(s); BC loss −log π(a|s) on demos.
//! - 2000 BC steps first; then per agent step `utd` critic updates on fresh
//!   batches and, after `warmup` frames, one actor update, plus a BC step every
//!   `bc_freq` agent steps. The replay buffer starts with the demos.

use crate::buffers::replay::{Batch, ReplayBuffer, ReplayConfig, ReplayState};
use crate::envs::hammer::{HammerConfig, HammerEnv};
use crate::evaluate::{evaluate, mean_action, workers, EvalResult};
use crate::logging::{check_interrupt, Cell, Progress, RunDir};
use crate::nets::{
    join, load_checkpoint, save_checkpoint, soft_update, Actor, ActorConfig, Adam, AdamConfig, CriticConfig,
    CriticEnsemble, Grad, Params,
};
use crate::resume::{CsvMarks, EpisodeTape, RngState, State};
use crate::seeding::derive;
use anyhow::{bail, Context, Result};
use candle_core::{Device, Tensor, Var, D};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

const OBS: usize = 39;
const ACT: usize = 4;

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
    cfg: AgentConfig,
    rng: ChaCha8Rng,
    device: Device,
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
        Ok(Agent { actor, critics, targets, actor_opt, critic_opts, cfg: cfg.clone(), rng, device })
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

    /// One critic update on `batch`, then the EMA of the targets.
    pub fn update_critic(&mut self, batch: &Batch) -> Result<CriticMetrics> {
        let (n, std, clip, tau) =
            (self.critics.len(), self.cfg.stddev, self.cfg.stddev_clip, self.cfg.critic_target_tau);
        let split = self.cfg.learner_threads > 1;
        let next_act =
            self.actor.dist_with(&batch.next_obs, Some(std), Grad::Frozen)?.sample(Some(clip), &mut self.rng)?;
        let [i, j] = self.targets.random_pair(&mut self.rng);
        let xn = CriticEnsemble::input(&batch.next_obs, &next_act)?;
        let targets = &self.targets;
        let (qi, qj) = if split {
            join(|| targets.forward_member(i, &xn, Grad::Frozen), || targets.forward_member(j, &xn, Grad::Frozen))
        } else {
            (targets.forward_member(i, &xn, Grad::Frozen), targets.forward_member(j, &xn, Grad::Frozen))
        };
        let target_q = qi?.minimum(&qj?)?;
        let y = (&batch.rew + (&batch.discount * &target_q)?)?.detach();
        let x = CriticEnsemble::input(&batch.obs, &batch.act)?;
        let (critics, y_ref, x_ref) = (&self.critics, &y, &x);
        // Members lo..lo+k: Σ_i MSE(Q_i, y), one backward, each member's Adam
        // step and EMA. Members are independent given y, so halves can run on
        // two threads.
        let update = move |lo: usize, opts: &mut [Adam]| -> candle_core::Result<(f64, f64)> {
            let (mut total, mut qsum): (Option<Tensor>, f64) = (None, 0.0);
            for m in lo..lo + opts.len() {
                let q = critics.forward_member(m, x_ref, Grad::Track)?;
                qsum += q.mean_all()?.to_scalar::<f32>()? as f64;
                let l = (q - y_ref)?.sqr()?.mean_all()?;
                total = Some(match total {
                    None => l,
                    Some(t) => (t + l)?,
                });
            }
            let Some(total) = total else { return Ok((0.0, 0.0)) };
            let grads = total.backward()?;
            for (k, opt) in opts.iter_mut().enumerate() {
                opt.step(&grads)?;
                soft_update(&critics.member_vars(lo + k), &targets.member_vars(lo + k), tau)?;
            }
            Ok((total.to_scalar::<f32>()? as f64, qsum))
        };
        let (loss, qsum) = if split && n > 1 {
            let (first, second) = self.critic_opts.split_at_mut(n / 2);
            let (a, b) = join(|| update(0, first), || update(n / 2, second));
            let (a, b) = (a?, b?);
            (a.0 + b.0, a.1 + b.1)
        } else {
            update(0, &mut self.critic_opts)?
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

    /// One actor update: maximise the ensemble's mean Q of a ~ π(s) (policy step only).
    pub fn update_actor(&mut self, obs: &Tensor) -> Result<f64> {
        let a = self.actor.dist(obs, Some(self.cfg.stddev))?.sample(Some(self.cfg.stddev_clip), &mut self.rng)?;
        let n = self.critics.len();
        if self.cfg.learner_threads < 2 || n < 2 {
            let all: Vec<usize> = (0..n).collect();
            let q = self.critics.forward_members(obs, &a, &all, Grad::Frozen)?;
            let loss = q.mean_all()?.neg()?;
            let value = finite(&loss, "actor_loss")?;
            self.actor_opt.step(&loss.backward()?)?;
            return Ok(value);
        }
        // Two-stage backprop so the critics can run on two threads: first
        // G = ∂loss/∂a through the frozen critics (halves in parallel), then
        // the actor's gradient from the surrogate Σ a ⊙ sg(G).
        let a_leaf = Var::from_tensor(&a.detach())?;
        let x = CriticEnsemble::input(obs, a_leaf.as_tensor())?;
        let (critics, x, a_leaf) = (&self.critics, &x, &a_leaf);
        let half = move |lo: usize, hi: usize| -> candle_core::Result<(f32, Tensor)> {
            let mut total: Option<Tensor> = None;
            for m in lo..hi {
                let q = critics.forward_member(m, x, Grad::Frozen)?.sum_all()?;
                total = Some(match total {
                    None => q,
                    Some(t) => (t + q)?,
                });
            }
            let total = total.expect("non-empty half");
            let g = total.backward()?;
            let g = g.get(a_leaf.as_tensor()).expect("the gradient reaches the action").clone();
            Ok((total.to_scalar::<f32>()?, g))
        };
        let (r1, r2) = join(|| half(0, n / 2), || half(n / 2, n));
        let ((s1, g1), (s2, g2)) = (r1?, r2?);
        let scale = -1.0 / (n * obs.dim(0)?) as f64;
        let g = ((g1 + g2)? * scale)?;
        let surrogate = (&a * g)?.sum_all()?;
        self.actor_opt.step(&surrogate.backward()?)?;
        let value = (s1 + s2) as f64 * scale;
        if !value.is_finite() {
            bail!("actor_loss is {value}: training diverged (NaN/inf in a loss)");
        }
        Ok(value)
    }

    fn nets(&self) -> [(&'static str, &dyn Params); 3] {
        [("actor", &self.actor), ("critic", &self.critics), ("critic_target", &self.targets)]
    }

    /// Save the networks (atomically, see [`save_checkpoint`]).
    pub fn save(&self, path: &Path) -> Result<()> {
        save_checkpoint(path, &self.nets()).with_context(|| format!("cannot write checkpoint {}", path.display()))
    }

    /// Load networks saved by [`Agent::save`].
    pub fn load(&mut self, path: &Path) -> Result<()> {
        load_checkpoint(path, &self.nets()).with_context(|| format!("cannot load checkpoint {}", path.display()))
    }

    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Networks, targets, optimiser moments and RNG into a resume snapshot.
    pub fn save_state(&self, st: &mut State) -> Result<AgentState> {
        st.put_nets(&self.nets());
        let actor_adam = st.put_adam("adam/actor", &self.actor_opt)?;
        let critic_adams = self
            .critic_opts
            .iter()
            .enumerate()
            .map(|(i, o)| st.put_adam(&format!("adam/critic{i}"), o))
            .collect::<Result<Vec<_>>>()?;
        Ok(AgentState { rng: RngState::of(&self.rng), actor_adam, critic_adams })
    }

    /// Restore what [`Agent::save_state`] wrote (same config).
    pub fn load_state(&mut self, st: &State, s: &AgentState) -> Result<()> {
        st.load_nets(&self.nets())?;
        st.load_adam("adam/actor", &mut self.actor_opt, &s.actor_adam)?;
        if s.critic_adams.len() != self.critic_opts.len() {
            bail!("resume state has {} critic optimisers, the agent {}", s.critic_adams.len(), self.critic_opts.len());
        }
        for (i, (o, t)) in self.critic_opts.iter_mut().zip(&s.critic_adams).enumerate() {
            st.load_adam(&format!("adam/critic{i}"), o, t)?;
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

/// Everything the training loop needs, besides arrays, to continue exactly
/// (saved after each evaluation; see [`crate::resume`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct LoopState {
    /// The agent step whose evaluation was the last thing done.
    step: u64,
    episode: u64,
    ep_reward: f64,
    ep_len: u64,
    last_success: f64,
    means_sums: [f64; 5],
    means_counts: [u64; 5],
    /// Wall time of the run so far (continues `total_time`).
    elapsed_s: f64,
    tape: EpisodeTape,
    agent: AgentState,
    replay: ReplayState,
    demo_rng: RngState,
    /// Of the demo files (BC batches are drawn from them after a resume too).
    demos_fingerprint: String,
    csv: CsvMarks,
}

fn finite(t: &Tensor, name: &str) -> Result<f64> {
    let v = t.to_scalar::<f32>()? as f64;
    if !v.is_finite() {
        bail!("{name} is {v}: training diverged (NaN/inf in a loss)");
    }
    Ok(v)
}

/// Evaluate the agent's mean action.
pub fn evaluate_agent(
    agent: &Agent,
    model: &Arc<crate::sim::Model>,
    cfg: &OffPolicyConfig,
    seeds: &[u64],
) -> Result<EvalResult> {
    let policy = mean_action(&agent.actor, Some(cfg.agent.stddev));
    evaluate(model, &cfg.env, seeds, workers(cfg.eval_workers), &policy)
}

pub const TRAIN_COLUMNS: &[&str] = crate::logging::HAMMER_TRAIN_COLUMNS;
pub const EVAL_COLUMNS: &[&str] = crate::logging::HAMMER_EVAL_COLUMNS;
pub const LEARNER_COLUMNS: &[&str] =
    &["frame", "step", "critic_loss", "critic_q_mean", "target_q_mean", "actor_loss", "bc_loss"];
pub const PRETRAIN_COLUMNS: &[&str] = &["frame", "step", "bc_loss"];

/// Running means of learner metrics between two log rows.
#[derive(Default)]
struct Means {
    sums: [f64; 5],
    counts: [u64; 5],
}

impl Means {
    fn add(&mut self, k: usize, v: f64) {
        self.sums[k] += v;
        self.counts[k] += 1;
    }
    fn take(&mut self) -> [Cell; 5] {
        let out = std::array::from_fn(|k| {
            if self.counts[k] == 0 {
                Cell::Missing
            } else {
                Cell::Float(self.sums[k] / self.counts[k] as f64)
            }
        });
        *self = Means::default();
        out
    }
}

/// Load the demos into a fresh replay buffer (SPEC §4).
fn demo_buffer(dir: &Path, cfg: &ReplayConfig) -> Result<ReplayBuffer> {
    let demos = crate::npz::load_demos(dir)?;
    if demos.is_empty() {
        bail!("no demo_*.npz files in {} (run `hammerlab demos`)", dir.display());
    }
    let mut buf = ReplayBuffer::new(cfg.clone());
    for d in &demos {
        add_demo(&mut buf, d)?;
    }
    Ok(buf)
}

/// A demo of L rows (course layout, see [`crate::npz::Demo`]) is an episode of
/// L − 1 transitions: observations rows 0..L, actions/rewards rows 1..L.
fn add_demo(buf: &mut ReplayBuffer, d: &crate::npz::Demo) -> Result<()> {
    let l = d.obs.len();
    if l < 2 {
        return Ok(());
    }
    buf.add_episode(&d.obs, &d.act[1..], &d.rew[1..], &d.discount[1..])?;
    Ok(())
}

/// The `off_policy` job.
pub fn run(cfg: &OffPolicyConfig, run: &mut RunDir) -> Result<()> {
    let start = Instant::now();
    anyhow::ensure!(cfg.agent.num_critics >= 2, "agent.num_critics must be ≥ 2 (the target takes a min over two)");
    anyhow::ensure!(cfg.utd >= 1 && cfg.batch_size >= 1 && cfg.nstep >= 1, "utd, batch_size and nstep must be ≥ 1");
    let env_cfg = cfg.env.clone();
    let model = HammerEnv::load_model(&env_cfg)?;
    let mut agent = Agent::new(&cfg.agent, cfg.seed)?;
    let demos_dir = crate::sim::resolve_path(Path::new(&cfg.demos));
    let replay_cfg = |stream: &str| ReplayConfig {
        obs_dim: OBS,
        act_dim: ACT,
        capacity: cfg.replay_buffer_size,
        nstep: cfg.nstep,
        gamma: cfg.discount,
        seed: derive(cfg.seed, stream, 0),
    };
    let mut replay = demo_buffer(&demos_dir, &replay_cfg("replay"))?;
    // BC batches come from the demos only (one-step windows: only (s, a) is used).
    let mut demo_buf = demo_buffer(&demos_dir, &ReplayConfig { nstep: 1, ..replay_cfg("demos") })?;
    let device = agent.device().clone();

    let repeat = cfg.env.action_repeat.max(1) as u64;
    let total_steps = cfg.num_train_frames / repeat;
    let demos_fingerprint = crate::resume::fingerprint_demos(&demos_dir)?;

    // A snapshot to continue from (`resume=true`), else a fresh start. All of
    // it is restored and checked before any CSV is touched, so a snapshot that
    // does not load costs no rows.
    let mut env = HammerEnv::with_model(model.clone(), &env_cfg, derive(cfg.seed, "train_env", 0))?;
    let (mut tape, mut obs);
    let (mut episode, mut ep_reward, mut ep_len) = (0u64, 0f64, 0u64);
    let mut means = Means::default();
    let mut last_success = f64::NAN;
    let (mut first_step, mut time_offset) = (0u64, 0f64);
    let resumed = match crate::resume::load::<LoopState>(run)? {
        Some((st, l)) => {
            crate::resume::ensure_before_end(l.step, total_steps)?;
            if l.demos_fingerprint != demos_fingerprint {
                bail!("the demos in {} changed since the snapshot; cannot resume exactly", demos_dir.display());
            }
            agent.load_state(&st, &l.agent)?;
            replay.load_state(&st, "replay", &l.replay)?;
            demo_buf.set_rng_state(&l.demo_rng)?;
            // The replay buffer holds the unfinished episode already.
            tape = l.tape.clone();
            obs = tape.replay(&mut env)?;
            (episode, ep_reward, ep_len, last_success) = (l.episode, l.ep_reward, l.ep_len, l.last_success);
            means = Means { sums: l.means_sums, counts: l.means_counts };
            (first_step, time_offset) = (l.step, l.elapsed_s);
            run.resumed_after_s = l.elapsed_s;
            Some(l)
        }
        None => {
            (tape, obs) = EpisodeTape::reset(&mut env)?;
            replay.start_episode(&obs)?;
            None
        }
    };

    let marks = resumed.as_ref().map(|l| &l.csv);
    let mut train_csv = CsvMarks::open(marks, &run.path, "train.csv", TRAIN_COLUMNS)?;
    let mut eval_csv = CsvMarks::open(marks, &run.path, "eval.csv", EVAL_COLUMNS)?;
    let mut learner_csv = CsvMarks::open(marks, &run.path, "learner.csv", LEARNER_COLUMNS)?;
    let mut pretrain_csv = CsvMarks::open(marks, &run.path, "pretrain.csv", PRETRAIN_COLUMNS)?;
    run.say(&format!(
        "off_policy: {} demos ({} transitions), N={} critics, utd={}, {} frames",
        demo_buf.num_episodes(),
        demo_buf.len(),
        cfg.agent.num_critics,
        cfg.utd,
        cfg.num_train_frames
    ))?;
    if resumed.is_some() {
        run.say(&format!(
            "resuming at frame {} (step {first_step}) from {}",
            first_step * repeat,
            crate::resume::FILE
        ))?;
    }

    // 1. Behaviour cloning on the demos (done already when resuming).
    let pretrain_steps = if resumed.is_some() { 0 } else { cfg.pretrain_steps };
    let mut bar = Progress::new("bc pretrain", pretrain_steps as u64, "steps");
    for i in 0..pretrain_steps {
        check_interrupt()?;
        let loss = agent.bc(&demo_buf.sample(cfg.batch_size, &device)?)?;
        if i % 100 == 0 || i + 1 == cfg.pretrain_steps {
            pretrain_csv.row(&[0i64.into(), (i as i64).into(), loss.into()])?;
            bar.set(i as u64 + 1);
            bar.message(format!("bc_loss {loss:.3}"));
        }
    }
    bar.finish();

    // 2. RL with the replay buffer.
    let seeds = crate::evaluate::eval_seeds(cfg.seed, cfg.num_eval_episodes);
    let elapsed = || time_offset + start.elapsed().as_secs_f64();
    let mut bar = Progress::new("off_policy", cfg.num_train_frames, "frames");
    bar.set(first_step * repeat);
    let mut fps_clock = (Instant::now(), first_step * repeat);
    for step in first_step..=total_steps {
        check_interrupt()?;
        let frame = step * repeat;
        crate::resume::stall_hook(frame);
        // A resumed run's first step was evaluated before the snapshot.
        let evaluated = resumed.is_some() && step == first_step;
        if (frame.is_multiple_of(cfg.eval_every_frames.max(1)) || step == total_steps) && !evaluated {
            let t0 = Instant::now();
            let r = evaluate_agent(&agent, &model, cfg, &seeds)?;
            r.log(&mut eval_csv, frame, step, episode, elapsed())?;
            last_success = r.success_rate;
            bar.message(format!("eval success {:.2}", r.success_rate));
            run.log(&format!(
                "eval frame {frame}: success {:.3} reward {:.3} ({:.1}s)",
                r.success_rate,
                r.mean_reward,
                t0.elapsed().as_secs_f64()
            ))?;
            agent.save(&run.file("checkpoint.safetensors"))?;
            if cfg.save_video {
                let video = run.file(&format!("videos/eval_{frame}.mp4"));
                record_video(&agent, &model, &env_cfg, cfg.agent.stddev, seeds.first().copied().unwrap_or(0), &video)?;
            }
            if step < total_steps {
                let mut st = State::new();
                let agent_state = agent.save_state(&mut st)?;
                let replay_state = replay.save_state(&mut st, "replay")?;
                st.set_meta(&LoopState {
                    step,
                    episode,
                    ep_reward,
                    ep_len,
                    last_success,
                    means_sums: means.sums,
                    means_counts: means.counts,
                    elapsed_s: elapsed(),
                    tape: tape.snapshot(&obs),
                    agent: agent_state,
                    replay: replay_state,
                    demo_rng: demo_buf.rng_state(),
                    demos_fingerprint: demos_fingerprint.clone(),
                    csv: CsvMarks::of(&[&train_csv, &eval_csv, &learner_csv, &pretrain_csv])?,
                })?;
                st.save(&run.file(crate::resume::FILE))?;
            }
        }
        if step == total_steps {
            break;
        }

        // Act and store.
        let a = agent.act(&obs, false)?;
        let out = env.step(&a)?;
        tape.record(&a);
        replay.push(&a, out.reward, 1.0, &out.obs, out.done)?;
        ep_reward += f64::from(out.reward);
        ep_len += 1;
        obs = out.obs;
        if out.done {
            episode += 1;
            let (t, f0) = fps_clock;
            let fps = (frame + repeat - f0) as f64 / t.elapsed().as_secs_f64().max(1e-9);
            fps_clock = (Instant::now(), frame + repeat);
            train_csv.record(&[
                ("frame", (frame + repeat).into()),
                ("step", (step + 1).into()),
                ("episode", episode.into()),
                ("episode_reward", ep_reward.into()),
                ("episode_length", (ep_len * repeat).into()),
                ("fps", fps.into()),
                ("total_time", elapsed().into()),
                ("buffer_size", replay.len().into()),
            ])?;
            (tape, obs) = EpisodeTape::reset(&mut env)?;
            replay.start_episode(&obs)?;
            ep_reward = 0.0;
            ep_len = 0;
        }

        // Learn.
        let mut last_batch = None;
        for _ in 0..cfg.utd {
            let batch = replay.sample(cfg.batch_size, &device)?;
            let m = agent.update_critic(&batch)?;
            means.add(0, m.critic_loss);
            means.add(1, m.critic_q_mean);
            means.add(2, m.target_q_mean);
            last_batch = Some(batch);
        }
        if frame >= cfg.warmup {
            let batch = last_batch.expect("utd ≥ 1");
            means.add(3, agent.update_actor(&batch.obs)?);
            if step % cfg.bc_freq.max(1) == 0 {
                means.add(4, agent.bc(&demo_buf.sample(cfg.batch_size, &device)?)?);
            }
        }
        let next = frame + repeat;
        if next % cfg.log_every_frames.max(1) < repeat {
            let [a, b, c, d, e] = means.take();
            learner_csv.row(&[next.into(), (step + 1).into(), a, b, c, d, e])?;
        }
        bar.set(next);
    }
    bar.finish();
    let wall = elapsed();
    run.say(&format!(
        "off_policy done: {} frames in {:.1} s ({:.0} frames/s), final eval success {:.2}",
        cfg.num_train_frames,
        wall,
        cfg.num_train_frames as f64 / wall.max(1e-9),
        last_success
    ))?;
    Ok(())
}

/// Render one evaluation episode (mean action) to an MP4.
pub fn record_video(
    agent: &Agent,
    model: &Arc<crate::sim::Model>,
    env_cfg: &HammerConfig,
    std: f64,
    seed: u64,
    path: &Path,
) -> Result<()> {
    let policy = mean_action(&agent.actor, Some(std));
    crate::evaluate::record_episode(model, env_cfg, &crate::sim::render::RenderConfig::default(), seed, &policy, path)
        .map(|_| ())
}

/// `hammerlab eval RUN_DIR`: re-evaluate a run's checkpoint.
pub fn eval_checkpoint(cfg: &OffPolicyConfig, run_dir: &Path) -> Result<EvalResult> {
    let env_cfg = cfg.env.clone();
    let model = HammerEnv::load_model(&env_cfg)?;
    let mut agent = Agent::new(&cfg.agent, cfg.seed)?;
    agent.load(&run_dir.join("checkpoint.safetensors"))?;
    let seeds = crate::evaluate::eval_seeds(cfg.seed, cfg.num_eval_episodes);
    let r = evaluate_agent(&agent, &model, cfg, &seeds)?;
    if cfg.save_video {
        for (k, s) in seeds.iter().enumerate().take(3) {
            let path = run_dir.join(format!("videos/reeval_{k}.mp4"));
            record_video(&agent, &model, &env_cfg, cfg.agent.stddev, *s, &path)?;
            println!("video: {}", path.display());
        }
    }
    Ok(r)
}
