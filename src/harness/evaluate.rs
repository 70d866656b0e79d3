//! Evaluation episodes of a deterministic policy on the hammer task, run in
//! parallel over worker threads. Episode k always uses env seed `seeds[k]`
//! and the policy is deterministic, so results do not depend on the number
//! of workers.

use crate::envs::hammer::{HammerConfig, HammerEnv};
use crate::envs::vec::Workers;
use crate::nets::Actor;
use crate::sim::Model;
use anyhow::Result;
use rand::SeedableRng;
use std::sync::Arc;

/// Seeds of `n` evaluation episodes under `seed` (the hammer jobs use the
/// same ones at every evaluation, see [`crate::harness::eval`]).
pub fn eval_seeds(seed: u64, n: usize) -> Vec<u64> {
    (0..n as u64).map(|k| crate::seeding::derive(seed, "eval", k)).collect()
}

/// Worker threads for evaluation: `n`, or every core when `n` is 0.
pub fn workers(n: usize) -> usize {
    if n > 0 {
        n
    } else {
        std::thread::available_parallelism().map(|p| p.get()).unwrap_or(1)
    }
}

/// The actor's mean action as a policy (`std`: the fixed σ, or `None` for a
/// learned one; the mean does not depend on it).
pub fn mean_action(actor: &Actor, std: Option<f64>) -> impl Fn(&[f32; 39]) -> Result<[f32; 4]> + Sync + '_ {
    move |obs| {
        // The mean draws nothing; the RNG only satisfies the signature.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let a = actor.act(obs, std, true, &mut rng)?;
        Ok([a[0], a[1], a[2], a[3]])
    }
}

/// One evaluation episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeStats {
    pub reward: f64,
    /// Success at the final step (the course's eval metric).
    pub success: bool,
    pub length: usize,
}

/// Mean over the evaluation episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalResult {
    pub episodes: Vec<EpisodeStats>,
    pub mean_reward: f64,
    pub success_rate: f64,
    pub mean_length: f64,
}

impl EvalResult {
    /// The means of `episodes`.
    pub fn of(episodes: Vec<EpisodeStats>) -> Self {
        let n = episodes.len().max(1) as f64;
        EvalResult {
            mean_reward: episodes.iter().map(|e| e.reward).sum::<f64>() / n,
            success_rate: episodes.iter().filter(|e| e.success).count() as f64 / n,
            mean_length: episodes.iter().map(|e| e.length as f64).sum::<f64>() / n,
            episodes,
        }
    }
}

/// Run one episode with `policy` from a fresh reset of an env seeded `seed`.
pub fn run_episode<P>(model: &Arc<Model>, cfg: &HammerConfig, seed: u64, policy: &P) -> Result<EpisodeStats>
where
    P: Fn(&[f32; 39]) -> Result<[f32; 4]>,
{
    // Ctrl-C answers within an episode's reset or step, not at the end of
    // the evaluation (the reset is most of an episode's time).
    crate::logging::check_interrupt()?;
    let mut env = HammerEnv::with_model(model.clone(), cfg, seed)?;
    let mut obs = env.reset()?;
    let (mut reward, mut length) = (0.0f64, 0usize);
    loop {
        crate::logging::check_interrupt()?;
        let a = policy(&obs)?;
        let out = env.step(&a)?;
        reward += f64::from(out.reward);
        length += 1;
        obs = out.obs;
        if out.done {
            return Ok(EpisodeStats { reward, success: out.success, length });
        }
    }
}

/// Evaluate `policy` on one episode per seed, up to `parallel` episodes at
/// once on `workers` (the run's shared pool, see [`crate::envs::vec`]).
pub fn evaluate<P>(
    model: &Arc<Model>,
    cfg: &HammerConfig,
    seeds: &[u64],
    workers: &Workers,
    parallel: usize,
    policy: &P,
) -> Result<EvalResult>
where
    P: Fn(&[f32; 39]) -> Result<[f32; 4]> + Sync,
{
    let mut seeds = seeds.to_vec();
    let episodes = workers.map_mut(&mut seeds, parallel, |_, seed| run_episode(model, cfg, *seed, policy));
    Ok(EvalResult::of(episodes.into_iter().collect::<Result<Vec<_>>>()?))
}

/// What `hammerlab render --policy RUN_DIR` asks of a job: the first
/// `episodes` of the run's evaluation episodes under its checkpoint's policy,
/// one after another in one MP4 at `out`.
#[derive(Debug, Clone)]
pub struct Filming {
    pub episodes: usize,
    pub out: std::path::PathBuf,
    /// The camera of the hammer scene (`render.*` of cfgs/render.yaml).
    pub view: crate::sim::render::RenderConfig,
    /// Whether the command line set a `render.*` key.
    pub view_set: bool,
}

impl Filming {
    /// For a job that films from a view of its own (`what`): a `render.*`
    /// key on the command line is refused rather than ignored.
    pub fn own_view(&self, job: &str, what: &str) -> Result<(), crate::error::ConfigError> {
        if self.view_set {
            let msg = format!("the {job} job films {what}; render.* sets the hammer scene's camera");
            return Err(crate::error::ConfigError::at("render", msg));
        }
        Ok(())
    }
}

/// Render one episode of `policy` per seed, one after another, to one H.264
/// MP4 at `path` played in real time: a frame after each reset and one after
/// every agent step. The episodes' stats, in order.
pub fn film_episodes<P>(
    model: &Arc<Model>,
    cfg: &HammerConfig,
    rcfg: &crate::sim::render::RenderConfig,
    seeds: &[u64],
    policy: &P,
    path: &std::path::Path,
) -> Result<Vec<EpisodeStats>>
where
    P: Fn(&[f32; 39]) -> Result<[f32; 4]>,
{
    use crate::sim::render::Renderer;
    use crate::sim::video::VideoWriter;
    let mut renderer = Renderer::new(model, rcfg)?;
    // Real time: one agent step lasts action_repeat × frame_skip × timestep seconds.
    let dt = cfg.action_repeat as f64 * cfg.frame_skip as f64 * model.timestep();
    let fps = (1.0 / dt).round().max(1.0) as u32;
    let mut video = VideoWriter::new(path, renderer.width(), renderer.height(), fps)?;
    let mut stats = Vec::with_capacity(seeds.len());
    for &seed in seeds {
        let mut env = HammerEnv::with_model(model.clone(), cfg, seed)?;
        let mut obs = env.reset()?;
        video.push(&renderer.render(env.data_mut())?.rgb)?;
        let (mut reward, mut length) = (0.0f64, 0usize);
        loop {
            crate::logging::check_interrupt()?;
            let out = env.step(&policy(&obs)?)?;
            video.push(&renderer.render(env.data_mut())?.rgb)?;
            reward += f64::from(out.reward);
            length += 1;
            obs = out.obs;
            if out.done {
                stats.push(EpisodeStats { reward, success: out.success, length });
                break;
            }
        }
    }
    video.finish()?;
    Ok(stats)
}
