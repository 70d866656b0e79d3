//! The two gridworlds of the USC CSCI699 HW2 handout, Problem 3, Gym-style
//! (`reset`/`step`), seeded, fully observable. Cells are (x, y) with (0, 0)
//! the bottom-left corner; moves into a wall leave the agent where it is.
//!
//! **Scenario A, apple and plate** (`gridworld_apple`): the agent starts at
//! (0, 0); the apple and the plate lie on two distinct random cells (never
//! the start). Actions: left, right, down, up, and `use`. `use` on the whole
//! apple cuts it (the slices stay on its cell); `use` on the slices picks them
//! up; `use` on the plate while carrying the slices puts them there, which
//! completes the task and ends the episode. `use` anywhere else does nothing.
//! The task has three stages (cut, carried, placed).
//!
//! **Scenario B, mines** (`gridworld_mines`): the agent starts at (0, 0); the
//! goal is a random cell other than the start; K mines, K uniform in
//! [⌈max(1, N/8)⌉, ⌊N/4⌋], lie on distinct random cells other than the start
//! and the goal. Actions: the four moves. Reaching the goal ends the episode;
//! stepping onto a mine counts a visit and does not.
//!
//! Both: a time limit of `max_steps` truncates (not a termination). Rewards
//! (`reward=sparse`): 1 when the task is done, else 0. `reward=shaped` adds the
//! env's shaping terms (see [`AppleShaping`], [`MinesShaping`]); the
//! potential-based ones, F = γ·Φ(s′) − Φ(s), keep the optimal policy of the
//! sparse task (Ng et al. 1999); the others change the task on purpose.
//!
//! Observation: one-hot planes, flattened plane by plane, row y, column x:
//! N×N in grid coordinates (`view: absolute`) or (2N − 1)² centred on the
//! agent (`view: egocentric`, the default), see [`View`].

use crate::error::ConfigError;
use anyhow::{bail, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub type Pos = (usize, usize);

/// `reward:` of the DQN configs.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum RewardMode {
    /// 1 on completion, else 0.
    Sparse,
    /// The sparse reward plus the env's shaping terms.
    Shaped,
}

/// Shaping of scenario A.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AppleShaping {
    /// Potential-based: Φ_stage(s) = subtask × (stages done: 0 whole apple, 1 cut, 2 carried).
    pub subtask: f64,
    /// Potential-based: Φ_dist(s) = −distance × d(agent, current target) / (2N), the target
    /// being the apple (or slices) until they are carried, then the plate.
    pub distance: f64,
    /// Not potential-based: a cost every step (prefers shorter solutions).
    pub step_penalty: f64,
}

/// Shaping of scenario B.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MinesShaping {
    /// Potential-based: Φ(s) = −distance × d(agent, goal) / (2N) (Manhattan).
    pub distance: f64,
    /// Not potential-based: a cost every step.
    pub step_penalty: f64,
    /// Not potential-based: a cost per mine visited (the task's second objective).
    pub mine_penalty: f64,
}

/// How the planes are laid out (both fully observable).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum View {
    /// N×N planes in grid coordinates, the agent a plane of its own.
    Absolute,
    /// (2N − 1)² planes centred on the agent, with a plane marking the cells
    /// outside the grid: what lies k cells to the right is always at the same
    /// input, so a network learns one rule for every position.
    Egocentric,
}

/// `env:` of scenario A.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AppleConfig {
    /// N (≥ 4).
    pub size: usize,
    pub max_steps: usize,
    pub view: View,
    pub shaping: AppleShaping,
}

/// `env:` of scenario B.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MinesConfig {
    /// N (≥ 4).
    pub size: usize,
    pub max_steps: usize,
    pub view: View,
    pub shaping: MinesShaping,
}

/// `env:` of the DQN configs, chosen by its `name:` (`env=gridworld_apple|gridworld_mines`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "name", rename_all = "snake_case")]
pub enum GridEnvConfig {
    GridworldApple(AppleConfig),
    GridworldMines(MinesConfig),
}

/// The range of K for an N×N mines grid: [⌈max(1, N/8)⌉, ⌊N/4⌋].
pub fn mine_count_range(n: usize) -> (usize, usize) {
    (n.div_ceil(8).max(1), n / 4)
}

impl GridEnvConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let (size, max_steps, weights): (usize, usize, Vec<(&str, f64)>) = match self {
            GridEnvConfig::GridworldApple(c) => (
                c.size,
                c.max_steps,
                vec![
                    ("subtask", c.shaping.subtask),
                    ("distance", c.shaping.distance),
                    ("step_penalty", c.shaping.step_penalty),
                ],
            ),
            GridEnvConfig::GridworldMines(c) => (
                c.size,
                c.max_steps,
                vec![
                    ("distance", c.shaping.distance),
                    ("step_penalty", c.shaping.step_penalty),
                    ("mine_penalty", c.shaping.mine_penalty),
                ],
            ),
        };
        // (the handout asks N ≥ 4)
        crate::error::within("env.size", size as f64, "[4, 64]")?;
        crate::error::at_least("env.max_steps", max_steps as f64, 1)?;
        for (k, w) in weights {
            crate::error::within(&format!("env.shaping.{k}"), w, "[0, inf)")?;
        }
        Ok(())
    }

    /// The env's spaces: its planes flattened, one action per move (and `use`).
    pub fn spaces(&self) -> crate::envs::spaces::Spaces {
        let (obs_dim, n) = self.dims();
        crate::envs::spaces::Spaces { obs_dim, action: crate::envs::spaces::ActionSpace::Discrete(n), goal_dim: None }
    }

    /// Observation length and action count.
    pub fn dims(&self) -> (usize, usize) {
        let len = |planes: usize, n: usize, view: View| match view {
            View::Absolute => planes * n * n,
            // The agent's plane becomes the outside-the-grid plane.
            View::Egocentric => planes * (2 * n - 1) * (2 * n - 1),
        };
        match self {
            GridEnvConfig::GridworldApple(c) => (len(APPLE_PLANES, c.size, c.view), 5),
            GridEnvConfig::GridworldMines(c) => (len(MINES_PLANES, c.size, c.view), 4),
        }
    }
}

/// One step's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct GridStep {
    pub obs: Vec<f32>,
    pub reward: f64,
    /// The task is done.
    pub terminated: bool,
    /// The time limit ended the episode.
    pub truncated: bool,
    /// Scenario B: the agent stepped onto a mine.
    pub mine: bool,
}

fn moved((x, y): Pos, action: usize, n: usize) -> Pos {
    match action {
        0 => (x.saturating_sub(1), y),
        1 => ((x + 1).min(n - 1), y),
        2 => (x, y.saturating_sub(1)),
        3 => (x, (y + 1).min(n - 1)),
        _ => (x, y),
    }
}

fn manhattan(a: Pos, b: Pos) -> usize {
    a.0.abs_diff(b.0) + a.1.abs_diff(b.1)
}

/// Planes from the cells each plane marks: `marks[p]` for plane p ≥ 1
/// (`None`: the whole plane set); plane 0 is the agent (absolute) or the
/// outside of the grid (egocentric).
fn planes(n: usize, view: View, agent: Pos, marks: &[Option<Vec<Pos>>]) -> Vec<f32> {
    let planes = marks.len() + 1;
    match view {
        View::Absolute => {
            let mut o = vec![0.0f32; planes * n * n];
            o[agent.1 * n + agent.0] = 1.0;
            for (k, m) in marks.iter().enumerate() {
                let base = (k + 1) * n * n;
                match m {
                    Some(cells) => cells.iter().for_each(|&(x, y)| o[base + y * n + x] = 1.0),
                    None => o[base..base + n * n].fill(1.0),
                }
            }
            o
        }
        View::Egocentric => {
            let w = 2 * n - 1;
            let mut o = vec![0.0f32; planes * w * w];
            // Window cell (i, j) shows grid cell (agent.x + i − (n−1), agent.y + j − (n−1)).
            let at = |(x, y): Pos| (y + n - 1 - agent.1) * w + (x + n - 1 - agent.0);
            for j in 0..w {
                for i in 0..w {
                    let (gx, gy) = (
                        agent.0 as isize + i as isize - (n as isize - 1),
                        agent.1 as isize + j as isize - (n as isize - 1),
                    );
                    if gx < 0 || gy < 0 || gx >= n as isize || gy >= n as isize {
                        o[j * w + i] = 1.0;
                    }
                }
            }
            for (k, m) in marks.iter().enumerate() {
                let base = (k + 1) * w * w;
                match m {
                    Some(cells) => cells.iter().for_each(|&c| o[base + at(c)] = 1.0),
                    None => o[base..base + w * w].fill(1.0),
                }
            }
            o
        }
    }
}

/// A random cell not in `taken`.
fn free_cell(rng: &mut ChaCha8Rng, n: usize, taken: &[Pos]) -> Pos {
    loop {
        let c = (rng.gen_range(0..n), rng.gen_range(0..n));
        if !taken.contains(&c) {
            return c;
        }
    }
}

const APPLE_PLANES: usize = 5;
const MINES_PLANES: usize = 3;

/// Stages of scenario A.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Whole,
    Cut,
    Carried,
    Placed,
}

/// Either gridworld.
pub enum GridEnv {
    Apple(AppleWorld),
    Mines(MinesWorld),
}

impl GridEnv {
    pub fn new(cfg: &GridEnvConfig, mode: RewardMode, gamma: f64, seed: u64) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(seed);
        match cfg {
            GridEnvConfig::GridworldApple(c) => GridEnv::Apple(AppleWorld {
                cfg: c.clone(),
                mode,
                gamma,
                rng,
                agent: (0, 0),
                apple: (0, 0),
                plate: (0, 0),
                stage: Stage::Whole,
                t: 0,
                ended: true,
            }),
            GridEnvConfig::GridworldMines(c) => GridEnv::Mines(MinesWorld {
                cfg: c.clone(),
                mode,
                gamma,
                rng,
                agent: (0, 0),
                goal: (0, 0),
                mines: Vec::new(),
                t: 0,
                ended: true,
            }),
        }
    }

    /// The env's spaces: its config's ([`GridEnvConfig::spaces`]).
    pub fn spaces(&self) -> crate::envs::spaces::Spaces {
        match self {
            GridEnv::Apple(w) => GridEnvConfig::GridworldApple(w.cfg.clone()).spaces(),
            GridEnv::Mines(w) => GridEnvConfig::GridworldMines(w.cfg.clone()).spaces(),
        }
    }

    pub fn reset(&mut self) -> Vec<f32> {
        match self {
            GridEnv::Apple(e) => e.reset(),
            GridEnv::Mines(e) => e.reset(),
        }
    }

    pub fn step(&mut self, action: usize) -> Result<GridStep> {
        match self {
            GridEnv::Apple(e) => e.step(action),
            GridEnv::Mines(e) => e.step(action),
        }
    }

    /// Steps taken in this episode.
    pub fn t(&self) -> usize {
        match self {
            GridEnv::Apple(e) => e.t,
            GridEnv::Mines(e) => e.t,
        }
    }

    /// The grid as text, top row first: `A` agent, `@` apple, `%` slices,
    /// `P` plate, `*` carried slices (with the agent: `a`), `G` goal, `x` mine.
    pub fn render_text(&self) -> String {
        let (n, cell): (usize, Box<dyn Fn(Pos) -> char + '_>) = match self {
            GridEnv::Apple(e) => (e.cfg.size, Box::new(move |p| e.glyph(p))),
            GridEnv::Mines(e) => (e.cfg.size, Box::new(move |p| e.glyph(p))),
        };
        let mut out = String::new();
        for y in (0..n).rev() {
            out.extend((0..n).map(|x| cell((x, y))));
            out.push('\n');
        }
        out
    }

    /// The grid as an RGB frame (pixels, width, height), drawn from
    /// [`GridEnv::render_text`]'s glyphs: the agent blue (purple while it
    /// carries slices), apple red, slices orange, plate grey, placed slices
    /// and goal green, mines black, free cells white.
    pub fn render_rgb(&self) -> (Vec<u8>, usize, usize) {
        let rows: Vec<Vec<char>> = self.render_text().lines().map(|l| l.chars().collect()).collect();
        crate::envs::picture::grid_frame(&rows, |g| match g {
            'A' => [40, 90, 220],
            'a' => [130, 60, 200],
            '@' => [210, 40, 40],
            '%' => [240, 150, 40],
            'P' => [120, 120, 120],
            '*' | 'G' => [60, 170, 70],
            'x' => [25, 25, 25],
            _ => [245, 245, 245],
        })
    }
}

/// Scenario A.
pub struct AppleWorld {
    cfg: AppleConfig,
    mode: RewardMode,
    gamma: f64,
    rng: ChaCha8Rng,
    pub agent: Pos,
    pub apple: Pos,
    pub plate: Pos,
    pub stage: Stage,
    t: usize,
    ended: bool,
}

impl AppleWorld {
    fn reset(&mut self) -> Vec<f32> {
        let n = self.cfg.size;
        self.agent = (0, 0);
        self.apple = free_cell(&mut self.rng, n, &[self.agent]);
        self.plate = free_cell(&mut self.rng, n, &[self.agent, self.apple]);
        self.stage = Stage::Whole;
        (self.t, self.ended) = (0, false);
        self.obs()
    }

    /// Φ of the shaped reward (0 when sparse).
    fn potential(&self) -> f64 {
        if self.mode == RewardMode::Sparse {
            return 0.0;
        }
        let s = &self.cfg.shaping;
        let (done, target) = match self.stage {
            Stage::Whole => (0.0, self.apple),
            Stage::Cut => (1.0, self.apple),
            Stage::Carried => (2.0, self.plate),
            Stage::Placed => return 0.0,
        };
        s.subtask * done - s.distance * manhattan(self.agent, target) as f64 / (2 * self.cfg.size) as f64
    }

    fn step(&mut self, action: usize) -> Result<GridStep> {
        if action >= 5 {
            bail!("gridworld_apple action {action}: must be 0..4 (left, right, down, up, use)");
        }
        if self.ended {
            bail!("gridworld_apple stepped after its episode ended (reset first)");
        }
        let before = self.potential();
        if action < 4 {
            self.agent = moved(self.agent, action, self.cfg.size);
        } else {
            self.stage = match self.stage {
                Stage::Whole if self.agent == self.apple => Stage::Cut,
                Stage::Cut if self.agent == self.apple => Stage::Carried,
                Stage::Carried if self.agent == self.plate => Stage::Placed,
                s => s,
            };
        }
        self.t += 1;
        let terminated = self.stage == Stage::Placed;
        let truncated = !terminated && self.t >= self.cfg.max_steps;
        self.ended = terminated || truncated;
        let mut reward = f64::from(u8::from(terminated));
        if self.mode == RewardMode::Shaped {
            // Φ(terminal) = 0; a truncated state keeps its Φ (the DQN bootstraps there).
            let after = if terminated { 0.0 } else { self.potential() };
            reward += self.gamma * after - before - self.cfg.shaping.step_penalty;
        }
        Ok(GridStep { obs: self.obs(), reward, terminated, truncated, mine: false })
    }

    /// Planes: agent (or outside), whole apple, slices on the ground, plate, slices carried (all cells).
    fn obs(&self) -> Vec<f32> {
        let on = |c: bool, p: Pos| Some(if c { vec![p] } else { vec![] });
        let carried = if self.stage == Stage::Carried { None } else { Some(vec![]) };
        let marks = [
            on(self.stage == Stage::Whole, self.apple),
            on(self.stage == Stage::Cut, self.apple),
            on(true, self.plate),
            carried,
        ];
        planes(self.cfg.size, self.cfg.view, self.agent, &marks)
    }

    fn glyph(&self, p: Pos) -> char {
        if p == self.agent {
            return if self.stage == Stage::Carried { 'a' } else { 'A' };
        }
        match (p == self.apple, p == self.plate, self.stage) {
            (true, _, Stage::Whole) => '@',
            (true, _, Stage::Cut) => '%',
            (_, true, Stage::Placed) => '*',
            (_, true, _) => 'P',
            _ => '.',
        }
    }
}

/// Scenario B.
pub struct MinesWorld {
    cfg: MinesConfig,
    mode: RewardMode,
    gamma: f64,
    rng: ChaCha8Rng,
    pub agent: Pos,
    pub goal: Pos,
    pub mines: Vec<Pos>,
    t: usize,
    ended: bool,
}

impl MinesWorld {
    fn reset(&mut self) -> Vec<f32> {
        let n = self.cfg.size;
        self.agent = (0, 0);
        self.goal = free_cell(&mut self.rng, n, &[self.agent]);
        let (lo, hi) = mine_count_range(n);
        let k = self.rng.gen_range(lo..=hi);
        self.mines.clear();
        for _ in 0..k {
            let mut taken = vec![self.agent, self.goal];
            taken.extend(&self.mines);
            let m = free_cell(&mut self.rng, n, &taken);
            self.mines.push(m);
        }
        (self.t, self.ended) = (0, false);
        self.obs()
    }

    fn potential(&self) -> f64 {
        if self.mode == RewardMode::Sparse {
            return 0.0;
        }
        -self.cfg.shaping.distance * manhattan(self.agent, self.goal) as f64 / (2 * self.cfg.size) as f64
    }

    fn step(&mut self, action: usize) -> Result<GridStep> {
        if action >= 4 {
            bail!("gridworld_mines action {action}: must be 0..3 (left, right, down, up)");
        }
        if self.ended {
            bail!("gridworld_mines stepped after its episode ended (reset first)");
        }
        let before = self.potential();
        self.agent = moved(self.agent, action, self.cfg.size);
        self.t += 1;
        let mine = self.mines.contains(&self.agent);
        let terminated = self.agent == self.goal;
        let truncated = !terminated && self.t >= self.cfg.max_steps;
        self.ended = terminated || truncated;
        let mut reward = f64::from(u8::from(terminated));
        if self.mode == RewardMode::Shaped {
            let s = &self.cfg.shaping;
            let after = if terminated { 0.0 } else { self.potential() };
            reward += self.gamma * after - before - s.step_penalty - s.mine_penalty * f64::from(u8::from(mine));
        }
        Ok(GridStep { obs: self.obs(), reward, terminated, truncated, mine })
    }

    /// Planes: agent (or outside), goal, mines.
    fn obs(&self) -> Vec<f32> {
        planes(self.cfg.size, self.cfg.view, self.agent, &[Some(vec![self.goal]), Some(self.mines.clone())])
    }

    fn glyph(&self, p: Pos) -> char {
        if p == self.agent {
            'A'
        } else if p == self.goal {
            'G'
        } else if self.mines.contains(&p) {
            'x'
        } else {
            '.'
        }
    }

    /// Mines on a shortest path that ignores them (right along the bottom row
    /// first, then up the goal's column): the baseline the learned policy is
    /// compared with.
    pub fn baseline_mines(&self) -> usize {
        let (gx, gy) = self.goal;
        let path = (1..=gx).map(|x| (x, 0)).chain((1..=gy).map(|y| (gx, y)));
        path.filter(|c| self.mines.contains(c)).count()
    }
}
