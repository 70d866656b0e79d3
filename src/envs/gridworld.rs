//! The CS224R HW2 Problem 1 gridworld: a `width × height` grid, a start cell
//! and two terminal goals. Moving off the grid leaves the agent in place and
//! still pays the step reward.

use serde::{Deserialize, Serialize};

/// Actions, in table-column order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Left,
    Right,
    Down,
    Up,
}

impl Action {
    pub const ALL: [Action; 4] = [Action::Left, Action::Right, Action::Down, Action::Up];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn from_index(i: usize) -> Action {
        Action::ALL[i]
    }

    pub fn name(self) -> &'static str {
        match self {
            Action::Left => "left",
            Action::Right => "right",
            Action::Down => "down",
            Action::Up => "up",
        }
    }

    pub fn arrow(self) -> char {
        match self {
            Action::Left => '←',
            Action::Right => '→',
            Action::Down => '↓',
            Action::Up => '↑',
        }
    }
}

/// Grid geometry (config `grid.*`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GridConfig {
    pub width: i32,
    pub height: i32,
    pub start: [i32; 2],
    pub goal_1: [i32; 2],
    pub goal_2: [i32; 2],
}

/// Rewards of one scenario: `r(s,a,s') = r_step + R1·[s'=goal_1] + R2·[s'=goal_2]`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Rewards {
    pub r_step: f64,
    pub r_goal_1: f64,
    pub r_goal_2: f64,
}

/// How a step (or an episode) ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Goal1,
    Goal2,
    Timeout,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Goal1 => "goal_1",
            Outcome::Goal2 => "goal_2",
            Outcome::Timeout => "timeout",
        }
    }
}

/// The grid world with one scenario's rewards.
#[derive(Debug, Clone)]
pub struct Gridworld {
    pub grid: GridConfig,
    pub rewards: Rewards,
}

/// A cell `(x, y)`; `y` grows upwards.
pub type Cell = (i32, i32);

impl Gridworld {
    /// Check the geometry; errors name the bad field.
    pub fn new(grid: GridConfig, rewards: Rewards) -> anyhow::Result<Self> {
        anyhow::ensure!(grid.width >= 1 && grid.height >= 1, "grid.width and grid.height must be ≥ 1");
        for (name, c) in [("start", grid.start), ("goal_1", grid.goal_1), ("goal_2", grid.goal_2)] {
            anyhow::ensure!(
                (0..grid.width).contains(&c[0]) && (0..grid.height).contains(&c[1]),
                "grid.{name} = {c:?} is outside the {}x{} grid",
                grid.width,
                grid.height
            );
        }
        anyhow::ensure!(grid.start != grid.goal_1 && grid.start != grid.goal_2, "grid.start is a goal");
        Ok(Gridworld { grid, rewards })
    }

    pub fn num_states(&self) -> usize {
        (self.grid.width * self.grid.height) as usize
    }

    pub fn start(&self) -> Cell {
        (self.grid.start[0], self.grid.start[1])
    }

    /// Row-major state index of a cell.
    pub fn index(&self, c: Cell) -> usize {
        (c.1 * self.grid.width + c.0) as usize
    }

    /// The goal a cell is, if any.
    pub fn goal_at(&self, c: Cell) -> Option<Outcome> {
        if c == (self.grid.goal_1[0], self.grid.goal_1[1]) {
            Some(Outcome::Goal1)
        } else if c == (self.grid.goal_2[0], self.grid.goal_2[1]) {
            Some(Outcome::Goal2)
        } else {
            None
        }
    }

    /// Deterministic transition: next cell, reward, and the goal reached (terminal).
    pub fn step(&self, c: Cell, a: Action) -> (Cell, f64, Option<Outcome>) {
        let (dx, dy) = match a {
            Action::Left => (-1, 0),
            Action::Right => (1, 0),
            Action::Down => (0, -1),
            Action::Up => (0, 1),
        };
        let nx = (c.0 + dx).clamp(0, self.grid.width - 1);
        let ny = (c.1 + dy).clamp(0, self.grid.height - 1);
        let next = (nx, ny);
        let goal = self.goal_at(next);
        let bonus = match goal {
            Some(Outcome::Goal1) => self.rewards.r_goal_1,
            Some(Outcome::Goal2) => self.rewards.r_goal_2,
            _ => 0.0,
        };
        (next, self.rewards.r_step + bonus, goal)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world() -> Gridworld {
        let grid = GridConfig { width: 5, height: 4, start: [0, 0], goal_1: [4, 3], goal_2: [4, 0] };
        Gridworld::new(grid, Rewards { r_step: -1.0, r_goal_1: 10.0, r_goal_2: 5.0 }).unwrap()
    }

    #[test]
    fn walls_clamp_and_pay_step() {
        let w = world();
        assert_eq!(w.step((0, 0), Action::Left), ((0, 0), -1.0, None));
        assert_eq!(w.step((0, 0), Action::Down), ((0, 0), -1.0, None));
        assert_eq!(w.step((0, 3), Action::Up), ((0, 3), -1.0, None));
    }

    #[test]
    fn goals_pay_bonus_plus_step() {
        let w = world();
        assert_eq!(w.step((3, 0), Action::Right), ((4, 0), 4.0, Some(Outcome::Goal2)));
        assert_eq!(w.step((4, 2), Action::Up), ((4, 3), 9.0, Some(Outcome::Goal1)));
    }

    #[test]
    fn bad_geometry_is_an_error() {
        let grid = GridConfig { width: 5, height: 4, start: [0, 0], goal_1: [5, 3], goal_2: [4, 0] };
        let e = Gridworld::new(grid, Rewards { r_step: -1.0, r_goal_1: 1.0, r_goal_2: 1.0 }).unwrap_err();
        assert!(e.to_string().contains("goal_1"));
    }
}
