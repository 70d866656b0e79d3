//! MuJoCo MPC's Sampling planner (predictive sampling), synchronous:
//!
//! each planning step, at the current time t,
//! 1. the nominal spline is resampled onto P knots at t + j·horizon/(P − 1);
//! 2. N candidates: the nominal itself and N − 1 copies with N(0, σ²) added
//!    to every knot value (σ absolute, as in the 2023 planner), clamped to
//!    the actuators' ctrlrange; all noise is drawn here, on the calling
//!    thread, from the planner's seeded generator;
//! 3. each candidate is rolled out from the current state on its own
//!    `mjData` (`mj_copyData`) for ⌈horizon / timestep⌉ `mj_step`s, reading
//!    its controls from its spline at each step's time; its cost is the
//!    task's Σₖ wₖ·normₖ(rₖ) averaged over the steps, and infinite when MuJoCo
//!    warned or the cost is not finite;
//! 4. the cheapest candidate (the lowest index among equals) becomes the nominal.
//!
//! Candidates are split into contiguous blocks over `threads` scoped threads,
//! each with its own persistent `Data`. A rollout depends only on the start
//! state and its knots, so the chosen knots are bit-identical for any number
//! of threads with the same seed.

use super::spline::{Interpolation, Spline};
use super::task::Task;
use crate::error::{require, within, ConfigError};
use crate::sim::Data;
use anyhow::{anyhow, Result};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// `planner.*` (a task's values, `task.planner`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// Candidates per planning step, the nominal included (N).
    pub samples: usize,
    /// Spline knots per actuator (P).
    pub knots: usize,
    pub interpolation: Interpolation,
    /// Standard deviation of the knot noise, in control units.
    pub sigma: f64,
    /// Seconds of simulated time each rollout looks ahead.
    pub horizon: f64,
    /// Seconds of simulated time between planning steps.
    pub agent_dt: f64,
    /// Threads the rollouts are split over.
    pub threads: usize,
}

impl PlannerConfig {
    /// Range checks; `key(field)` is the dotted key an error names.
    pub fn validate(&self, key: impl Fn(&str) -> String) -> Result<(), ConfigError> {
        within(&key("samples"), self.samples as f64, "[1, 100000]")?;
        within(&key("knots"), self.knots as f64, "[1, 1000]")?;
        within(&key("sigma"), self.sigma, "[0, inf)")?;
        within(&key("horizon"), self.horizon, "(0, 60]")?;
        within(&key("agent_dt"), self.agent_dt, "(0, 10]")?;
        within(&key("threads"), self.threads as f64, "[1, 256]")?;
        require(self.sigma.is_finite(), &key("sigma"), "must be finite")?;
        Ok(())
    }
}

/// What one planning step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanStats {
    /// The chosen candidate's average cost over its rollout.
    pub best_cost: f64,
    /// The nominal's (candidate 0's) cost this step.
    pub nominal_cost: f64,
    /// Which candidate won (0: the nominal stayed).
    pub best: usize,
    /// Candidates with infinite cost (MuJoCo warnings, NaN).
    pub failed: usize,
}

/// The planner: its nominal spline, generator and rollout `Data`s.
pub struct Planner {
    pub cfg: PlannerConfig,
    pub nominal: Spline,
    rng: ChaCha8Rng,
    workers: Vec<Data>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    steps: usize,
}

impl Planner {
    /// A planner for `task` whose nominal starts at `home` controls at time `t0`.
    pub fn new(cfg: &PlannerConfig, task: &dyn Task, t0: f64, rng: ChaCha8Rng) -> Result<Planner> {
        let model = task.model();
        let nu = model.nu();
        let (mut lo, mut hi) = (vec![f64::NEG_INFINITY; nu], vec![f64::INFINITY; nu]);
        for i in 0..nu {
            if let Some((a, b)) = model.ctrlrange(i) {
                (lo[i], hi[i]) = (a, b);
            }
        }
        let home = task.home_ctrl();
        let nominal = Spline::constant(knot_times(cfg, t0), &home, cfg.interpolation);
        let workers = (0..cfg.threads).map(|_| Data::new(model)).collect::<Result<Vec<_>, _>>()?;
        let steps = ((cfg.horizon / model.timestep()) - 1e-9).ceil().max(1.0) as usize;
        Ok(Planner { cfg: cfg.clone(), nominal, rng, workers, lo, hi, steps })
    }

    /// `mj_step`s per rollout.
    pub fn rollout_steps(&self) -> usize {
        self.steps
    }

    /// The ctrlrange bounds (±∞ where an actuator has none).
    pub fn bounds(&self) -> (&[f64], &[f64]) {
        (&self.lo, &self.hi)
    }

    /// The nominal's controls at time `t`, clamped to ctrlrange.
    pub fn action(&self, t: f64, out: &mut [f64]) {
        self.nominal.eval(t, out);
        clamp(out, &self.lo, &self.hi);
    }

    /// The candidates of a planning step at time `t`: the resampled nominal
    /// and N − 1 noisy copies (all noise drawn here).
    pub fn candidates(&mut self, t: f64) -> Vec<Spline> {
        let nominal = self.nominal.resampled(knot_times(&self.cfg, t));
        let mut out = Vec::with_capacity(self.cfg.samples);
        out.push(nominal.clone());
        for _ in 1..self.cfg.samples {
            let mut c = nominal.clone();
            for (k, v) in c.values.iter_mut().enumerate() {
                let i = k % c.dim;
                let z: f64 = self.rng.sample(StandardNormal);
                *v = (*v + self.cfg.sigma * z).clamp(self.lo[i], self.hi[i]);
            }
            out.push(c);
        }
        out
    }

    /// One planning step from `state` (a `Data` of the task's model).
    pub fn plan(&mut self, state: &Data, task: &dyn Task) -> Result<PlanStats> {
        let cands = self.candidates(state.time());
        self.choose(state, task, cands)
    }

    /// Roll out `cands` from `state` and make the cheapest the nominal.
    pub fn choose(&mut self, state: &Data, task: &dyn Task, cands: Vec<Spline>) -> Result<PlanStats> {
        let mut costs = vec![f64::INFINITY; cands.len()];
        let threads = self.workers.len().min(cands.len()).max(1);
        let block = cands.len().div_ceil(threads);
        let (lo, hi, steps) = (&self.lo[..], &self.hi[..], self.steps);
        if threads == 1 {
            for (c, cost) in cands.iter().zip(costs.iter_mut()) {
                *cost = rollout(&mut self.workers[0], state, c, steps, task, lo, hi);
            }
        } else {
            let state = &Shared(state);
            std::thread::scope(|s| {
                for ((w, cs), out) in self.workers.iter_mut().zip(cands.chunks(block)).zip(costs.chunks_mut(block)) {
                    s.spawn(move || {
                        for (c, cost) in cs.iter().zip(out.iter_mut()) {
                            *cost = rollout(w, state.0, c, steps, task, lo, hi);
                        }
                    });
                }
            });
        }
        let mut best = 0;
        for (i, &c) in costs.iter().enumerate() {
            if c < costs[best] {
                best = i;
            }
        }
        let failed = costs.iter().filter(|c| !c.is_finite()).count();
        if failed == costs.len() {
            return Err(anyhow!(
                "every candidate's rollout failed at t = {:.3} s (MuJoCo warnings or NaN): the state is unrecoverable",
                state.time()
            ));
        }
        let nominal_cost = costs[0];
        self.nominal = cands.into_iter().nth(best).expect("best < candidates");
        Ok(PlanStats { best_cost: costs[best], nominal_cost, best, failed })
    }
}

/// The start state, read by every rollout thread at once.
struct Shared<'a>(&'a Data);

// SAFETY: `Data` is not `Sync` because it wraps a raw `mjData*`; its `&self`
// methods and `mj_copyData`'s source argument only read that memory, and no
// thread writes to the start state while the rollouts of a planning step run
// (it is borrowed immutably for the whole `thread::scope`).
unsafe impl Sync for Shared<'_> {}

/// Knot times of a plan made at `t`: P knots over the horizon (one knot at `t` when P = 1).
fn knot_times(cfg: &PlannerConfig, t: f64) -> Vec<f64> {
    if cfg.knots == 1 {
        return vec![t];
    }
    let dt = cfg.horizon / (cfg.knots - 1) as f64;
    (0..cfg.knots).map(|j| t + j as f64 * dt).collect()
}

fn clamp(u: &mut [f64], lo: &[f64], hi: &[f64]) {
    for ((v, &a), &b) in u.iter_mut().zip(lo).zip(hi) {
        *v = v.clamp(a, b);
    }
}

/// One candidate's rollout from `state` on `d`: its average cost per step
/// (infinite on a MuJoCo warning or error, or a non-finite cost).
pub fn rollout(d: &mut Data, state: &Data, c: &Spline, steps: usize, task: &dyn Task, lo: &[f64], hi: &[f64]) -> f64 {
    d.copy_state_from(state);
    let mut u = vec![0.0; c.dim];
    let mut r = vec![0.0; task.costs().dim()];
    let mut total = 0.0;
    for _ in 0..steps {
        c.eval(d.time(), &mut u);
        clamp(&mut u, lo, hi);
        d.ctrl_mut().copy_from_slice(&u);
        if d.step().is_err() {
            return f64::INFINITY;
        }
        task.residual(d, &mut r);
        total += task.costs().total(&r);
    }
    let avg = total / steps as f64;
    if !avg.is_finite() || !d.warnings().is_empty() {
        return f64::INFINITY;
    }
    avg
}
