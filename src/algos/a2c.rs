//! A2C on cart-pole with the CSCI699 notebook's algorithm and settings
//! (USC CSCI699 HW2 Problem 2, its notebook `p2_a2c.ipynb`), read top to
//! bottom: config, agent, loop.
//!
//! - CartPole-v0 (200 steps); the last reward of an episode that ends before
//!   step 200 is replaced by `failure_reward` (−10), so a failure after L
//!   steps scores L − 11. An episode that lasts 200 steps is a success and
//!   keeps its rewards, even when the pole falls on that 200th step (Gymnasium
//!   reports both `terminated` and `truncated` then).
//! - A buffer of the last `buffer_size` (s, a, r, s′) rows; once it holds
//!   `batch_size` rows, every env step draws one batch of that many rows
//!   without replacement and takes one critic step, then one actor step.
//! - δ = r + γ·V(s′) − V(s), computed once per batch before either step;
//!   critic loss mean(δ²); actor loss −mean(log π(a|s)·sg(δ)).
//! - Actor 4 → 128 ReLU → 2, softmax composed from primitive ops with the
//!   probabilities clipped to [1e-14, 1]; critic 4 → 128 ReLU → 1. Two Adams.
//!
//! The notebook's rows carry no done flag, so the target bootstraps through a
//! failure; `a2c.mask_terminal=true` masks it there (not the notebook's).
//! Networks start as PyTorch's `nn.Linear` does (`a2c.init=torch`, the
//! notebook's); `a2c.init=orthogonal` is hammerlab's init elsewhere.

use crate::envs::cartpole::{CartPole, CartPoleConfig};
use crate::error::ConfigError;
use crate::harness::{require, JobConfig};
use crate::logging::{check_interrupt, CsvLog, Mean, Progress, Row, RunDir};
use crate::nets::mlp::{Mlp, MlpConfig};
use crate::nets::{Adam, AdamConfig, Grad};
use crate::seeding::derive;
use anyhow::{bail, Context, Result};
use candle_core::{Device, Tensor, D};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// How the networks start.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Init {
    /// PyTorch's `nn.Linear` default (the notebook's): weights and biases
    /// U(−1/√fan_in, 1/√fan_in).
    Torch,
    /// hammerlab's other networks: orthogonal weights, zero biases.
    Orthogonal,
}

/// `a2c.*`: changes to the notebook's algorithm, each off by default.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct A2cSwitches {
    /// Mask the bootstrap V(s′) at terminations (the notebook bootstraps through them).
    pub mask_terminal: bool,
    pub init: Init,
}

/// `cfgs/a2c.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct A2cConfig {
    pub job: String,
    pub seed: u64,
    pub env: CartPoleConfig,
    pub a2c: A2cSwitches,
    /// Training episodes.
    pub episodes: usize,
    pub gamma: f64,
    /// Replaces the last reward of an episode that fails before the time limit.
    pub failure_reward: f64,
    /// Rows kept (the newest).
    pub buffer_size: usize,
    /// Rows per update; updates start once the buffer holds this many.
    pub batch_size: usize,
    pub hidden_dim: usize,
    pub actor_lr: f64,
    pub critic_lr: f64,
    /// Test episodes after training, each with the greedy and the sampled policy.
    pub test_episodes: usize,
    /// Render the first greedy test episode to `videos/test_greedy.mp4`.
    pub save_video: bool,
}

impl JobConfig for A2cConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        use crate::error::{at_least, within};
        self.env.validate()?;
        within("seed", self.seed as f64, "[0, inf)")?;
        at_least("episodes", self.episodes as f64, 1)?;
        at_least("test_episodes", self.test_episodes as f64, 0)?;
        within("gamma", self.gamma, "[0, 1]")?;
        within("failure_reward", self.failure_reward, "(-inf, inf)")?;
        at_least("batch_size", self.batch_size as f64, 1)?;
        at_least("buffer_size", self.buffer_size as f64, 1)?;
        require(self.buffer_size >= self.batch_size, "buffer_size", "must be ≥ batch_size")?;
        at_least("hidden_dim", self.hidden_dim as f64, 1)?;
        for (key, lr) in [("actor_lr", self.actor_lr), ("critic_lr", self.critic_lr)] {
            within(key, lr, "(0, inf)")?;
        }
        Ok(())
    }
}

/// One stored transition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    pub obs: [f32; 4],
    pub action: usize,
    /// The env's reward, or `failure_reward` on the last step of a failure.
    pub reward: f32,
    pub next_obs: [f32; 4],
    /// The pole fell or the cart left on this step (`a2c.mask_terminal`
    /// drops V(s′) here).
    pub terminated: bool,
}

/// Actor, critic and their optimisers.
pub struct Agent {
    pub actor: Mlp,
    pub critic: Mlp,
    actor_opt: Adam,
    critic_opt: Adam,
    rng: ChaCha8Rng,
    device: Device,
}

/// What one update measured.
#[derive(Debug, Clone, Copy)]
pub struct UpdateMetrics {
    pub actor_loss: f64,
    pub critic_loss: f64,
    pub td_error: f64,
}

/// Softmax over the last dimension from primitive ops (candle's fused one
/// has no backward), clipped to [1e-14, 1].
pub fn softmax(logits: &Tensor) -> candle_core::Result<Tensor> {
    let shifted = logits.broadcast_sub(&logits.max_keepdim(D::Minus1)?.detach())?;
    let e = shifted.exp()?;
    e.broadcast_div(&e.sum_keepdim(D::Minus1)?)?.clamp(1e-14, 1.0)
}

/// Overwrite `m`'s parameters with PyTorch's `nn.Linear` default init:
/// U(−1/√fan_in, 1/√fan_in) for each layer's weight and bias.
fn torch_init(m: &Mlp, rng: &mut ChaCha8Rng) -> Result<()> {
    for layer in m.layers() {
        let fan_in = layer.weight.dims()[0];
        let bound = 1.0 / (fan_in as f32).sqrt();
        for v in [&layer.weight, &layer.bias] {
            let values: Vec<f32> = (0..v.elem_count()).map(|_| rng.gen_range(-bound..bound)).collect();
            v.set(&Tensor::from_vec(values, v.dims(), v.device())?)?;
        }
    }
    Ok(())
}

impl Agent {
    pub fn new(cfg: &A2cConfig) -> Result<Self> {
        let device = Device::Cpu;
        let mut init = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "init", 0));
        let spaces = crate::envs::cartpole::CartPoleConfig::spaces();
        let net =
            |out_dim| MlpConfig { in_dim: spaces.obs_dim, hidden: vec![cfg.hidden_dim], out_dim, layer_norm: false };
        let actor = Mlp::new(&net(spaces.action.dim()), &device, &mut init)?;
        let critic = Mlp::new(&net(1), &device, &mut init)?;
        if cfg.a2c.init == Init::Torch {
            for m in [&actor, &critic] {
                torch_init(m, &mut init)?;
            }
        }
        let actor_opt = Adam::new(actor.vars(), AdamConfig::new(cfg.actor_lr));
        let critic_opt = Adam::new(critic.vars(), AdamConfig::new(cfg.critic_lr));
        let rng = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "agent", 0));
        Ok(Agent { actor, critic, actor_opt, critic_opt, rng, device })
    }

    /// π(·|s) for one observation.
    pub fn probs(&self, obs: &[f32; 4]) -> Result<[f32; 2]> {
        let o = Tensor::from_slice(obs, (1, 4), &self.device)?;
        let p = softmax(&self.actor.forward(&o, Grad::Frozen)?)?.flatten_all()?.to_vec1::<f32>()?;
        Ok([p[0], p[1]])
    }

    /// A sampled action, or the most probable one (`greedy`).
    pub fn act(&mut self, obs: &[f32; 4], greedy: bool) -> Result<usize> {
        let p = self.probs(obs)?;
        Ok(if greedy { usize::from(p[1] > p[0]) } else { usize::from(self.rng.gen::<f32>() * (p[0] + p[1]) >= p[0]) })
    }

    /// One critic step, then one actor step, with the same δ (computed once,
    /// from the critic before its step).
    pub fn update(&mut self, rows: &[Transition], gamma: f64, mask_terminal: bool) -> Result<UpdateMetrics> {
        let n = rows.len();
        let obs = Tensor::from_vec(rows.iter().flat_map(|r| r.obs).collect::<Vec<_>>(), (n, 4), &self.device)?;
        let next = Tensor::from_vec(rows.iter().flat_map(|r| r.next_obs).collect::<Vec<_>>(), (n, 4), &self.device)?;
        let rew = Tensor::from_vec(rows.iter().map(|r| r.reward).collect::<Vec<_>>(), (n, 1), &self.device)?;
        let keep: Vec<f32> = rows.iter().map(|r| if mask_terminal && r.terminated { 0.0 } else { 1.0 }).collect();
        let keep = Tensor::from_vec(keep, (n, 1), &self.device)?;
        let v_next = self.critic.forward(&next, Grad::Frozen)?;
        let target = (rew + ((v_next * keep)? * gamma)?)?.detach();
        let delta = (target - self.critic.forward(&obs, Grad::Track)?)?;
        let critic_loss = delta.sqr()?.mean_all()?;
        let td = delta.detach();
        self.critic_opt.step(&critic_loss.backward()?)?;
        let actions: Vec<u32> = rows.iter().map(|r| r.action as u32).collect();
        let idx = Tensor::from_vec(actions, (n, 1), &self.device)?;
        let logp = softmax(&self.actor.forward(&obs, Grad::Track)?)?.log()?.gather(&idx, D::Minus1)?;
        let actor_loss = (logp * &td)?.mean_all()?.neg()?;
        self.actor_opt.step(&actor_loss.backward()?)?;
        let scalar = |t: &Tensor, name: &str| -> Result<f64> {
            let v = t.to_scalar::<f32>()? as f64;
            if !v.is_finite() {
                bail!("{name} is {v}: training diverged (NaN/inf in a loss)");
            }
            Ok(v)
        };
        Ok(UpdateMetrics {
            actor_loss: scalar(&actor_loss, "actor_loss")?,
            critic_loss: scalar(&critic_loss, "critic_loss")?,
            td_error: scalar(&td.mean_all()?, "td_error")?,
        })
    }
}

crate::csv_row! {
    /// `train.csv`: one row per training episode.
    pub struct TrainRow {
        pub frame: u64,
        pub step: u64,
        pub episode: usize,
        /// Σ rewards, the failure reward included (L − 11 for a failure at L).
        pub episode_reward: f64,
        pub episode_length: usize,
        /// The episode ended before `env.max_steps` (the pole fell or the
        /// cart left); a fall on the last allowed step is not a failure.
        pub failed: bool,
        /// Means over the episode's updates (empty before the buffer fills).
        pub actor_loss: Mean,
        pub critic_loss: Mean,
        pub td_error: Mean,
        pub total_time: f64,
    }
}

crate::csv_row! {
    /// `eval.csv`: the test episodes after training.
    pub struct EvalRow {
        pub frame: u64,
        pub step: u64,
        /// `greedy` (most probable action) or `sampled`.
        pub policy: String,
        pub episode: usize,
        /// Steps survived (env reward, no failure penalty).
        pub episode_reward: f64,
        pub episode_length: usize,
        pub episode_success: bool,
    }
}

/// The checkpoint `checkpoint.safetensors`: tensors `actor/…` and `critic/…`
/// (each layer's `weight` and `bias`), written after training.
pub const CHECKPOINT: &str = "checkpoint.safetensors";

impl Agent {
    /// Write the actor and the critic.
    pub fn save(&self, path: &std::path::Path) -> Result<()> {
        crate::nets::save_checkpoint(path, &[("actor", &self.actor), ("critic", &self.critic)])
            .with_context(|| format!("cannot write checkpoint {}", path.display()))
    }

    /// Load what [`Agent::save`] wrote into an agent of the same config.
    pub fn load(&mut self, path: &std::path::Path) -> Result<()> {
        crate::nets::load_checkpoint(path, &[("actor", &self.actor), ("critic", &self.critic)])
            .with_context(|| format!("cannot load checkpoint {}", path.display()))
    }
}

/// `hammerlab eval` of an a2c run: its checkpoint's greedy policy for
/// `test_episodes` episodes on the test env stream (the same episodes as the
/// run's own greedy tests).
pub fn eval_checkpoint(cfg: &A2cConfig, dir: &std::path::Path) -> Result<crate::harness::evaluate::EvalResult> {
    let episodes = checkpoint_episodes(cfg, dir, cfg.test_episodes, |_| Ok(()))?;
    Ok(crate::harness::evaluate::EvalResult::of(episodes))
}

/// `hammerlab render --policy RUN_DIR` of an a2c run: the checkpoint's greedy
/// policy on the first of the run's test episodes, in one MP4 (600×400, 50
/// frames per second: the env's 0.02 s step in real time).
pub fn render_checkpoint(
    cfg: &A2cConfig,
    dir: &std::path::Path,
    film: &crate::harness::evaluate::Filming,
) -> Result<Vec<crate::harness::evaluate::EpisodeStats>> {
    film.own_view("a2c", "the cart-pole's own drawing")?;
    let mut video = crate::sim::video::VideoWriter::new(&film.out, 600, 400, 50)?;
    let episodes = checkpoint_episodes(cfg, dir, film.episodes, |e| video.push(&e.render(600, 400)))?;
    video.finish()?;
    Ok(episodes)
}

/// The checkpoint's greedy policy on test episodes 0..n of the test env
/// stream, every state passed to `frame`.
fn checkpoint_episodes(
    cfg: &A2cConfig,
    dir: &std::path::Path,
    n: usize,
    mut frame: impl FnMut(&CartPole) -> Result<()>,
) -> Result<Vec<crate::harness::evaluate::EpisodeStats>> {
    let mut agent = Agent::new(cfg)?;
    agent.load(&dir.join(CHECKPOINT))?;
    let mut env = CartPole::new(&cfg.env, derive(cfg.seed, "test_env", 0));
    (0..n)
        .map(|_| {
            let (len, full) = test_episode(&mut agent, &mut env, true, &mut frame)?;
            Ok(crate::harness::evaluate::EpisodeStats { reward: len as f64, success: full, length: len })
        })
        .collect()
}

/// One test episode: (steps survived, lasted `max_steps`).
fn test_episode(
    agent: &mut Agent,
    env: &mut CartPole,
    greedy: bool,
    mut frame: impl FnMut(&CartPole) -> Result<()>,
) -> Result<(usize, bool)> {
    let mut obs = env.reset();
    frame(env)?;
    loop {
        let out = env.step(agent.act(&obs, greedy)?)?;
        frame(env)?;
        obs = out.obs;
        if out.terminated || out.truncated {
            return Ok((env.t(), env.t() >= env.max_steps()));
        }
    }
}

/// The `a2c` job.
pub fn run(cfg: &A2cConfig, run: &mut RunDir) -> Result<()> {
    let start = std::time::Instant::now();
    let mut agent = Agent::new(cfg)?;
    let mut env = CartPole::new(&cfg.env, derive(cfg.seed, "train_env", 0));
    let mut sample_rng = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "replay", 0));
    let mut buffer: VecDeque<Transition> = VecDeque::with_capacity(cfg.buffer_size);
    let mut train = run.csv("train.csv", TrainRow::COLUMNS)?;
    let mut eval = run.csv("eval.csv", EvalRow::COLUMNS)?;
    run.say(&format!(
        "a2c: cart-pole ({} steps), {} episodes, γ {}, batch {} of the last {} rows",
        cfg.env.max_steps, cfg.episodes, cfg.gamma, cfg.batch_size, cfg.buffer_size
    ))?;
    let mut bar = Progress::new("a2c", cfg.episodes as u64, "episodes");
    let (mut steps, mut last20) = (0u64, VecDeque::with_capacity(20));
    for episode in 0..cfg.episodes {
        let mut obs = env.reset();
        let (mut ret, mut actor_loss, mut critic_loss, mut td_error) =
            (0.0, Mean::default(), Mean::default(), Mean::default());
        let failed = loop {
            check_interrupt()?;
            let action = agent.act(&obs, false)?;
            let out = env.step(action)?;
            steps += 1;
            // A failure is an end before the time limit (truncated is set on the last step even if the pole fell).
            let failed = out.terminated && !out.truncated;
            let reward = if failed { cfg.failure_reward as f32 } else { out.reward };
            ret += f64::from(reward);
            if buffer.len() == cfg.buffer_size {
                buffer.pop_front();
            }
            buffer.push_back(Transition { obs, action, reward, next_obs: out.obs, terminated: out.terminated });
            if buffer.len() >= cfg.batch_size {
                let idx = rand::seq::index::sample(&mut sample_rng, buffer.len(), cfg.batch_size);
                let rows: Vec<Transition> = idx.iter().map(|i| buffer[i]).collect();
                let m = agent.update(&rows, cfg.gamma, cfg.a2c.mask_terminal)?;
                actor_loss.add(m.actor_loss);
                critic_loss.add(m.critic_loss);
                td_error.add(m.td_error);
            }
            obs = out.obs;
            if out.terminated || out.truncated {
                break failed;
            }
        };
        let total_time = start.elapsed().as_secs_f64();
        let row = TrainRow {
            frame: steps,
            step: steps,
            episode,
            episode_reward: ret,
            episode_length: env.t(),
            failed,
            actor_loss,
            critic_loss,
            td_error,
            total_time,
        };
        train.write(&row)?;
        if last20.len() == 20 {
            last20.pop_front();
        }
        last20.push_back(ret);
        bar.set(episode as u64 + 1);
        bar.message(format!("return {ret:.0}"));
    }
    bar.finish();
    let above = last20.iter().filter(|&&r| r > 100.0).count();
    run.say(&format!("a2c: {above} of the last {} training episodes above 100", last20.len()))?;

    agent.save(&run.file(CHECKPOINT))?;
    test_episodes(&mut agent, cfg, run, &mut eval, steps)
}

/// The test episodes after training, `test_episodes` greedy then as many
/// sampled, on their own env stream: one `eval.csv` row each (at `steps`), a
/// `log.txt` line per policy; with `save_video` the first greedy one is filmed.
fn test_episodes(agent: &mut Agent, cfg: &A2cConfig, run: &mut RunDir, eval: &mut CsvLog, steps: u64) -> Result<()> {
    // Test episodes, greedy and sampled, on their own env stream.
    let mut test_env = CartPole::new(&cfg.env, derive(cfg.seed, "test_env", 0));
    let mut video = None;
    if cfg.save_video {
        let path = run.file("videos/test_greedy.mp4");
        std::fs::create_dir_all(run.file("videos"))?;
        video = Some((crate::sim::video::VideoWriter::new(&path, 600, 400, 50)?, path));
    }
    for policy in ["greedy", "sampled"] {
        let mut lengths = Vec::new();
        for k in 0..cfg.test_episodes {
            let greedy = policy == "greedy";
            let record = greedy && k == 0;
            let (len, full) = test_episode(agent, &mut test_env, greedy, |e| match (&mut video, record) {
                (Some((w, _)), true) => w.push(&e.render(600, 400)),
                _ => Ok(()),
            })?;
            let row = EvalRow {
                frame: steps,
                step: steps,
                policy: policy.into(),
                episode: k,
                episode_reward: len as f64,
                episode_length: len,
                episode_success: full,
            };
            eval.write(&row)?;
            lengths.push(len.to_string());
        }
        run.say(&format!("test ({policy}): {} steps", lengths.join(", ")))?;
    }
    if let Some((w, path)) = video {
        w.finish()?;
        run.note_video(&path)?;
        run.say(&format!("video: {}", path.display()))?;
    }
    Ok(())
}
