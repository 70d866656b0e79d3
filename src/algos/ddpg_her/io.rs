//! What the `her` job writes and reads besides its loop: the CSV rows, the
//! checkpoint (networks and normalisers), the resume state, the evaluation
//! videos, and the `trace`, `eval` and `render --policy` entry points.

use super::{Agent, HerJobConfig, UpdateInfo};
use crate::buffers::her::HerBuffer;
use crate::envs::fetch::FetchEnv;
use crate::harness::evaluate::{EpisodeStats, EvalResult};
use crate::logging::Mean;
use crate::nets::mlp::Mlp;
use crate::nets::normalizer::Normalizer;
use crate::nets::Params;
use crate::seeding::derive;
use crate::snapshot::{Resumable, State};
use anyhow::{bail, Context, Result};
use candle_core::{Device, Tensor, Var};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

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

impl LearnerRow {
    /// Adds one update's numbers to the epoch's means and counts it.
    pub(super) fn add(&mut self, info: &UpdateInfo) {
        self.updates += 1;
        self.critic_loss.add(info.critic_loss);
        self.actor_loss.add(info.actor_loss);
        self.q_mean.add(info.q_mean);
        self.target_mean.add(info.target_mean);
        self.target_clipped.add(info.clipped);
    }
}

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

/// The epoch's deterministic episodes; with `save_video` the first is filmed
/// into `videos/epoch_N.mp4` (noted in the event file).
pub(super) fn evaluate_epoch(
    agent: &Agent,
    env: &mut FetchEnv,
    cfg: &HerJobConfig,
    epoch: u64,
    model: &Arc<crate::sim::Model>,
    run: &mut crate::logging::RunDir,
) -> Result<EvalOutcome> {
    if !cfg.save_video {
        return evaluate(agent, env, cfg.num_eval_episodes, None);
    }
    std::fs::create_dir_all(run.file("videos"))?;
    let path = run.file(&format!("videos/epoch_{epoch}.mp4"));
    let mut film = Film::new(model, &path)?;
    let mut f = |e: &mut FetchEnv| film.frame(e);
    let out = evaluate(agent, env, cfg.num_eval_episodes, Some(&mut f))?;
    film.writer.finish()?;
    run.note_video(&path)?;
    Ok(out)
}

/// Films frames of the evaluation env into an MP4 with the goal drawn.
pub(super) struct Film {
    renderer: crate::sim::render::Renderer,
    pub(super) writer: crate::sim::video::VideoWriter,
    rgb: Vec<u8>,
}

impl Film {
    pub(super) fn new(model: &crate::sim::Model, path: &std::path::Path) -> Result<Self> {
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
    pub(super) fn frame(&mut self, env: &mut FetchEnv) -> Result<()> {
        env.show_goal();
        self.renderer.render_into(env.data_mut(), &mut self.rgb)?;
        self.writer.push(&self.rgb)
    }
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
        episodes.push(EpisodeStats {
            reward: out.reward,
            success: out.success > 0.5,
            length: cfg.env.max_episode_steps,
        });
    }
    Ok(episodes)
}
