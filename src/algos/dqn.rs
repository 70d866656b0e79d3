//! DQN on the CSCI699 Problem 3 gridworlds (`env=gridworld_apple|gridworld_mines`,
//! `reward=sparse|shaped`), read top to bottom: config, agent, loop.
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

use crate::envs::gridworlds::{GridEnv, GridEnvConfig, GridStep, RewardMode};
use crate::error::ConfigError;
use crate::harness::schedule::Every;
use crate::harness::{require, JobConfig};
use crate::logging::{check_interrupt, CsvLog, Mean, Progress, Row, RunDir};
use crate::nets::mlp::{Mlp, MlpConfig};
use crate::nets::{soft_update, Adam, AdamConfig, Grad};
use crate::seeding::derive;
use anyhow::{bail, Context, Result};
use candle_core::{Device, Tensor, D};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// `cfgs/dqn.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DqnConfig {
    pub job: String,
    pub seed: u64,
    pub env: GridEnvConfig,
    pub reward: RewardMode,
    pub gamma: f64,
    /// Env steps of training.
    pub num_train_steps: u64,
    /// Env steps before the first update.
    pub learning_starts: u64,
    pub train_every: u64,
    pub batch_size: usize,
    pub buffer_size: usize,
    pub lr: f64,
    pub hidden_dim: usize,
    pub double_dqn: bool,
    pub target_update_every: u64,
    pub target_tau: f64,
    pub epsilon_start: f64,
    pub epsilon_end: f64,
    pub epsilon_decay_steps: u64,
    /// Env steps between evaluations (and one at the end).
    pub eval_every: u64,
    pub num_eval_episodes: usize,
    /// Learner metrics are averaged and written every this many env steps.
    pub log_every: u64,
}

impl JobConfig for DqnConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        use crate::error::{at_least, within};
        self.env.validate()?;
        within("seed", self.seed as f64, "[0, inf)")?;
        within("gamma", self.gamma, "[0, 1]")?;
        within("lr", self.lr, "(0, inf)")?;
        for (k, v) in [("num_train_steps", self.num_train_steps), ("train_every", self.train_every)] {
            at_least(k, v as f64, 1)?;
        }
        for (k, v) in [("target_update_every", self.target_update_every), ("eval_every", self.eval_every)] {
            at_least(k, v as f64, 1)?;
        }
        at_least("log_every", self.log_every as f64, 1)?;
        at_least("learning_starts", self.learning_starts as f64, 0)?;
        at_least("epsilon_decay_steps", self.epsilon_decay_steps as f64, 0)?;
        at_least("batch_size", self.batch_size as f64, 1)?;
        at_least("buffer_size", self.buffer_size as f64, 1)?;
        require(self.buffer_size >= self.batch_size, "buffer_size", "must be ≥ batch_size")?;
        at_least("hidden_dim", self.hidden_dim as f64, 1)?;
        within("target_tau", self.target_tau, "(0, 1]")?;
        for (k, v) in [("epsilon_start", self.epsilon_start), ("epsilon_end", self.epsilon_end)] {
            within(k, v, "[0, 1]")?;
        }
        at_least("num_eval_episodes", self.num_eval_episodes as f64, 1)
    }
}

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
        let (obs_dim, num_actions) = cfg.env.dims();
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

crate::csv_row! {
    /// `train.csv`: one row per training episode.
    pub struct TrainRow {
        pub frame: u64,
        pub step: u64,
        pub episode: u64,
        pub episode_reward: f64,
        pub episode_length: usize,
        pub success: bool,
        /// Scenario B: steps onto a mine.
        pub mines_visited: Option<f64>,
        pub epsilon: f64,
        pub total_time: f64,
    }
}

crate::csv_row! {
    /// `eval.csv`: greedy episodes on the fixed evaluation layouts, means.
    pub struct EvalRow {
        pub frame: u64,
        pub step: u64,
        pub episode: u64,
        pub episode_reward: f64,
        pub episode_success: f64,
        pub episode_length: f64,
        /// Scenario B: mines visited, and those on the mine-blind shortest path.
        pub mines_visited: Option<f64>,
        pub baseline_mines: Option<f64>,
        /// The run's wall time so far, s (as `train.csv`'s `total_time`).
        pub total_time: f64,
        /// Seconds this evaluation took.
        pub eval_time: f64,
    }
}

crate::csv_row! {
    /// `learner.csv`: means since the last row.
    #[derive(Default)]
    pub struct LearnerRow {
        pub frame: u64,
        pub step: u64,
        pub loss: Mean,
        pub q_mean: Mean,
    }
}

/// Greedy episodes of `policy` on the `n` evaluation layouts of `seed`: the
/// `eval.csv` row for env step `step` (`episode` training episodes so far).
#[allow(clippy::too_many_arguments)]
pub fn evaluate_policy(
    env_cfg: &GridEnvConfig,
    reward: RewardMode,
    gamma: f64,
    seed: u64,
    n: usize,
    (step, episode, elapsed): (u64, u64, f64),
    mut policy: impl FnMut(&[f32]) -> Result<usize>,
) -> Result<EvalRow> {
    let t0 = std::time::Instant::now();
    let (mut ret, mut succ, mut len, mut mines, mut base) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..n {
        let e = eval_episode(env_cfg, reward, gamma, seed, k, &mut policy, &mut |_: &GridEnv| Ok(()))?;
        ret += e.reward;
        succ += f64::from(u8::from(e.success));
        len += e.length as f64;
        mines += e.mines;
        base += e.baseline_mines;
    }
    let nf = n as f64;
    let b = matches!(env_cfg, GridEnvConfig::GridworldMines(_));
    Ok(EvalRow {
        frame: step,
        step,
        episode,
        episode_reward: ret / nf,
        episode_success: succ / nf,
        episode_length: len / nf,
        mines_visited: b.then_some(mines / nf),
        baseline_mines: b.then_some(base / nf),
        total_time: elapsed + t0.elapsed().as_secs_f64(),
        eval_time: t0.elapsed().as_secs_f64(),
    })
}

/// One evaluation episode, on layout `k` of the evaluation stream.
pub struct EvalEpisode {
    pub reward: f64,
    pub success: bool,
    pub length: usize,
    pub mines: f64,
    pub baseline_mines: f64,
}

/// Evaluation episode `k` (its layout from `derive(seed, "eval", k)`) under `policy`.
pub fn eval_episode(
    env_cfg: &GridEnvConfig,
    reward: RewardMode,
    gamma: f64,
    seed: u64,
    k: usize,
    policy: &mut impl FnMut(&[f32]) -> Result<usize>,
    frame: &mut impl FnMut(&GridEnv) -> Result<()>,
) -> Result<EvalEpisode> {
    let mut env = GridEnv::new(env_cfg, reward, gamma, derive(seed, "eval", k as u64));
    let mut obs = env.reset();
    frame(&env)?;
    let mut e = EvalEpisode { reward: 0.0, success: false, length: 0, mines: 0.0, baseline_mines: 0.0 };
    if let GridEnv::Mines(m) = &env {
        e.baseline_mines = m.baseline_mines() as f64;
    }
    loop {
        let out = env.step(policy(&obs)?)?;
        frame(&env)?;
        e.reward += out.reward;
        e.mines += f64::from(u8::from(out.mine));
        obs = out.obs;
        if out.terminated || out.truncated {
            e.success = out.terminated;
            e.length = env.t();
            return Ok(e);
        }
    }
}

/// The checkpoint, written at every evaluation: the online Q-network.
pub const CHECKPOINT: &str = "checkpoint.safetensors";

/// `hammerlab eval` of a dqn run: its checkpoint's greedy policy on the
/// `num_eval_episodes` evaluation layouts, ties broken on the stream of the
/// run's last evaluation (so a finished run's re-evaluation repeats it).
pub fn eval_checkpoint(cfg: &DqnConfig, dir: &std::path::Path) -> Result<crate::harness::evaluate::EvalResult> {
    let policy = checkpoint_policy(cfg, dir)?;
    eval_episodes(&cfg.env, cfg.reward, cfg.gamma, cfg.seed, cfg.num_eval_episodes, policy)
}

/// The checkpoint's greedy policy, ties on the stream of the run's last evaluation.
fn checkpoint_policy(cfg: &DqnConfig, dir: &std::path::Path) -> Result<impl FnMut(&[f32]) -> Result<usize>> {
    let mut agent = Agent::new(cfg)?;
    agent.load(&dir.join(CHECKPOINT))?;
    let mut ties = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "eval_ties", cfg.num_train_steps));
    Ok(move |o: &[f32]| agent.greedy(o, &mut ties))
}

/// Evaluation episodes 0..n under `policy`, one [`EpisodeStats`] each, every
/// state passed to `frame` (the reset's and one per step).
///
/// [`EpisodeStats`]: crate::harness::evaluate::EpisodeStats
fn episodes(
    env_cfg: &GridEnvConfig,
    reward: RewardMode,
    gamma: f64,
    seed: u64,
    n: usize,
    mut policy: impl FnMut(&[f32]) -> Result<usize>,
    frame: &mut impl FnMut(&GridEnv) -> Result<()>,
) -> Result<Vec<crate::harness::evaluate::EpisodeStats>> {
    (0..n)
        .map(|k| {
            let e = eval_episode(env_cfg, reward, gamma, seed, k, &mut policy, frame)?;
            Ok(crate::harness::evaluate::EpisodeStats { reward: e.reward, success: e.success, length: e.length })
        })
        .collect()
}

/// Evaluation episodes 0..n under `policy` (`hammerlab eval` of the gridworld jobs).
pub fn eval_episodes(
    env_cfg: &GridEnvConfig,
    reward: RewardMode,
    gamma: f64,
    seed: u64,
    n: usize,
    policy: impl FnMut(&[f32]) -> Result<usize>,
) -> Result<crate::harness::evaluate::EvalResult> {
    let stats = episodes(env_cfg, reward, gamma, seed, n, policy, &mut |_: &GridEnv| Ok(()))?;
    Ok(crate::harness::evaluate::EvalResult::of(stats))
}

/// The same episodes filmed one after another into one MP4 at `out`
/// (`hammerlab render` of the gridworld jobs), [`crate::envs::picture::FPS`] frames a second.
pub fn film_episodes(
    env_cfg: &GridEnvConfig,
    reward: RewardMode,
    gamma: f64,
    seed: u64,
    n: usize,
    policy: impl FnMut(&[f32]) -> Result<usize>,
    out: &std::path::Path,
) -> Result<Vec<crate::harness::evaluate::EpisodeStats>> {
    let (_, w, h) = GridEnv::new(env_cfg, reward, gamma, 0).render_rgb();
    let mut video = crate::sim::video::VideoWriter::new(out, w, h, crate::envs::picture::FPS)?;
    let stats = episodes(env_cfg, reward, gamma, seed, n, policy, &mut |env: &GridEnv| video.push(&env.render_rgb().0))?;
    video.finish()?;
    Ok(stats)
}

/// `hammerlab render --policy RUN_DIR` of a dqn run: the checkpoint's greedy
/// policy on the first evaluation layouts, ties as `hammerlab eval`'s.
pub fn render_checkpoint(
    cfg: &DqnConfig,
    dir: &std::path::Path,
    film: &crate::harness::evaluate::Filming,
) -> Result<Vec<crate::harness::evaluate::EpisodeStats>> {
    film.own_view("dqn", "a picture of the grid")?;
    let policy = checkpoint_policy(cfg, dir)?;
    film_episodes(&cfg.env, cfg.reward, cfg.gamma, cfg.seed, film.episodes, policy, &film.out)
}

/// A greedy episode on evaluation layout 0, as text frames.
pub fn greedy_episode_text(agent: &Agent, cfg: &DqnConfig) -> Result<String> {
    let mut env = GridEnv::new(&cfg.env, cfg.reward, cfg.gamma, derive(cfg.seed, "eval", 0));
    let mut ties = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "greedy_episode_ties", 0));
    let mut obs = env.reset();
    let mut out = format!("step 0\n{}", env.render_text());
    let names: &[&str] = match cfg.env {
        GridEnvConfig::GridworldApple(_) => &["left", "right", "down", "up", "use"],
        GridEnvConfig::GridworldMines(_) => &["left", "right", "down", "up"],
    };
    loop {
        let a = agent.greedy(&obs, &mut ties)?;
        let s = env.step(a)?;
        let end = if s.terminated {
            " (done)"
        } else if s.truncated {
            " (time limit)"
        } else {
            ""
        };
        let mine = if s.mine { ", on a mine" } else { "" };
        out.push_str(&format!(
            "step {}: {}, reward {:.3}{mine}{end}\n{}",
            env.t(),
            names[a],
            s.reward,
            env.render_text()
        ));
        obs = s.obs;
        if s.terminated || s.truncated {
            return Ok(out);
        }
    }
}

/// The `dqn` job.
pub fn run(cfg: &DqnConfig, run: &mut RunDir) -> Result<()> {
    let start = Instant::now();
    let mut agent = Agent::new(cfg)?;
    let (obs_dim, _) = cfg.env.dims();
    let mut replay = Replay::new(obs_dim, cfg.buffer_size, derive(cfg.seed, "replay", 0));
    let mut env = GridEnv::new(&cfg.env, cfg.reward, cfg.gamma, derive(cfg.seed, "train_env", 0));
    let mut train = CsvLog::create(run.file("train.csv"), TrainRow::COLUMNS)?;
    let mut eval = CsvLog::create(run.file("eval.csv"), EvalRow::COLUMNS)?;
    let mut learner = CsvLog::create(run.file("learner.csv"), LearnerRow::COLUMNS)?;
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
            let at = (step, episode, start.elapsed().as_secs_f64());
            let (n, seed) = (cfg.num_eval_episodes, cfg.seed);
            // Its own stream (per evaluation, as the tabular job's): training never sees it.
            let mut ties = ChaCha8Rng::seed_from_u64(derive(seed, "eval_ties", step));
            let row = evaluate_policy(&cfg.env, cfg.reward, cfg.gamma, seed, n, at, |o| agent.greedy(o, &mut ties))?;
            eval.write(&row)?;
            agent.save(&run.file(CHECKPOINT))?;
            let (s, r, l) = (row.episode_success, row.episode_reward, row.episode_length);
            run.note(&format!("eval step {step}: success {s:.3} return {r:.3} length {l:.1}"))?;
            bar.message(format!("eval success {s:.2}"));
            last_success = s;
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

/// `hammerlab trace` for the gridworlds: one CSV row per action (an integer)
/// on stdout, the grid after each step on stderr.
pub fn trace(cfg: &DqnConfig, actions: &[(usize, Vec<f64>)]) -> Result<()> {
    use crate::logging::out_line;
    let mut env = GridEnv::new(&cfg.env, cfg.reward, cfg.gamma, cfg.seed);
    env.reset();
    let (_, num_actions) = cfg.env.dims();
    // stdout is the CSV alone; the grid after each step goes to stderr.
    let picture = |text: String| {
        use std::io::Write;
        let _ = std::io::stderr().lock().write_all(text.as_bytes());
    };
    out_line("step,reward,terminated,truncated,mine")?;
    picture(format!("step 0\n{}", env.render_text()));
    for (line, a) in actions {
        let action = match a.as_slice() {
            [v] if v.fract() == 0.0 && *v >= 0.0 && (*v as usize) < num_actions => *v as usize,
            _ => {
                let msg = format!("actions line {line}: {a:?} is not an action of this gridworld (0..{num_actions})");
                return Err(ConfigError::new(msg).into());
            }
        };
        let s = env.step(action)?;
        out_line(&format!(
            "{},{:?},{},{},{}",
            env.t(),
            s.reward,
            u8::from(s.terminated),
            u8::from(s.truncated),
            u8::from(s.mine)
        ))?;
        picture(format!("step {}\n{}", env.t(), env.render_text()));
        if s.terminated || s.truncated {
            break;
        }
    }
    Ok(())
}
