//! Tabular Q-learning with ε-greedy exploration on the CS224R gridworld
//! (HW2 Problem 1), for the three reward scenarios of the handout.
//!
//! Update: Q(s,a) ← Q(s,a) + α [r + γ·max_a' Q(s',a')·(1 − terminal) − Q(s,a)].
//! The horizon ends an episode without being a terminal (it bootstraps).

use crate::envs::gridworld::{Action, Cell, GridConfig, Gridworld, Outcome, Rewards};
use crate::logging::{check_interrupt, Progress, Row, RunDir};
use anyhow::{bail, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `scenario:` accepts a scenario name (`1`, `2`, `3`) or `all`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Selector {
    Number(u64),
    Name(String),
}

impl Selector {
    fn text(&self) -> String {
        match self {
            Selector::Number(n) => n.to_string(),
            Selector::Name(s) => s.clone(),
        }
    }
}

/// `cfgs/gridworld.yaml`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct QLearningConfig {
    /// Which job runs this config (`gridworld`).
    pub job: String,
    /// Seeds every random draw (exploration, tie-breaking).
    pub seed: u64,
    /// Scenario to run: a key of `scenarios`, or `all`.
    pub scenario: Selector,
    /// Grid geometry.
    pub grid: GridConfig,
    /// Reward scenarios by name.
    pub scenarios: BTreeMap<String, Rewards>,
    /// Learning rate α.
    pub alpha: f64,
    /// Discount γ.
    pub gamma: f64,
    /// ε at episode 0.
    pub epsilon_start: f64,
    /// ε after `epsilon_decay_episodes` (linear in between, constant after).
    pub epsilon_end: f64,
    pub epsilon_decay_episodes: usize,
    /// Training episodes per scenario.
    pub num_episodes: usize,
    /// Steps before an episode times out.
    pub horizon: usize,
}

/// What one scenario learned: the greedy rollout from the start.
#[derive(Debug, Clone)]
pub struct ScenarioResult {
    pub name: String,
    pub outcome: Outcome,
    pub trajectory: Vec<Cell>,
    pub actions: Vec<Action>,
    pub total_reward: f64,
    pub start_q: [f64; 4],
    pub q: Vec<[f64; 4]>,
    pub steps: u64,
}

/// Per-episode training record.
#[derive(Debug, Clone)]
pub struct EpisodeLog {
    pub episode: usize,
    pub step: u64,
    pub ret: f64,
    pub length: usize,
    pub outcome: Outcome,
    pub epsilon: f64,
}

/// Linear schedule from `start` to `end` over `duration` units, constant after.
pub fn linear(start: f64, end: f64, duration: usize, t: usize) -> f64 {
    if duration == 0 {
        return end;
    }
    let mix = (t as f64 / duration as f64).min(1.0);
    start + (end - start) * mix
}

/// argmax with ties broken uniformly at random.
fn argmax_random(q: &[f64; 4], rng: &mut impl Rng) -> usize {
    let best = q.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let ties: Vec<usize> = (0..4).filter(|&a| q[a] == best).collect();
    ties[rng.gen_range(0..ties.len())]
}

/// ε-greedy: a uniformly random action with probability ε, else greedy.
pub fn choose_action(q: &[f64; 4], epsilon: f64, rng: &mut impl Rng) -> usize {
    if rng.gen::<f64>() < epsilon {
        rng.gen_range(0..4)
    } else {
        argmax_random(q, rng)
    }
}

/// Train one scenario from an empty table; `on_episode` sees every episode.
pub fn train_scenario(
    cfg: &QLearningConfig,
    name: &str,
    rewards: Rewards,
    mut on_episode: impl FnMut(&EpisodeLog) -> Result<()>,
) -> Result<ScenarioResult> {
    let world = Gridworld::new(cfg.grid.clone(), rewards)?;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut q = vec![[0.0f64; 4]; world.num_states()];
    let mut steps = 0u64;
    for episode in 0..cfg.num_episodes {
        let epsilon = linear(cfg.epsilon_start, cfg.epsilon_end, cfg.epsilon_decay_episodes, episode);
        let mut s = world.start();
        let (mut ret, mut length, mut outcome) = (0.0, 0, Outcome::Timeout);
        for _ in 0..cfg.horizon {
            let si = world.index(s);
            let a = choose_action(&q[si], epsilon, &mut rng);
            let (next, r, goal) = world.step(s, Action::from_index(a));
            let bootstrap = if goal.is_some() {
                0.0
            } else {
                q[world.index(next)].iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            };
            q[si][a] += cfg.alpha * (r + cfg.gamma * bootstrap - q[si][a]);
            ret += r;
            length += 1;
            steps += 1;
            s = next;
            if let Some(g) = goal {
                outcome = g;
                break;
            }
        }
        on_episode(&EpisodeLog { episode, step: steps, ret, length, outcome, epsilon })?;
    }

    let (outcome, trajectory, actions, total_reward) = greedy_rollout(&world, &q, cfg.horizon, &mut rng);
    let start_q = q[world.index(world.start())];
    Ok(ScenarioResult { name: name.to_string(), outcome, trajectory, actions, total_reward, start_q, q, steps })
}

/// The greedy rollout of table `q` from the start, ties broken by `rng`:
/// its outcome, cells, actions and total reward.
pub fn greedy_rollout(
    world: &Gridworld,
    q: &[[f64; 4]],
    horizon: usize,
    rng: &mut impl Rng,
) -> (Outcome, Vec<Cell>, Vec<Action>, f64) {
    let mut s = world.start();
    let mut trajectory = vec![s];
    let mut actions = Vec::new();
    let (mut total_reward, mut outcome) = (0.0, Outcome::Timeout);
    for _ in 0..horizon {
        let a = Action::from_index(argmax_random(&q[world.index(s)], rng));
        let (next, r, goal) = world.step(s, a);
        actions.push(a);
        trajectory.push(next);
        total_reward += r;
        s = next;
        if let Some(g) = goal {
            outcome = g;
            break;
        }
    }
    (outcome, trajectory, actions, total_reward)
}

/// The checkpoint: each scenario's Q-table, tensor `q/scenario_NAME`
/// ([states, 4] f64, states row-major as the env indexes them; actions
/// left, right, down, up).
pub const CHECKPOINT: &str = "checkpoint.safetensors";

fn save_tables(path: &std::path::Path, tables: &[(String, Vec<[f64; 4]>)]) -> Result<()> {
    let mut map = std::collections::HashMap::new();
    for (name, q) in tables {
        let flat: Vec<f64> = q.iter().flatten().copied().collect();
        let t = candle_core::Tensor::from_vec(flat, (q.len(), 4), &candle_core::Device::Cpu)?;
        map.insert(format!("q/scenario_{name}"), t);
    }
    crate::nets::save_tensors(path, &map).map_err(|e| anyhow::anyhow!("cannot write checkpoint {}: {e}", path.display()))
}

/// `hammerlab eval` of a gridworld run: each scenario's greedy rollout from
/// its saved Q-table (ties broken on a stream of their own); success is
/// reaching a goal.
pub fn eval_checkpoint(cfg: &QLearningConfig, dir: &std::path::Path) -> Result<crate::harness::evaluate::EvalResult> {
    let rollouts = checkpoint_rollouts(cfg, dir, usize::MAX)?;
    Ok(crate::harness::evaluate::EvalResult::of(rollouts.into_iter().map(|(_, _, e)| e).collect()))
}

/// `hammerlab render --policy RUN_DIR` of a gridworld run: the greedy
/// rollouts of `hammerlab eval` (one per scenario, in order; the first
/// `film.episodes`), filmed one after another: start cell grey, goal 1 green,
/// goal 2 gold, the agent blue.
pub fn render_checkpoint(
    cfg: &QLearningConfig,
    dir: &std::path::Path,
    film: &crate::harness::evaluate::Filming,
) -> Result<Vec<crate::harness::evaluate::EpisodeStats>> {
    film.own_view("gridworld", "a picture of the grid")?;
    let picture = |world: &Gridworld, agent: Cell| {
        let rows: Vec<Vec<char>> = (0..world.grid.height)
            .rev()
            .map(|y| {
                (0..world.grid.width)
                    .map(|x| match world.goal_at((x, y)) {
                        _ if (x, y) == agent => 'A',
                        Some(Outcome::Goal1) => '1',
                        Some(Outcome::Goal2) => '2',
                        _ if (x, y) == world.start() => 'S',
                        _ => '.',
                    })
                    .collect()
            })
            .collect();
        crate::envs::picture::grid_frame(&rows, |g| match g {
            'A' => [40, 90, 220],
            '1' => [60, 170, 70],
            '2' => [230, 190, 40],
            'S' => [200, 200, 200],
            _ => [245, 245, 245],
        })
    };
    let rollouts = checkpoint_rollouts(cfg, dir, film.episodes)?;
    let Some((world, _, _)) = rollouts.first() else { bail!("no scenario to film") };
    let (_, w, h) = picture(world, world.start());
    let mut video = crate::sim::video::VideoWriter::new(&film.out, w, h, crate::envs::picture::FPS)?;
    for (world, cells, _) in &rollouts {
        for &c in cells {
            video.push(&picture(world, c).0)?;
        }
    }
    video.finish()?;
    Ok(rollouts.into_iter().map(|(_, _, e)| e).collect())
}

/// The greedy rollouts of a run's saved Q-tables, one per selected scenario
/// (at most `n`): the world, the cells visited from the start, the episode.
fn checkpoint_rollouts(
    cfg: &QLearningConfig,
    dir: &std::path::Path,
    n: usize,
) -> Result<Vec<(Gridworld, Vec<Cell>, crate::harness::evaluate::EpisodeStats)>> {
    let path = dir.join(CHECKPOINT);
    let map = candle_core::safetensors::load(&path, &candle_core::Device::Cpu)
        .map_err(|e| anyhow::anyhow!("cannot load checkpoint {}: {e}", path.display()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(crate::seeding::derive(cfg.seed, "eval_ties", 0));
    let mut episodes = Vec::new();
    for name in selected(cfg)?.into_iter().take(n) {
        let world = Gridworld::new(cfg.grid.clone(), cfg.scenarios[&name])?;
        let key = format!("q/scenario_{name}");
        let t = map.get(&key).ok_or_else(|| anyhow::anyhow!("checkpoint {} lacks {key}", path.display()))?;
        if t.dims() != [world.num_states(), 4] {
            bail!("checkpoint {key}: shape {:?}, the grid has {} states", t.dims(), world.num_states());
        }
        let q: Vec<[f64; 4]> = t.to_vec2::<f64>()?.into_iter().map(|r| [r[0], r[1], r[2], r[3]]).collect();
        let (outcome, cells, actions, reward) = greedy_rollout(&world, &q, cfg.horizon, &mut rng);
        let e = crate::harness::evaluate::EpisodeStats { reward, success: outcome != Outcome::Timeout, length: actions.len() };
        episodes.push((world, cells, e));
    }
    Ok(episodes)
}

/// The greedy policy drawn as arrows, top row first; goals as `1` and `2`.
pub fn policy_grid(grid: &GridConfig, q: &[[f64; 4]]) -> String {
    let mut out = String::new();
    let border = format!("+{}+\n", "---".repeat(grid.width as usize));
    out.push_str(&border);
    for y in (0..grid.height).rev() {
        out.push('|');
        for x in 0..grid.width {
            let c = [x, y];
            let cell = if c == grid.goal_1 {
                " 1 ".to_string()
            } else if c == grid.goal_2 {
                " 2 ".to_string()
            } else {
                let qs = &q[(y * grid.width + x) as usize];
                let best = qs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let arrows: String = (0..4).filter(|&a| qs[a] == best).map(|a| Action::from_index(a).arrow()).collect();
                let mark = if c == grid.start { "S" } else { "" };
                format!("{:^3}", format!("{mark}{}", if arrows.chars().count() == 4 { "·".into() } else { arrows }))
            };
            out.push_str(&cell);
        }
        out.push_str("|\n");
    }
    out.push_str(&border);
    out.push_str(POLICY_LEGEND);
    out.push('\n');
    out
}

/// What [`policy_grid`]'s marks mean (printed under every grid).
pub const POLICY_LEGEND: &str =
    "  greedy action per cell, y up (top row y = height-1, bottom row y = 0); S: the start; several arrows: a tie; · all four tie; 1, 2: the goals";

/// Names of the scenarios the config selects, in order.
pub fn selected(cfg: &QLearningConfig) -> Result<Vec<String>> {
    let want = cfg.scenario.text();
    if want == "all" {
        return Ok(cfg.scenarios.keys().cloned().collect());
    }
    if !cfg.scenarios.contains_key(&want) {
        let have: Vec<&str> = cfg.scenarios.keys().map(String::as_str).collect();
        bail!("scenario={want}: no such scenario (have: {}, all)", have.join(", "));
    }
    Ok(vec![want])
}

impl crate::harness::JobConfig for QLearningConfig {
    fn validate(&self) -> Result<(), crate::error::ConfigError> {
        use crate::error::{at_least, within};
        within("seed", self.seed as f64, "[0, inf)")?;
        at_least("grid.width", self.grid.width, 1)?;
        at_least("grid.height", self.grid.height, 1)?;
        // The cells lie inside the grid and the start is no goal.
        let rewards = crate::envs::gridworld::Rewards { r_step: 0.0, r_goal_1: 0.0, r_goal_2: 0.0 };
        crate::envs::gridworld::Gridworld::new(self.grid.clone(), rewards).map_err(|e| {
            let msg = e.to_string();
            let key = msg.split([' ', ',']).next().filter(|k| k.starts_with("grid.")).unwrap_or("grid").to_string();
            crate::error::ConfigError { key: Some(key), message: msg }
        })?;
        for (name, r) in &self.scenarios {
            for (k, v) in [("r_step", r.r_step), ("r_goal_1", r.r_goal_1), ("r_goal_2", r.r_goal_2)] {
                within(&format!("scenarios.{name}.{k}"), v, "(-inf, inf)")?;
            }
        }
        within("alpha", self.alpha, "(0, 1]")?;
        within("gamma", self.gamma, "[0, 1]")?;
        within("epsilon_start", self.epsilon_start, "[0, 1]")?;
        within("epsilon_end", self.epsilon_end, "[0, 1]")?;
        at_least("epsilon_decay_episodes", self.epsilon_decay_episodes as f64, 0)?;
        at_least("num_episodes", self.num_episodes as f64, 1)?;
        at_least("horizon", self.horizon as f64, 1)?;
        let key = Some("scenario".to_string());
        selected(self).map(drop).map_err(|e| crate::error::ConfigError { key, message: e.to_string() })
    }
}

crate::csv_row! {
    /// `train.csv` of the gridworld job: one row per training episode.
    pub struct TrainRow {
        pub scenario: String,
        pub episode: usize,
        /// Environment steps so far (one frame per step).
        pub frame: u64,
        pub step: u64,
        pub episode_reward: f64,
        pub episode_length: usize,
        pub outcome: String,
        pub epsilon: f64,
    }
}

crate::csv_row! {
    /// `eval.csv` of the gridworld job: the greedy rollout of each scenario.
    pub struct EvalRow {
        pub scenario: String,
        pub frame: u64,
        pub step: u64,
        pub outcome: String,
        pub episode_reward: f64,
        pub episode_length: usize,
        /// Q at the start state, per action.
        pub q_left: f64,
        pub q_right: f64,
        pub q_down: f64,
        pub q_up: f64,
        /// Cells visited, `(x,y)` separated by spaces.
        pub trajectory: String,
        pub actions: String,
    }
}

/// The `gridworld` job: train each selected scenario, print and log results.
pub fn run(cfg: &QLearningConfig, run: &mut RunDir) -> Result<Vec<ScenarioResult>> {
    let names = selected(cfg)?;
    let mut train = run.csv("train.csv", TrainRow::COLUMNS)?;
    let mut eval = run.csv("eval.csv", EvalRow::COLUMNS)?;
    let mut results = Vec::new();
    for name in names {
        let rewards = cfg.scenarios[&name];
        let mut bar = Progress::new(&format!("scenario {name}"), cfg.num_episodes as u64, "episodes");
        let result = train_scenario(cfg, &name, rewards, |e| {
            check_interrupt()?;
            train.write(&TrainRow {
                scenario: name.clone(),
                episode: e.episode,
                frame: e.step,
                step: e.step,
                episode_reward: e.ret,
                episode_length: e.length,
                outcome: e.outcome.name().into(),
                epsilon: e.epsilon,
            })?;
            if e.episode % 100 == 99 || e.episode + 1 == cfg.num_episodes {
                bar.set(e.episode as u64 + 1);
                bar.message(format!("last outcome {}", e.outcome.name()));
            }
            Ok(())
        })?;
        bar.finish();
        let traj: Vec<String> = result.trajectory.iter().map(|(x, y)| format!("({x},{y})")).collect();
        let acts: Vec<&str> = result.actions.iter().map(|a| a.name()).collect();
        let q = result.start_q;
        eval.write(&EvalRow {
            scenario: name.clone(),
            frame: result.steps,
            step: result.steps,
            outcome: result.outcome.name().into(),
            episode_reward: result.total_reward,
            episode_length: result.actions.len(),
            q_left: q[0],
            q_right: q[1],
            q_down: q[2],
            q_up: q[3],
            trajectory: traj.join(" "),
            actions: acts.join(" "),
        })?;
        let text = format!(
            "scenario {name} (r_step {}, R1 {}, R2 {}): outcome {} in {} steps, total reward {}\n  trajectory: {}\n  actions:    {}\n  Q(start): left {:.3}  right {:.3}  down {:.3}  up {:.3}\n{}",
            rewards.r_step,
            rewards.r_goal_1,
            rewards.r_goal_2,
            result.outcome.name(),
            result.actions.len(),
            result.total_reward,
            traj.join(" → "),
            acts.join(", "),
            q[0],
            q[1],
            q[2],
            q[3],
            policy_grid(&cfg.grid, &result.q)
        );
        for line in text.lines() {
            run.say(line)?;
        }
        results.push(result);
        let tables: Vec<(String, Vec<[f64; 4]>)> = results.iter().map(|r| (r.name.clone(), r.q.clone())).collect();
        save_tables(&run.file(CHECKPOINT), &tables)?;
    }
    Ok(results)
}
