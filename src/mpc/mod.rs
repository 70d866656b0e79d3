//! Predictive-sampling MPC with designed rewards (CS224R 2025 Problem 1):
//! MuJoCo MPC's Sampling planner, native and headless, on MuJoCo 2.2.2.
//!
//! - [`planner`]: the planner (spline knots, noisy candidates, parallel rollouts, argmin).
//! - [`spline`], [`norm`]: its control splines and MJPC's cost norms.
//! - [`task`]: what a task provides; [`hand`] and [`quadruped`], the course's two tasks.
//! - [`job`]: `hammerlab --config mpc task=hand|quadruped`, its logs and video.
//!
//! Config: `cfgs/mpc.yaml` with the `task` group (`cfgs/task/hand.yaml`,
//! `cfgs/task/quadruped.yaml`) holding each task's planner and cost values
//! under `task.planner` and `task.cost`; the top-level `planner.*`, `cost.*`
//! and `duration` are null (the task's value) unless set on the command line,
//! so `cost.w=[20,3,10,1] planner.horizon=2.5` overrides either task.

pub mod hand;
pub mod job;
pub mod norm;
pub mod planner;
pub mod quadruped;
pub mod spline;
pub mod task;

use crate::error::{require, within, ConfigError};
use crate::harness::JobConfig;
use crate::sim::render::RenderConfig;
use norm::{Norm, NormKind};
use planner::PlannerConfig;
use serde::{Deserialize, Serialize};
use spline::Interpolation;
use std::path::PathBuf;
use task::Task;

/// The two tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskName {
    Hand,
    Quadruped,
}

/// `cost.*`: the handout's four numbers and the norms of the cost terms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostConfig {
    /// The handout's w0..w3: hand, the four terms' weights; quadruped, the
    /// height and position weights, the goal's speed (m/s) and turn rate (rad/s).
    pub w: Vec<f64>,
    /// Weights of the other terms (the handout's c; quadruped: upright,
    /// heading, posture, effort, angular velocity; hand: none).
    pub c: Vec<f64>,
    /// The norm of each cost term, in term order.
    pub norm: Vec<NormKind>,
    /// Each norm's parameter p (unused by quadratic).
    pub p: Vec<f64>,
}

/// `task.*` (one file of the `task` group).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    pub name: TaskName,
    /// The MJCF scene (fetched by `make deps`).
    pub model: PathBuf,
    /// Simulated seconds of a run.
    pub duration: f64,
    pub planner: PlannerConfig,
    pub cost: CostConfig,
    pub render: RenderConfig,
    #[serde(default)]
    pub hand: Option<hand::HandParams>,
    #[serde(default)]
    pub quadruped: Option<quadruped::QuadrupedParams>,
}

/// `planner.*` at the top level: each null keeps `task.planner`'s value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerOverrides {
    pub samples: Option<usize>,
    pub knots: Option<usize>,
    pub interpolation: Option<Interpolation>,
    pub sigma: Option<f64>,
    pub horizon: Option<f64>,
    pub agent_dt: Option<f64>,
    pub threads: Option<usize>,
}

/// `cost.*` at the top level: each null keeps `task.cost`'s value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostOverrides {
    pub w: Option<Vec<f64>>,
    pub c: Option<Vec<f64>>,
    pub norm: Option<Vec<NormKind>>,
    pub p: Option<Vec<f64>>,
}

/// `cfgs/mpc.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcConfig {
    pub job: String,
    /// Fixes the planner's noise and the start state.
    pub seed: u64,
    pub task: TaskConfig,
    /// Simulated seconds; null: `task.duration`.
    pub duration: Option<f64>,
    pub planner: PlannerOverrides,
    pub cost: CostOverrides,
    /// Write `videos/mpc.mp4` (offscreen renderer, `task.render`).
    pub save_video: bool,
    /// Frames per simulated second of the video (played at that rate: real time).
    pub video_fps: u32,
}

/// The values a run uses: the task's, with the top-level overrides applied.
#[derive(Debug, Clone, PartialEq)]
pub struct Resolved {
    pub duration: f64,
    pub planner: PlannerConfig,
    pub cost: CostConfig,
}

impl MpcConfig {
    pub fn resolved(&self) -> Resolved {
        let (t, o) = (&self.task.planner, &self.planner);
        let planner = PlannerConfig {
            samples: o.samples.unwrap_or(t.samples),
            knots: o.knots.unwrap_or(t.knots),
            interpolation: o.interpolation.unwrap_or(t.interpolation),
            sigma: o.sigma.unwrap_or(t.sigma),
            horizon: o.horizon.unwrap_or(t.horizon),
            agent_dt: o.agent_dt.unwrap_or(t.agent_dt),
            threads: o.threads.unwrap_or(t.threads),
        };
        let (t, o) = (&self.task.cost, &self.cost);
        let cost = CostConfig {
            w: o.w.clone().unwrap_or_else(|| t.w.clone()),
            c: o.c.clone().unwrap_or_else(|| t.c.clone()),
            norm: o.norm.clone().unwrap_or_else(|| t.norm.clone()),
            p: o.p.clone().unwrap_or_else(|| t.p.clone()),
        };
        Resolved { duration: self.duration.unwrap_or(self.task.duration), planner, cost }
    }

    /// The task, a `Data` for it, reset to this seed's initial state (the
    /// `init` stream): where the job, `bench mpc` and the tests start.
    pub fn start(&self) -> anyhow::Result<(Box<dyn Task>, crate::sim::Data)> {
        use rand::SeedableRng;
        let mut task = self.build_task()?;
        let mut data = crate::sim::Data::new(task.model())?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(crate::seeding::derive(self.seed, "init", 0));
        task.reset(&mut data, &mut rng)?;
        Ok((task, data))
    }

    /// The planner's noise generator for this seed (the `planner` stream).
    pub fn planner_rng(&self) -> rand_chacha::ChaCha8Rng {
        use rand::SeedableRng;
        rand_chacha::ChaCha8Rng::seed_from_u64(crate::seeding::derive(self.seed, "planner", 0))
    }

    /// The task this config names, its model loaded.
    pub fn build_task(&self) -> anyhow::Result<Box<dyn Task>> {
        let r = self.resolved();
        let t = &self.task;
        Ok(match t.name {
            TaskName::Hand => Box::new(hand::Hand::new(&t.model, t.hand.as_ref().expect("validated"), &r.cost)?),
            TaskName::Quadruped => {
                Box::new(quadruped::Quadruped::new(&t.model, t.quadruped.as_ref().expect("validated"), &r.cost)?)
            }
        })
    }
}

/// Checks that `cost` has the lengths and values a task needs: `nw` numbers
/// in `w` of which the first `nw_terms` are weights, `nc` weights in `c`, one
/// norm and p per term (`nw_terms + nc` terms). `key(field)` names the key.
fn check_cost(
    cost: &CostConfig,
    key: &dyn Fn(&str) -> String,
    nw: usize,
    nw_terms: usize,
    nc: usize,
) -> Result<(), ConfigError> {
    let need = |k: &str, have: usize, want: usize| {
        require(have == want, &key(k), &format!("must have {want} entries (has {have})"))
    };
    need("w", cost.w.len(), nw)?;
    need("c", cost.c.len(), nc)?;
    need("norm", cost.norm.len(), nw_terms + nc)?;
    need("p", cost.p.len(), nw_terms + nc)?;
    for (i, w) in cost.w.iter().enumerate() {
        require(w.is_finite(), &key("w"), &format!("entry {i} must be finite"))?;
        require(
            i >= nw_terms || *w >= 0.0,
            &key("w"),
            &format!("entry {i} is a weight: must be ≥ 0 (a cost, not a reward)"),
        )?;
    }
    for (i, w) in cost.c.iter().enumerate() {
        require(w.is_finite() && *w >= 0.0, &key("c"), &format!("entry {i} must be a finite weight ≥ 0"))?;
    }
    for (i, (&k, &p)) in cost.norm.iter().zip(&cost.p).enumerate() {
        require(Norm::param_ok(k, p), &key("p"), &format!("entry {i} is not a valid parameter of {k:?}"))?;
    }
    Ok(())
}

impl JobConfig for MpcConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        let r = self.resolved();
        within("seed", self.seed as f64, "[0, inf)")?;
        // Simulated seconds; named where it was set.
        within(if self.duration.is_some() { "duration" } else { "task.duration" }, r.duration, "(0, 3600]")?;
        within("video_fps", self.video_fps as f64, "[1, 240]")?;
        self.task.render.validate("task.render")?;
        // An error names the top-level key when it was set there, else the task's.
        let o = &self.planner;
        let set = |f: &str| match f {
            "samples" => o.samples.is_some(),
            "knots" => o.knots.is_some(),
            "interpolation" => o.interpolation.is_some(),
            "sigma" => o.sigma.is_some(),
            "horizon" => o.horizon.is_some(),
            "agent_dt" => o.agent_dt.is_some(),
            _ => o.threads.is_some(),
        };
        r.planner.validate(|f| if set(f) { format!("planner.{f}") } else { format!("task.planner.{f}") })?;
        let c = &self.cost;
        let set = |f: &str| match f {
            "w" => c.w.is_some(),
            "c" => c.c.is_some(),
            "norm" => c.norm.is_some(),
            _ => c.p.is_some(),
        };
        let key = |f: &str| if set(f) { format!("cost.{f}") } else { format!("task.cost.{f}") };
        match self.task.name {
            TaskName::Hand => {
                let p = self
                    .task
                    .hand
                    .as_ref()
                    .ok_or_else(|| ConfigError::at("task.hand", "missing (task.name is hand)"))?;
                p.validate()?;
                check_cost(&r.cost, &key, 4, 4, 0)?;
            }
            TaskName::Quadruped => {
                let p = self
                    .task
                    .quadruped
                    .as_ref()
                    .ok_or_else(|| ConfigError::at("task.quadruped", "missing (task.name is quadruped)"))?;
                p.validate()?;
                check_cost(&r.cost, &key, 4, 2, quadruped::C_TERMS.len())?;
            }
        }
        Ok(())
    }
}
