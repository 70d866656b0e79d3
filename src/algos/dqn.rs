//! DQN on the CSCI699 Problem 3 gridworlds (`env=gridworld_apple|gridworld_mines`,
//! `reward=sparse|shaped`), read top to bottom: agent, replay, loop (the config
//! is `dqn/config.rs`; CSV rows and the greedy evaluation `dqn/io.rs`).
//!
//! - Input: the env's one-hot planes, flattened; an MLP (two hidden ReLU
//!   layers) gives Q(s, ·) for every action.
//! - Replay of the last `buffer_size` transitions, uniform minibatches; one
//!   update every `train_every` env steps after `learning_starts`.
//! - Target y = r + γ·(1 − terminated)·Q̄(s′, a*), a* = argmax_a Q(s′, a) with
//!   `double_dqn` (Double DQN), else argmax_a Q̄(s′, a); a time-limit
//!   truncation bootstraps. Huber loss (δ = 1) on Q(s, a) − y; Adam.
//! - Target network: every `target_update_every` steps θ̄ ← τθ + (1 − τ)θ̄
//!   (`target_tau` 1: a hard copy).
//! - ε-greedy, ε linear from `epsilon_start` to `epsilon_end` over
//!   `epsilon_decay_steps`, then flat; evaluation is greedy on a fixed set of
//!   seeded layouts (never the training stream's), its tie-breaks drawn from a
//!   stream of its own, so when and how often it runs leaves training as it is.

mod config;
mod io;

pub use config::DqnConfig;
pub use io::{
    eval_checkpoint, eval_episode, eval_episodes, evaluate_policy, film_episodes, greedy_episode_text,
    render_checkpoint, trace, EvalEpisode, EvalRow, LearnerRow, TrainRow, CHECKPOINT,
};

use crate::envs::gridworlds::{GridEnv, GridEnvConfig, GridStep};
use crate::harness::schedule::Every;
use crate::logging::{check_interrupt, Progress, Row, RunDir};
use crate::nets::mlp::{Mlp, MlpConfig};
use crate::nets::{soft_update, Adam, AdamConfig, Grad};
use crate::seeding::derive;
use anyhow::{bail, Context, Result};
use candle_core::{Device, Tensor, D};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// ε at env step `t` (0-based): `epsilon_start` at 0, `epsilon_end` from
/// `epsilon_decay_steps` on.
pub fn epsilon(cfg: &DqnConfig, t: u64) -> f64 {
    let mix = if cfg.epsilon_decay_steps == 0 { 1.0 } else { (t as f64 / cfg.epsilon_decay_steps as f64).min(1.0) };
    cfg.epsilon_start + (cfg.epsilon_end - cfg.epsilon_start) * mix
}

/// Huber loss (δ = 1) of `x`, elementwise: ½x² for |x| ≤ 1, |x| − ½ beyond.
pub fn huber(x: &Tensor) -> candle_core::Result<Tensor> {
    let a = x.abs()?;
    let small = a.clamp(0.0, 1.0)?;
    (small.sqr()? * 0.5)? + (a - small)?
}

/// A minibatch of transitions.
pub struct DqnBatch {
    pub obs: Tensor,
    /// `[B, 1]` u32
    pub act: Tensor,
    pub rew: Tensor,
    pub next_obs: Tensor,
    /// 1 where the episode terminated (no bootstrap), `[B, 1]`.
    pub terminal: Tensor,
}

/// Q-network, target network and the optimiser.
pub struct Agent {
    pub q: Mlp,
    pub target: Mlp,
    opt: Adam,
    num_actions: usize,
    obs_dim: usize,
    gamma: f64,
    double: bool,
    tau: f64,
    target_every: u64,
    rng: ChaCha8Rng,
    device: Device,
}

/// A greedy action of `q`, ties broken by `rng` (drawn from only when there is a tie).
pub fn argmax_ties(q: &[f32], rng: &mut ChaCha8Rng) -> usize {
    let best = q.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let ties: Vec<usize> = (0..q.len()).filter(|&a| q[a] == best).collect();
    match ties.len() {
        1 => ties[0],
        n => ties[rng.gen_range(0..n)],
    }
}

impl Agent {
    pub fn new(cfg: &DqnConfig) -> Result<Self> {
        let device = Device::Cpu;
        let spaces = cfg.env.spaces();
        let (obs_dim, num_actions) = (spaces.obs_dim, spaces.action.dim());
        let mut init = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "init", 0));
        let net =
            MlpConfig { in_dim: obs_dim, hidden: vec![cfg.hidden_dim; 2], out_dim: num_actions, layer_norm: false };
        let q = Mlp::new(&net, &device, &mut init)?;
        let target = q.deep_clone()?;
        let opt = Adam::new(q.vars(), AdamConfig::new(cfg.lr));
        let rng = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "agent", 0));
        let (gamma, double, tau, target_every) = (cfg.gamma, cfg.double_dqn, cfg.target_tau, cfg.target_update_every);
        Ok(Agent { q, target, opt, num_actions, obs_dim, gamma, double, tau, target_every, rng, device })
    }

    /// Q(s, ·) of one observation.
    pub fn q_values(&self, obs: &[f32]) -> Result<Vec<f32>> {
        let o = Tensor::from_slice(obs, (1, self.obs_dim), &self.device)?;
        Ok(self.q.forward(&o, Grad::Frozen)?.flatten_all()?.to_vec1::<f32>()?)
    }

    /// The training policy: ε-greedy on the agent's own stream.
    pub fn act(&mut self, obs: &[f32], eps: f64) -> Result<usize> {
        if eps > 0.0 && self.rng.gen::<f64>() < eps {
            return Ok(self.rng.gen_range(0..self.num_actions));
        }
        Ok(argmax_ties(&self.q_values(obs)?, &mut self.rng))
    }

    /// A greedy action, ties broken by `rng` (evaluation's: never the training stream).
    pub fn greedy(&self, obs: &[f32], rng: &mut ChaCha8Rng) -> Result<usize> {
        Ok(argmax_ties(&self.q_values(obs)?, rng))
    }

    /// y = r + γ·(1 − terminal)·Q̄(s′, a*), `[B, 1]`, no gradient.
    pub fn td_target(&self, b: &DqnBatch) -> Result<Tensor> {
        let next_target = self.target.forward(&b.next_obs, Grad::Frozen)?;
        let next = if self.double {
            let a_star = self.q.forward(&b.next_obs, Grad::Frozen)?.argmax_keepdim(D::Minus1)?;
            next_target.gather(&a_star, D::Minus1)?
        } else {
            next_target.max_keepdim(D::Minus1)?
        };
        let keep = b.terminal.affine(-1.0, 1.0)?;
        Ok((&b.rew + ((next * keep)? * self.gamma)?)?.detach())
    }

    /// One gradient step; (loss, mean Q(s, a)).
    pub fn update(&mut self, b: &DqnBatch) -> Result<(f64, f64)> {
        let y = self.td_target(b)?;
        let q_sa = self.q.forward(&b.obs, Grad::Track)?.gather(&b.act, D::Minus1)?;
        let loss = huber(&(&q_sa - &y)?)?.mean_all()?;
        let v = loss.to_scalar::<f32>()? as f64;
        if !v.is_finite() {
            bail!("dqn loss is {v}: training diverged (NaN/inf in a loss)");
        }
        self.opt.step(&loss.backward()?)?;
        Ok((v, q_sa.mean_all()?.to_scalar::<f32>()? as f64))
    }

    /// Write the online Q-network (tensors `q/…`, each layer's `weight` and `bias`).
    pub fn save(&self, path: &std::path::Path) -> Result<()> {
        crate::nets::save_checkpoint(path, &[("q", &self.q)])
            .with_context(|| format!("cannot write checkpoint {}", path.display()))
    }

    /// Load what [`Agent::save`] wrote; the target network becomes a copy.
    pub fn load(&mut self, path: &std::path::Path) -> Result<()> {
        crate::nets::load_checkpoint(path, &[("q", &self.q)])
            .with_context(|| format!("cannot load checkpoint {}", path.display()))?;
        self.update_target(1.0)
    }

    /// θ̄ ← τθ + (1 − τ)θ̄.
    pub fn update_target(&self, tau: f64) -> Result<()> {
        soft_update(&self.q.vars(), &self.target.vars(), tau)?;
        Ok(())
    }

    /// After `steps_done` env steps: the `target_tau` update when they are a
    /// multiple of `target_update_every`; whether it ran.
    pub fn sync_target(&self, steps_done: u64) -> Result<bool> {
        let due = steps_done % self.target_every == 0;
        if due {
            self.update_target(self.tau)?;
        }
        Ok(due)
    }
}

/// The replay buffer: the newest `capacity` transitions.
pub struct Replay {
    obs_dim: usize,
    capacity: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    act: Vec<u32>,
    rew: Vec<f32>,
    terminal: Vec<f32>,
    next: usize,
    len: usize,
    rng: ChaCha8Rng,
}

impl Replay {
    pub fn new(obs_dim: usize, capacity: usize, seed: u64) -> Self {
        let z = |k: usize| Vec::with_capacity(k.min(1 << 16));
        Replay {
            obs_dim,
            capacity,
            obs: z(capacity * obs_dim),
            next_obs: z(capacity * obs_dim),
            act: Vec::with_capacity(capacity.min(1 << 16)),
            rew: z(capacity),
            terminal: z(capacity),
            next: 0,
            len: 0,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The transition of `act` from `obs`: terminal only where the task ended
    /// (`terminated`); a time-limit truncation bootstraps.
    pub fn push_step(&mut self, obs: &[f32], act: usize, out: &GridStep) {
        self.push(obs, act, out.reward, &out.obs, out.terminated);
    }

    fn push(&mut self, obs: &[f32], act: usize, rew: f64, next_obs: &[f32], terminal: bool) {
        let d = self.obs_dim;
        if self.len < self.capacity {
            self.obs.extend_from_slice(obs);
            self.next_obs.extend_from_slice(next_obs);
            self.act.push(act as u32);
            self.rew.push(rew as f32);
            self.terminal.push(f32::from(u8::from(terminal)));
            self.len += 1;
        } else {
            let i = self.next;
            self.obs[i * d..(i + 1) * d].copy_from_slice(obs);
            self.next_obs[i * d..(i + 1) * d].copy_from_slice(next_obs);
            (self.act[i], self.rew[i], self.terminal[i]) = (act as u32, rew as f32, f32::from(u8::from(terminal)));
        }
        self.next = (self.next + 1) % self.capacity;
    }

    /// `n` transitions drawn uniformly, with replacement.
    pub fn sample(&mut self, n: usize, device: &Device) -> Result<DqnBatch> {
        let d = self.obs_dim;
        let idx: Vec<usize> = (0..n).map(|_| self.rng.gen_range(0..self.len)).collect();
        let rows = |src: &[f32]| idx.iter().flat_map(|&i| src[i * d..(i + 1) * d].iter().copied()).collect::<Vec<_>>();
        let col = |src: &[f32]| idx.iter().map(|&i| src[i]).collect::<Vec<_>>();
        Ok(DqnBatch {
            obs: Tensor::from_vec(rows(&self.obs), (n, d), device)?,
            act: Tensor::from_vec(idx.iter().map(|&i| self.act[i]).collect::<Vec<_>>(), (n, 1), device)?,
            rew: Tensor::from_vec(col(&self.rew), (n, 1), device)?,
            next_obs: Tensor::from_vec(rows(&self.next_obs), (n, d), device)?,
            terminal: Tensor::from_vec(col(&self.terminal), (n, 1), device)?,
        })
    }
}

/// The `dqn` job.
pub fn run(cfg: &DqnConfig, run: &mut RunDir) -> Result<()> {
    let start = Instant::now();
    let mut agent = Agent::new(cfg)?;
    let (obs_dim, _) = cfg.env.dims();
    let mut replay = Replay::new(obs_dim, cfg.buffer_size, derive(cfg.seed, "replay", 0));
    let mut env = GridEnv::new(&cfg.env, cfg.reward, cfg.gamma, derive(cfg.seed, "train_env", 0));
    let mut train = run.csv("train.csv", TrainRow::COLUMNS)?;
    let mut eval = run.csv("eval.csv", EvalRow::COLUMNS)?;
    let mut learner = run.csv("learner.csv", LearnerRow::COLUMNS)?;
    let scenario = match cfg.env {
        GridEnvConfig::GridworldApple(ref c) => format!("gridworld_apple {0}×{0}", c.size),
        GridEnvConfig::GridworldMines(ref c) => format!("gridworld_mines {0}×{0}", c.size),
    };
    let reward = format!("{:?}", cfg.reward).to_lowercase();
    run.say(&format!("dqn: {scenario}, {reward} reward, {} env steps", cfg.num_train_steps))?;
    let (eval_every, log_every) = (Every::new(cfg.eval_every), Every::new(cfg.log_every));
    let mut bar = Progress::new("dqn", cfg.num_train_steps, "steps");
    let mut obs = env.reset();
    let (mut episode, mut ep_ret, mut ep_mines, mut means) = (0u64, 0.0, 0.0, LearnerRow::default());
    let mut last_success = f64::NAN;
    for step in 0..=cfg.num_train_steps {
        check_interrupt()?;
        if eval_every.at(step) || step == cfg.num_train_steps {
            last_success =
                io::evaluate_and_save(&agent, cfg, run, &mut eval, (step, episode, start.elapsed().as_secs_f64()))?;
            bar.message(format!("eval success {last_success:.2}"));
        }
        if step == cfg.num_train_steps {
            break;
        }
        let eps = epsilon(cfg, step);
        let a = agent.act(&obs, eps)?;
        let out = env.step(a)?;
        replay.push_step(&obs, a, &out);
        ep_ret += out.reward;
        ep_mines += f64::from(u8::from(out.mine));
        obs = out.obs;
        if out.terminated || out.truncated {
            episode += 1;
            let mines = matches!(cfg.env, GridEnvConfig::GridworldMines(_)).then_some(ep_mines);
            let row = TrainRow {
                frame: step + 1,
                step: step + 1,
                episode,
                episode_reward: ep_ret,
                episode_length: env.t(),
                success: out.terminated,
                mines_visited: mines,
                epsilon: eps,
                total_time: start.elapsed().as_secs_f64(),
            };
            train.write(&row)?;
            (ep_ret, ep_mines) = (0.0, 0.0);
            obs = env.reset();
        }
        if step >= cfg.learning_starts && step % cfg.train_every == 0 {
            let (loss, q) = agent.update(&replay.sample(cfg.batch_size, &agent.device)?)?;
            means.loss.add(loss);
            means.q_mean.add(q);
        }
        agent.sync_target(step + 1)?;
        if log_every.crossed(step, step + 1) {
            let m = std::mem::take(&mut means);
            learner.write(&LearnerRow { frame: step + 1, step: step + 1, ..m })?;
        }
        if step % 256 == 0 {
            bar.set(step);
        }
    }
    bar.finish();
    let text = greedy_episode_text(&agent, cfg)?;
    std::fs::write(run.file("greedy_episode.txt"), &text)?;
    run.say(&format!(
        "dqn done: {} env steps in {:.1} s, final eval success {last_success:.2}; a greedy episode: {}",
        cfg.num_train_steps,
        start.elapsed().as_secs_f64(),
        run.file("greedy_episode.txt").display()
    ))
}
