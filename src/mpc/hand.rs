//! In-hand manipulation (CS224R 2025 Problem 1.2) on Gymnasium-Robotics'
//! Shadow hand (`hand/manipulate_block.xml`, 20 position actuators).
//!
//! The course's four terms, `cost.w = [w0, w1, w2, w3]`:
//! 0. `cube_pos`: cube centre − the palm point (a point fixed in the palm
//!    body's frame, where the cube rests), 3 numbers (MJPC: L22, p 0.02);
//! 1. `cube_ori`: the rotation from the cube's orientation to the goal
//!    (axis · angle, MJPC's `mju_subQuat`), 3 numbers;
//! 2. `cube_vel`: the cube's linear velocity, 3 numbers;
//! 3. `actuation`: the 20 actuator forces.
//!
//! The goal is the start orientation turned by `goal_angle_deg` about the
//! world axis `goal_axis`; it is drawn as the translucent `target` cube
//! (contacts off) at `marker_offset` from the palm point. The episode ends
//! when the cube centre falls `drop_below` under the palm point (the
//! course's "the episode terminates when the cube falls").

use super::norm::Norm;
use super::task::{axis_angle, mat_vec, quat_diff, quat_mul, Costs, End, Task, Term};
use super::CostConfig;
use crate::error::{require, ConfigError};
use crate::logging::Cell;
use crate::sim::{Data, Model};
use anyhow::Result;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// `task.hand.*`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandParams {
    /// The point the cube is held at, in the palm body's frame (m).
    pub palm_offset: [f64; 3],
    /// World axis of the goal rotation.
    pub goal_axis: [f64; 3],
    /// Angle of the goal rotation from the start orientation (degrees).
    pub goal_angle_deg: f64,
    /// The cube is dropped when its centre is this far below the palm point (m).
    pub drop_below: f64,
    /// Start: the cube's x and y moved by U(±init_noise) m, its yaw by U(±init_yaw_deg).
    pub init_noise: f64,
    pub init_yaw_deg: f64,
    /// Seconds the hand holds its home controls before planning starts (the cube settles).
    pub settle: f64,
    /// Where the goal cube is drawn, from the palm point (m, world frame).
    pub marker_offset: [f64; 3],
    /// The bar: orientation error below `bar_deg` within `bar_time` s, cube in hand.
    pub bar_deg: f64,
    pub bar_time: f64,
}

impl HandParams {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let n = self.goal_axis.iter().map(|v| v * v).sum::<f64>();
        require(n.is_finite() && n > 0.0, "task.hand.goal_axis", "must be a non-zero vector")?;
        use crate::error::within;
        within("task.hand.goal_angle_deg", self.goal_angle_deg, "(-inf, inf)")?;
        within("task.hand.drop_below", self.drop_below, "(0, inf)")?;
        within("task.hand.init_noise", self.init_noise, "[0, 0.02]")?;
        within("task.hand.init_yaw_deg", self.init_yaw_deg, "[0, 180]")?;
        within("task.hand.settle", self.settle, "[0, inf)")?;
        within("task.hand.bar_deg", self.bar_deg, "(0, inf)")?;
        within("task.hand.bar_time", self.bar_time, "(0, inf)")?;
        Ok(())
    }
}

/// Names of the cost terms, in `cost.w` order.
pub const TERMS: [&str; 4] = ["cube_pos", "cube_ori", "cube_vel", "actuation"];

pub struct Hand {
    model: Arc<Model>,
    p: HandParams,
    costs: Costs,
    palm: usize,
    cube: usize,
    /// qpos / qvel addresses of the cube's and the goal marker's free joints.
    cube_q: usize,
    cube_v: usize,
    marker_q: usize,
    marker_v: usize,
    goal: [f64; 4],
}

impl Hand {
    pub fn new(model_path: &std::path::Path, p: &HandParams, cost: &CostConfig) -> Result<Hand> {
        let mut m = Model::from_xml(crate::sim::resolve_path(model_path))?;
        m.disable_sensors();
        let model = Arc::new(m);
        let (palm, cube) = (model.body_id("robot0:palm")?, model.body_id("object")?);
        let (cj, mj) = (model.joint_id("object:joint")?, model.joint_id("target:joint")?);
        let nu = model.nu();
        let dims = [3, 3, 3, nu];
        let terms = (0..4)
            .map(|k| Term { name: TERMS[k], dim: dims[k], weight: cost.w[k], norm: Norm::new(cost.norm[k], cost.p[k]) })
            .collect();
        Ok(Hand {
            cube_q: model.jnt_qposadr(cj),
            cube_v: model.jnt_dofadr(cj),
            marker_q: model.jnt_qposadr(mj),
            marker_v: model.jnt_dofadr(mj),
            model,
            p: p.clone(),
            costs: Costs { terms },
            palm,
            cube,
            goal: [1.0, 0.0, 0.0, 0.0],
        })
    }

    /// The palm point in world coordinates.
    fn palm_point(&self, d: &Data) -> [f64; 3] {
        let (x, r) = (d.xpos(self.palm), d.xmat(self.palm));
        let o = mat_vec(&r, self.p.palm_offset);
        [x[0] + o[0], x[1] + o[1], x[2] + o[2]]
    }

    fn ori_error(&self, d: &Data) -> [f64; 3] {
        quat_diff(self.goal, d.xquat(self.cube))
    }
}

fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

impl Task for Hand {
    fn name(&self) -> &'static str {
        "hand"
    }
    fn model(&self) -> &Arc<Model> {
        &self.model
    }
    fn costs(&self) -> &Costs {
        &self.costs
    }

    fn residual(&self, d: &Data, r: &mut [f64]) {
        let (c, p) = (d.xpos(self.cube), self.palm_point(d));
        r[0..3].copy_from_slice(&[c[0] - p[0], c[1] - p[1], c[2] - p[2]]);
        r[3..6].copy_from_slice(&self.ori_error(d));
        r[6..9].copy_from_slice(&d.qvel()[self.cube_v..self.cube_v + 3]);
        r[9..].copy_from_slice(d.actuator_force());
    }

    /// The middle of every actuator's ctrlrange (fingers half bent; the cube rests on the palm).
    fn home_ctrl(&self) -> Vec<f64> {
        (0..self.model.nu()).map(|i| self.model.ctrlrange(i).map_or(0.0, |(a, b)| 0.5 * (a + b))).collect()
    }

    fn reset(&mut self, d: &mut Data, rng: &mut ChaCha8Rng) -> Result<()> {
        d.reset()?;
        let q = &mut d.qpos_mut()[self.cube_q..self.cube_q + 7];
        if self.p.init_noise > 0.0 {
            q[0] += rng.gen_range(-self.p.init_noise..=self.p.init_noise);
            q[1] += rng.gen_range(-self.p.init_noise..=self.p.init_noise);
        }
        let yaw =
            if self.p.init_yaw_deg > 0.0 { rng.gen_range(-self.p.init_yaw_deg..=self.p.init_yaw_deg) } else { 0.0 };
        q[3..7].copy_from_slice(&axis_angle([0.0, 0.0, 1.0], yaw.to_radians()));
        let home = self.home_ctrl();
        d.ctrl_mut().copy_from_slice(&home);
        self.prepare(d);
        d.forward()?;
        let dt = self.model.timestep();
        d.step_n((self.p.settle / dt).round() as usize)?;
        d.set_time(0.0);
        let turn = axis_angle(self.p.goal_axis, self.p.goal_angle_deg.to_radians());
        self.goal = quat_mul(turn, d.xquat(self.cube));
        self.prepare(d);
        d.forward()?;
        Ok(())
    }

    fn prepare(&self, d: &mut Data) {
        let p = self.palm_point(d);
        let o = self.p.marker_offset;
        let pose = [p[0] + o[0], p[1] + o[1], p[2] + o[2], self.goal[0], self.goal[1], self.goal[2], self.goal[3]];
        d.qpos_mut()[self.marker_q..self.marker_q + 7].copy_from_slice(&pose);
        d.qvel_mut()[self.marker_v..self.marker_v + 6].fill(0.0);
    }

    fn metric_names(&self) -> &'static [&'static str] {
        &["orientation_error_deg", "cube_palm_distance", "cube_height"]
    }

    fn metrics(&self, d: &Data) -> Vec<f64> {
        let (c, p) = (d.xpos(self.cube), self.palm_point(d));
        let dist = norm3([c[0] - p[0], c[1] - p[1], c[2] - p[2]]);
        vec![norm3(self.ori_error(d)).to_degrees(), dist, c[2] - p[2]]
    }

    fn ended(&self, d: &Data) -> Option<End> {
        let (c, p) = (d.xpos(self.cube), self.palm_point(d));
        (c[2] < p[2] - self.p.drop_below).then_some(End::Dropped)
    }

    fn summary(
        &self,
        times: &[f64],
        metrics: &[Vec<f64>],
        end: Option<End>,
        duration: f64,
    ) -> Vec<(&'static str, Cell)> {
        let err: Vec<f64> = metrics.iter().map(|m| m[0]).collect();
        let first = err.first().copied().unwrap_or(f64::NAN);
        let last = err.last().copied().unwrap_or(f64::NAN);
        let min = err.iter().copied().fold(f64::INFINITY, f64::min);
        let reached = times.iter().zip(&err).find(|(_, &e)| e < self.p.bar_deg).map(|(&t, _)| t);
        let dropped = end == Some(End::Dropped);
        let in_hand = if dropped { times.last().copied().unwrap_or(0.0) } else { duration };
        let success = !dropped && reached.is_some_and(|t| t <= self.p.bar_time);
        vec![
            ("episode_success", Cell::from(success)),
            ("start_orientation_error_deg", Cell::from(first)),
            ("final_orientation_error_deg", Cell::from(last)),
            ("min_orientation_error_deg", Cell::from(min)),
            ("time_to_bar", reached.map_or(Cell::Missing, Cell::from)),
            ("time_in_hand", Cell::from(in_hand)),
            ("dropped", Cell::from(dropped)),
        ]
    }
}
