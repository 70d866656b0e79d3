//! What the planner needs from a task: its model, its cost terms (residuals
//! written as code, weights and norms from the config), a start state, and
//! the per-step measurements the job logs.

use super::norm::Norm;
use crate::logging::Cell;
use crate::sim::{Data, Model};
use anyhow::Result;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// One cost term: `weight · norm(residual)`, the residual `dim` numbers long.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    pub name: &'static str,
    pub dim: usize,
    pub weight: f64,
    pub norm: Norm,
}

/// A task's cost: Σₖ wₖ·normₖ(rₖ) over its terms, the residuals of all terms
/// laid end to end in one vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Costs {
    pub terms: Vec<Term>,
}

impl Costs {
    /// Length of the stacked residual.
    pub fn dim(&self) -> usize {
        self.terms.iter().map(|t| t.dim).sum()
    }

    /// The total cost of a stacked residual.
    pub fn total(&self, r: &[f64]) -> f64 {
        let mut at = 0;
        let mut sum = 0.0;
        for t in &self.terms {
            if t.weight != 0.0 {
                sum += t.weight * t.norm.eval(&r[at..at + t.dim]);
            }
            at += t.dim;
        }
        sum
    }

    /// Each term's weighted cost, in order.
    pub fn each(&self, r: &[f64]) -> Vec<f64> {
        let mut at = 0;
        self.terms
            .iter()
            .map(|t| {
                let c = t.weight * t.norm.eval(&r[at..at + t.dim]);
                at += t.dim;
                c
            })
            .collect()
    }
}

/// How an episode ended early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The hand dropped the cube (the course's termination).
    Dropped,
    /// The quadruped's torso came down.
    Fell,
}

/// A planning task.
pub trait Task: Sync {
    fn name(&self) -> &'static str;
    fn model(&self) -> &Arc<Model>;
    fn costs(&self) -> &Costs;
    /// The stacked residual of the state in `d`, `costs().dim()` numbers:
    /// `d`'s time, qpos, qvel and ctrl with the derived quantities (xpos,
    /// xmat, actuator_force) of the forward pass that saw them. The planner
    /// calls it on each rollout state so (see `planner::rollout_each`).
    fn residual(&self, d: &Data, r: &mut [f64]);
    /// Controls the nominal plan starts from.
    fn home_ctrl(&self) -> Vec<f64>;
    /// Put `d` in the task's start state (the seed's draws from `rng`), settled.
    fn reset(&mut self, d: &mut Data, rng: &mut ChaCha8Rng) -> Result<()>;
    /// Before each planning step on the real system: pose the visual goal
    /// markers (bodies with contacts off) for the current time.
    fn prepare(&self, d: &mut Data);
    /// Names of the per-step measurements (`mpc.csv` columns).
    fn metric_names(&self) -> &'static [&'static str];
    fn metrics(&self, d: &Data) -> Vec<f64>;
    /// Whether the episode ends now.
    fn ended(&self, d: &Data) -> Option<End>;
    /// The `eval.csv` row of a finished run: `times` and `metrics` are the
    /// logged steps, `end` how it ended, `duration` the planned length.
    fn summary(
        &self,
        times: &[f64],
        metrics: &[Vec<f64>],
        end: Option<End>,
        duration: f64,
    ) -> Vec<(&'static str, Cell)>;
}

/// Quaternion product a ⊗ b (w, x, y, z).
pub fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// The rotation (axis · angle, radians, angle in [0, π]) taking `from` to
/// `to`, in `from`'s frame: the 3-vector MJPC's `mju_subQuat(to, from)` gives.
pub fn quat_diff(to: [f64; 4], from: [f64; 4]) -> [f64; 3] {
    let conj = [from[0], -from[1], -from[2], -from[3]];
    let mut d = quat_mul(conj, to);
    if d[0] < 0.0 {
        d = d.map(|v| -v);
    }
    let s = (d[1] * d[1] + d[2] * d[2] + d[3] * d[3]).sqrt();
    if s < 1e-12 {
        return [2.0 * d[1], 2.0 * d[2], 2.0 * d[3]];
    }
    let angle = 2.0 * s.atan2(d[0]);
    [d[1] / s * angle, d[2] / s * angle, d[3] / s * angle]
}

/// A unit quaternion from an axis (any length > 0) and an angle in radians.
pub fn axis_angle(axis: [f64; 3], angle: f64) -> [f64; 4] {
    let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let (s, c) = (0.5 * angle).sin_cos();
    [c, s * axis[0] / n, s * axis[1] / n, s * axis[2] / n]
}

/// `m` (row-major 3×3) times `v`.
pub fn mat_vec(m: &[f64; 9], v: [f64; 3]) -> [f64; 3] {
    [
        m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
        m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
        m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_difference_is_axis_times_angle() {
        let q = axis_angle([0.0, 0.0, 2.0], 0.5);
        let d = quat_diff(q, [1.0, 0.0, 0.0, 0.0]);
        assert!((d[0]).abs() < 1e-12 && (d[1]).abs() < 1e-12 && (d[2] - 0.5).abs() < 1e-12, "{d:?}");
        // From 0.5 rad to 2.0 rad about x: 1.5 rad about x, also with the sign-flipped quaternion.
        let (a, b) = (axis_angle([1.0, 0.0, 0.0], 0.5), axis_angle([1.0, 0.0, 0.0], 2.0));
        assert!((quat_diff(b, a)[0] - 1.5).abs() < 1e-12);
        assert!((quat_diff(b.map(|v| -v), a)[0] - 1.5).abs() < 1e-12);
        // Costs add weighted norms over stacked residuals.
        let costs = Costs {
            terms: vec![
                Term { name: "a", dim: 2, weight: 2.0, norm: Norm::Quadratic },
                Term { name: "b", dim: 1, weight: 0.5, norm: Norm::L2 { p: 0.0 } },
            ],
        };
        assert_eq!(costs.each(&[1.0, 2.0, -3.0]), vec![5.0, 1.5]);
        assert_eq!(costs.total(&[1.0, 2.0, -3.0]), 6.5);
    }
}
