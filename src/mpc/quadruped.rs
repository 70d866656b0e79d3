//! Quadruped walking a circle (CS224R 2025 Problem 1.1) on dm-control's
//! `suite/quadruped.xml` (12 filtered position actuators, 4 legs).
//!
//! The handout's r = −w0·r_height − w1·r_pos(w2, w3) + c, as costs; `cost.w`
//! holds its four numbers:
//! - w0 weights `height`: torso height over the mean toe height − `height_target`;
//! - w1 weights `position`: torso (x, y) − goal (x, y);
//! - w2 is the goal's speed (m/s) and w3 its turn rate (rad/s, w3 < 0 clockwise):
//!   the goal starts at the torso, heading the way the torso faces, and moves
//!   on a circle of radius w2/|w3| (a line when w3 = 0); it is a function of
//!   time, so every rollout sees where it will be;
//! - `cost.c` weights the c terms: `upright` (the torso's z axis, x and y
//!   parts), `heading` (torso x axis − the goal's direction, in the plane),
//!   `posture` (the 16 leg joints − their model defaults), `effort` (controls),
//!   `angvel` (the torso's angular velocity).
//!
//! dm-control's walk tasks strip the ball, walls and terrain from this XML;
//! here the ball's and the terrain's contacts are turned off instead, and the
//! ball, parked at the goal every planning step, marks it in the video.
//! The sensors (20 rangefinders, none read) are disabled.

use super::norm::Norm;
use super::task::{Costs, End, Task, Term};
use super::CostConfig;
use crate::error::ConfigError;
use crate::logging::Cell;
use crate::sim::{Data, Model};
use anyhow::Result;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// `task.quadruped.*`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuadrupedParams {
    /// Target torso height over the mean toe height (m).
    pub height_target: f64,
    /// The quadruped has fallen when its torso centre is below this height (m)
    /// or its torso is upside down.
    pub fall_height: f64,
    /// Start: each leg joint moved by U(±init_noise) rad from its default.
    pub init_noise: f64,
    /// Seconds it stands with zero controls before planning starts.
    pub settle: f64,
    /// Height of the ball that marks the goal in the video (m).
    pub marker_height: f64,
    /// The bar: mean tracking error below this (m), upright throughout.
    pub bar_tracking: f64,
}

impl QuadrupedParams {
    pub fn validate(&self) -> Result<(), ConfigError> {
        use crate::error::within;
        within("task.quadruped.height_target", self.height_target, "(0, inf)")?;
        within("task.quadruped.fall_height", self.fall_height, "[0, inf)")?;
        within("task.quadruped.init_noise", self.init_noise, "[0, 0.5]")?;
        within("task.quadruped.settle", self.settle, "[0, inf)")?;
        within("task.quadruped.bar_tracking", self.bar_tracking, "(0, inf)")?;
        Ok(())
    }
}

/// The terms `cost.w` weights (w0, w1); w2, w3 move the goal.
pub const W_TERMS: [&str; 2] = ["height", "position"];
/// The terms `cost.c` weights.
pub const C_TERMS: [&str; 5] = ["upright", "heading", "posture", "effort", "angvel"];

const LEGS: [&str; 4] = ["front_left", "front_right", "back_right", "back_left"];
const JOINTS: [&str; 4] = ["yaw", "pitch", "knee", "ankle"];

pub struct Quadruped {
    model: Arc<Model>,
    p: QuadrupedParams,
    costs: Costs,
    torso: usize,
    toes: [usize; 4],
    /// qpos addresses of the 16 leg joints.
    legs: Vec<usize>,
    ball_q: usize,
    ball_v: usize,
    speed: f64,
    turn: f64,
    /// Goal start (x, y) and heading (rad), set at reset.
    start: [f64; 3],
}

impl Quadruped {
    pub fn new(model_path: &std::path::Path, p: &QuadrupedParams, cost: &CostConfig) -> Result<Quadruped> {
        let mut m = Model::from_xml(crate::sim::resolve_path(model_path))?;
        m.disable_sensors();
        for g in ["ball", "terrain"] {
            let id = m.geom_id(g)?;
            m.geom_disable_contacts(id);
        }
        let model = Arc::new(m);
        let mut toes = [0; 4];
        for (t, leg) in toes.iter_mut().zip(LEGS) {
            *t = model.body_id(&format!("toe_{leg}"))?;
        }
        let mut legs = Vec::new();
        for leg in LEGS {
            for j in JOINTS {
                legs.push(model.jnt_qposadr(model.joint_id(&format!("{j}_{leg}"))?));
            }
        }
        let ball = model.joint_id("ball_root")?;
        let dims = [1, 2, 2, 2, legs.len(), model.nu(), 3];
        let names = [W_TERMS[0], W_TERMS[1], C_TERMS[0], C_TERMS[1], C_TERMS[2], C_TERMS[3], C_TERMS[4]];
        let weights = [cost.w[0], cost.w[1], cost.c[0], cost.c[1], cost.c[2], cost.c[3], cost.c[4]];
        let terms = (0..7)
            .map(|k| Term {
                name: names[k],
                dim: dims[k],
                weight: weights[k],
                norm: Norm::new(cost.norm[k], cost.p[k]),
            })
            .collect();
        Ok(Quadruped {
            torso: model.body_id("torso")?,
            ball_q: model.jnt_qposadr(ball),
            ball_v: model.jnt_dofadr(ball),
            model,
            p: p.clone(),
            costs: Costs { terms },
            toes,
            legs,
            speed: cost.w[2],
            turn: cost.w[3],
            start: [0.0; 3],
        })
    }

    /// The goal's (x, y) and heading at time t.
    pub fn goal(&self, t: f64) -> [f64; 3] {
        let [x0, y0, h0] = self.start;
        let h = h0 + self.turn * t;
        if self.turn.abs() < 1e-9 {
            return [x0 + self.speed * t * h0.cos(), y0 + self.speed * t * h0.sin(), h];
        }
        let r = self.speed / self.turn;
        [x0 + r * (h.sin() - h0.sin()), y0 + r * (h0.cos() - h.cos()), h]
    }

    fn height_over_feet(&self, d: &Data) -> f64 {
        let feet: f64 = self.toes.iter().map(|&b| d.xpos(b)[2]).sum::<f64>() / 4.0;
        d.xpos(self.torso)[2] - feet
    }

    fn tracking(&self, d: &Data) -> f64 {
        let (x, g) = (d.xpos(self.torso), self.goal(d.time()));
        ((x[0] - g[0]).powi(2) + (x[1] - g[1]).powi(2)).sqrt()
    }
}

impl Task for Quadruped {
    fn name(&self) -> &'static str {
        "quadruped"
    }
    fn model(&self) -> &Arc<Model> {
        &self.model
    }
    fn costs(&self) -> &Costs {
        &self.costs
    }

    fn residual(&self, d: &Data, r: &mut [f64]) {
        let (x, m) = (d.xpos(self.torso), d.xmat(self.torso));
        let g = self.goal(d.time());
        r[0] = self.height_over_feet(d) - self.p.height_target;
        r[1] = x[0] - g[0];
        r[2] = x[1] - g[1];
        // z axis of the torso = third column of xmat; x axis = first column.
        r[3] = m[2];
        r[4] = m[5];
        r[5] = m[0] - g[2].cos();
        r[6] = m[3] - g[2].sin();
        // Leg joints against their defaults (qpos0 = 0 for every hinge of this model).
        let q = d.qpos();
        let mut k = 7;
        for &a in &self.legs {
            r[k] = q[a];
            k += 1;
        }
        let nu = self.model.nu();
        r[k..k + nu].copy_from_slice(d.ctrl());
        k += nu;
        r[k..k + 3].copy_from_slice(&d.qvel()[3..6]);
    }

    fn home_ctrl(&self) -> Vec<f64> {
        vec![0.0; self.model.nu()]
    }

    fn reset(&mut self, d: &mut Data, rng: &mut ChaCha8Rng) -> Result<()> {
        d.reset()?;
        for &a in &self.legs {
            if self.p.init_noise > 0.0 {
                d.qpos_mut()[a] += rng.gen_range(-self.p.init_noise..=self.p.init_noise);
            }
        }
        self.start = [0.0, 0.0, 0.0];
        self.prepare(d);
        d.forward()?;
        let dt = self.model.timestep();
        for _ in 0..(self.p.settle / dt).round() as usize {
            self.prepare(d);
            d.step()?;
        }
        d.set_time(0.0);
        let (x, m) = (d.xpos(self.torso), d.xmat(self.torso));
        self.start = [x[0], x[1], m[3].atan2(m[0])];
        self.prepare(d);
        d.forward()?;
        Ok(())
    }

    fn prepare(&self, d: &mut Data) {
        let g = self.goal(d.time());
        let pose = [g[0], g[1], self.p.marker_height, 1.0, 0.0, 0.0, 0.0];
        d.qpos_mut()[self.ball_q..self.ball_q + 7].copy_from_slice(&pose);
        d.qvel_mut()[self.ball_v..self.ball_v + 6].fill(0.0);
    }

    fn metric_names(&self) -> &'static [&'static str] {
        &["tracking_error", "height_over_feet", "upright", "torso_x", "torso_y", "goal_x", "goal_y"]
    }

    fn metrics(&self, d: &Data) -> Vec<f64> {
        let (x, m) = (d.xpos(self.torso), d.xmat(self.torso));
        let g = self.goal(d.time());
        vec![self.tracking(d), self.height_over_feet(d), m[8], x[0], x[1], g[0], g[1]]
    }

    fn ended(&self, d: &Data) -> Option<End> {
        let (x, m) = (d.xpos(self.torso), d.xmat(self.torso));
        (x[2] < self.p.fall_height || m[8] < 0.0).then_some(End::Fell)
    }

    fn summary(
        &self,
        times: &[f64],
        metrics: &[Vec<f64>],
        end: Option<End>,
        duration: f64,
    ) -> Vec<(&'static str, Cell)> {
        let n = metrics.len().max(1) as f64;
        let err: Vec<f64> = metrics.iter().map(|m| m[0]).collect();
        let mean = err.iter().sum::<f64>() / n;
        let max = err.iter().copied().fold(0.0, f64::max);
        let fell = end == Some(End::Fell);
        let upright_s = if fell { times.last().copied().unwrap_or(0.0) } else { duration };
        let min_up = metrics.iter().map(|m| m[2]).fold(1.0, f64::min);
        let success = !fell && mean < self.p.bar_tracking;
        vec![
            ("episode_success", Cell::from(success)),
            ("mean_tracking_error", Cell::from(mean)),
            ("max_tracking_error", Cell::from(max)),
            ("final_tracking_error", Cell::from(err.last().copied().unwrap_or(f64::NAN))),
            ("falls", Cell::from(usize::from(fell))),
            ("time_upright", Cell::from(upright_s)),
            ("min_upright", Cell::from(min_up)),
            ("goal_path_length", Cell::from(self.speed.abs() * times.last().copied().unwrap_or(0.0))),
        ]
    }
}
