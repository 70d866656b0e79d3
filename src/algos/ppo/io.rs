//! What the `on_policy` job writes and reads besides its loop: `ppo.csv`'s row,
//! the checkpoint and resume state, σ per action dimension, and the `eval` and
//! `render --policy` entry points.

use super::{Agent, OnPolicyConfig};
use crate::envs::hammer::{HammerEnv, ACT, OBS};
use crate::harness::demos::Demos;
use crate::harness::eval::Evaluator;
use crate::harness::evaluate::{mean_action, EpisodeStats, EvalResult, Filming};
use crate::logging::RunDir;
use crate::nets::{Actor, Checkpoint, Grad, Params, Std};
use crate::seeding::RngState;
use crate::snapshot::{Resumable, State};
use anyhow::{bail, Result};
use candle_core::{Device, Tensor, Var};
use serde::{Deserialize, Serialize};
use std::path::Path;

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

/// The start lines of `log.txt`: the demos and the rollout shape; a note when
/// evaluations cannot fall every `eval_every_frames`; where a resumed run goes on
/// (`resumed_at`: frame and step).
pub(super) fn announce(
    cfg: &OnPolicyConfig,
    run: &mut RunDir,
    n_demo: usize,
    resumed_at: Option<(u64, u64)>,
) -> Result<()> {
    let envs = if cfg.num_envs > 1 {
        let per = cfg.rollout_length / cfg.num_envs;
        format!(" ({} envs × {per} steps, env_threads={})", cfg.num_envs, cfg.env_threads)
    } else {
        String::new()
    };
    let (steps, frames) = (cfg.rollout_length, cfg.num_train_frames);
    run.say(&format!("on_policy: {n_demo} demo pairs, rollout {steps} steps{envs}, {frames} frames"))?;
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
    if let Some((frame, step)) = resumed_at {
        run.say(&format!("resuming at frame {frame} (step {step}) from {}", crate::snapshot::FILE))?;
    }
    Ok(())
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

/// Diagnostics and accessors (not the algorithm).
impl Agent {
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

/// Mean and (population) standard deviation, for `ppo.csv`.
pub(super) fn mean_std(x: &[f32]) -> (f64, f64) {
    let n = x.len().max(1) as f64;
    let m = x.iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = x.iter().map(|&v| (v as f64 - m).powi(2)).sum::<f64>() / n;
    (m, var.sqrt())
}

impl super::LoopState {
    /// Agent steps taken so far (over every env).
    pub fn step(&self) -> u64 {
        self.step
    }
}
