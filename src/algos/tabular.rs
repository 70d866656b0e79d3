//! Tabular Q-learning on the Problem 3 gridworlds, the comparison row for the
//! DQN (`hammerlab --config tabular [env=gridworld_mines] [reward=shaped]`):
//! one Q row per distinct observation (the observation is the full state), ε-greedy
//! with the DQN's schedule, Q(s, a) ← Q(s, a) + α·(r + γ·(1 − terminated)·max Q(s′) − Q(s, a)).
//! It has nothing to generalise with: a layout never visited in training has
//! an all-zero row, so evaluation on fresh layouts measures how much of the
//! state space the training steps covered.

use crate::algos::dqn::{evaluate_policy, TrainRow};
use crate::envs::gridworlds::{GridEnv, GridEnvConfig, RewardMode};
use crate::error::ConfigError;
use crate::harness::schedule::Every;
use crate::harness::JobConfig;
use crate::logging::{check_interrupt, Progress, Row, RunDir};
use crate::seeding::derive;
use anyhow::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// `cfgs/tabular.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TabularConfig {
    pub job: String,
    pub seed: u64,
    pub env: GridEnvConfig,
    pub reward: RewardMode,
    pub gamma: f64,
    /// Learning rate α.
    pub alpha: f64,
    pub num_train_steps: u64,
    pub epsilon_start: f64,
    pub epsilon_end: f64,
    pub epsilon_decay_steps: u64,
    pub eval_every: u64,
    pub num_eval_episodes: usize,
}

impl JobConfig for TabularConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        use crate::error::{at_least, within};
        self.env.validate()?;
        within("seed", self.seed as f64, "[0, inf)")?;
        within("gamma", self.gamma, "[0, 1]")?;
        within("alpha", self.alpha, "(0, 1]")?;
        at_least("num_train_steps", self.num_train_steps as f64, 1)?;
        at_least("eval_every", self.eval_every as f64, 1)?;
        at_least("epsilon_decay_steps", self.epsilon_decay_steps as f64, 0)?;
        for (k, v) in [("epsilon_start", self.epsilon_start), ("epsilon_end", self.epsilon_end)] {
            within(k, v, "[0, 1]")?;
        }
        at_least("num_eval_episodes", self.num_eval_episodes as f64, 1)
    }
}

fn key(obs: &[f32]) -> Vec<u8> {
    obs.iter().map(|&v| u8::from(v > 0.5)).collect()
}

/// argmax with ties broken at random (an unseen state: a uniform action).
fn greedy(q: Option<&Vec<f64>>, n: usize, rng: &mut ChaCha8Rng) -> usize {
    let Some(q) = q else { return rng.gen_range(0..n) };
    let best = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let ties: Vec<usize> = (0..n).filter(|&a| q[a] == best).collect();
    ties[rng.gen_range(0..ties.len())]
}

/// The checkpoint, written at every evaluation: the states seen, tensor
/// `q/states` ([n, planes] u8: each state's observation planes, 0 or 1) and
/// their action values `q/values` ([n, actions] f64).
pub const CHECKPOINT: &str = "checkpoint.safetensors";

fn save_table(path: &std::path::Path, q: &HashMap<Vec<u8>, Vec<f64>>, obs_dim: usize, n_actions: usize) -> Result<()> {
    use candle_core::{Device, Tensor};
    let mut rows: Vec<(&Vec<u8>, &Vec<f64>)> = q.iter().collect();
    rows.sort_by(|a, b| a.0.cmp(b.0));
    let states: Vec<u8> = rows.iter().flat_map(|(k, _)| k.iter().copied()).collect();
    let values: Vec<f64> = rows.iter().flat_map(|(_, v)| v.iter().copied()).collect();
    let mut map = HashMap::new();
    map.insert("q/states".to_string(), Tensor::from_vec(states, (rows.len(), obs_dim), &Device::Cpu)?);
    map.insert("q/values".to_string(), Tensor::from_vec(values, (rows.len(), n_actions), &Device::Cpu)?);
    crate::nets::save_tensors(path, &map).map_err(|e| anyhow::anyhow!("cannot write checkpoint {}: {e}", path.display()))
}

/// `hammerlab eval` of a tabular run: the saved table's greedy policy on the
/// evaluation layouts, ties on the stream of the run's last evaluation (a
/// finished run's re-evaluation repeats it).
pub fn eval_checkpoint(cfg: &TabularConfig, dir: &std::path::Path) -> Result<crate::harness::evaluate::EvalResult> {
    let policy = checkpoint_policy(cfg, dir)?;
    crate::algos::dqn::eval_episodes(&cfg.env, cfg.reward, cfg.gamma, cfg.seed, cfg.num_eval_episodes, policy)
}

/// `hammerlab render --policy RUN_DIR` of a tabular run: the saved table's
/// greedy policy on the first evaluation layouts, ties as `hammerlab eval`'s.
pub fn render_checkpoint(
    cfg: &TabularConfig,
    dir: &std::path::Path,
    film: &crate::harness::evaluate::Filming,
) -> Result<Vec<crate::harness::evaluate::EpisodeStats>> {
    film.own_view("tabular", "a picture of the grid")?;
    let policy = checkpoint_policy(cfg, dir)?;
    crate::algos::dqn::film_episodes(&cfg.env, cfg.reward, cfg.gamma, cfg.seed, film.episodes, policy, &film.out)
}

/// The saved table's greedy policy, ties on the stream of the run's last evaluation.
fn checkpoint_policy(cfg: &TabularConfig, dir: &std::path::Path) -> Result<impl FnMut(&[f32]) -> Result<usize>> {
    let (q, n_actions) = (load_table(cfg, dir)?, cfg.env.dims().1);
    let mut ties = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "eval_ties", cfg.num_train_steps));
    Ok(move |o: &[f32]| Ok(greedy(q.get(&key(o)), n_actions, &mut ties)))
}

/// The Q-table of a run's checkpoint, by observation.
fn load_table(cfg: &TabularConfig, dir: &std::path::Path) -> Result<HashMap<Vec<u8>, Vec<f64>>> {
    let path = dir.join(CHECKPOINT);
    let (obs_dim, n_actions) = cfg.env.dims();
    let map = candle_core::safetensors::load(&path, &candle_core::Device::Cpu)
        .map_err(|e| anyhow::anyhow!("cannot load checkpoint {}: {e}", path.display()))?;
    let get = |k: &str| map.get(k).ok_or_else(|| anyhow::anyhow!("checkpoint {} lacks {k}", path.display()));
    let (states, values) = (get("q/states")?.to_vec2::<u8>()?, get("q/values")?.to_vec2::<f64>()?);
    if states.first().is_some_and(|s| s.len() != obs_dim) || values.first().is_some_and(|v| v.len() != n_actions) {
        anyhow::bail!("checkpoint {}: made for another env size or view", path.display());
    }
    Ok(states.into_iter().zip(values).collect())
}

/// The `tabular` job.
pub fn run(cfg: &TabularConfig, run: &mut RunDir) -> Result<()> {
    let start = std::time::Instant::now();
    let (_, n_actions) = cfg.env.dims();
    let mut q: HashMap<Vec<u8>, Vec<f64>> = HashMap::new();
    let mut rng = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "agent", 0));
    let mut env = GridEnv::new(&cfg.env, cfg.reward, cfg.gamma, derive(cfg.seed, "train_env", 0));
    let mut train = run.csv("train.csv", TrainRow::COLUMNS)?;
    let mut eval = run.csv("eval.csv", crate::algos::dqn::EvalRow::COLUMNS)?;
    run.say(&format!("tabular Q-learning: {} env steps, α {}", cfg.num_train_steps, cfg.alpha))?;
    let eval_every = Every::new(cfg.eval_every);
    let mut bar = Progress::new("tabular", cfg.num_train_steps, "steps");
    let mut obs = env.reset();
    let (mut episode, mut ep_ret, mut ep_mines, mut last) = (0u64, 0.0, 0.0, f64::NAN);
    let mines_env = matches!(cfg.env, GridEnvConfig::GridworldMines(_));
    for step in 0..=cfg.num_train_steps {
        check_interrupt()?;
        if eval_every.at(step) || step == cfg.num_train_steps {
            let at = (step, episode, start.elapsed().as_secs_f64());
            let mut eval_rng = ChaCha8Rng::seed_from_u64(derive(cfg.seed, "eval_ties", step));
            let policy = |o: &[f32]| Ok(greedy(q.get(&key(o)), n_actions, &mut eval_rng));
            let row = evaluate_policy(&cfg.env, cfg.reward, cfg.gamma, cfg.seed, cfg.num_eval_episodes, at, policy)?;
            eval.write(&row)?;
            save_table(&run.file(CHECKPOINT), &q, cfg.env.dims().0, n_actions)?;
            last = row.episode_success;
            bar.message(format!("eval success {last:.2}, {} states", q.len()));
        }
        if step == cfg.num_train_steps {
            break;
        }
        let mix = (step as f64 / cfg.epsilon_decay_steps.max(1) as f64).min(1.0);
        let eps = cfg.epsilon_start + (cfg.epsilon_end - cfg.epsilon_start) * mix;
        let k = key(&obs);
        let a =
            if rng.gen::<f64>() < eps { rng.gen_range(0..n_actions) } else { greedy(q.get(&k), n_actions, &mut rng) };
        let out = env.step(a)?;
        let next_max = q.get(&key(&out.obs)).map_or(0.0, |r| r.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        let target = out.reward + if out.terminated { 0.0 } else { cfg.gamma * next_max };
        let row = q.entry(k).or_insert_with(|| vec![0.0; n_actions]);
        row[a] += cfg.alpha * (target - row[a]);
        ep_ret += out.reward;
        ep_mines += f64::from(u8::from(out.mine));
        obs = out.obs;
        if out.terminated || out.truncated {
            episode += 1;
            let total_time = start.elapsed().as_secs_f64();
            let mines_visited = mines_env.then_some(ep_mines);
            let (frame, episode_length, success) = (step + 1, env.t(), out.terminated);
            let row = TrainRow {
                frame,
                step: frame,
                episode,
                episode_reward: ep_ret,
                episode_length,
                success,
                mines_visited,
                epsilon: eps,
                total_time,
            };
            train.write(&row)?;
            (ep_ret, ep_mines) = (0.0, 0.0);
            obs = env.reset();
        }
        if step % 1024 == 0 {
            bar.set(step);
        }
    }
    bar.finish();
    run.say(&format!("tabular done: {} states seen, final eval success {last:.2}", q.len()))
}
