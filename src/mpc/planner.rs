//! MuJoCo MPC's Sampling planner (predictive sampling), synchronous:
//!
//! each planning step, at the current time t,
//! 1. the nominal spline is resampled onto P knots at t + j·horizon/(P − 1);
//! 2. N candidates: the nominal itself and N − 1 copies with N(0, σ²) added
//!    to every knot value (σ absolute, as in the 2023 planner), clamped to
//!    the actuators' ctrlrange; all noise is drawn here, on the calling
//!    thread, from the planner's seeded generator;
//! 3. each candidate is rolled out from the current state on its own `Data`
//!    over T = ⌊horizon / timestep⌋ + 1 states (T − 1 `mj_step`s), reading
//!    its controls from its spline at each state's time; its cost is the
//!    task's Σₖ wₖ·normₖ(rₖ) averaged over the T states, and infinite when
//!    MuJoCo warned or the cost is not finite;
//! 4. the cheapest candidate (the lowest index among equals) becomes the nominal.
//!
//! The cost window is MJPC's (`mjpc/trajectory.cc`, `Trajectory::NoisyRollout`
//! and `UpdateReturn`; `mjpc/agent.cc` sets T = horizon / timestep + 1): the
//! residual of state k (k < T − 1) is read in the forward pass of the
//! `mj_step` that leaves it, with state k's time and its control uₖ; the last
//! state's comes from an `mj_forward` with u_{T−2} still applied; the return
//! is the sum over the T states divided by T. So the start state counts, its
//! control included.
//!
//! Candidates are shared out over `threads` scoped threads, each with its own
//! persistent `Data`, a thread taking the next candidate when it is free. A
//! rollout depends only on the start state and its knots, so the chosen knots
//! are bit-identical for any number of threads with the same seed.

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
    states: usize,
    /// The last planning step's candidates (index 0: the nominal) and their costs.
    pub last_candidates: Vec<Spline>,
    pub last_costs: Vec<f64>,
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
        // MJPC's int(horizon / timestep + 1), 1e-9 below a whole number counting
        // as it (0.35 / 0.005 is 69.99…), and at least one mj_step.
        let states = ((cfg.horizon / model.timestep()) + 1e-9).floor().max(1.0) as usize + 1;
        Ok(Planner {
            cfg: cfg.clone(),
            nominal,
            rng,
            workers,
            lo,
            hi,
            states,
            last_candidates: Vec::new(),
            last_costs: Vec::new(),
        })
    }

    /// States whose costs a rollout averages (T), the start state included.
    pub fn rollout_states(&self) -> usize {
        self.states
    }

    /// `mj_step`s per rollout (T − 1).
    pub fn rollout_steps(&self) -> usize {
        self.states - 1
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
        let (lo, hi, states) = (&self.lo[..], &self.hi[..], self.states);
        if threads == 1 {
            for (c, cost) in cands.iter().zip(costs.iter_mut()) {
                *cost = rollout(&mut self.workers[0], state, c, states, task, lo, hi);
            }
        } else {
            let state = &Shared(state);
            let cands = &cands[..];
            let done = claim_each(&mut self.workers[..threads], cands.len(), |w, i| {
                rollout(w, state.get(), &cands[i], states, task, lo, hi)
            });
            for (i, cost) in done {
                costs[i] = cost;
            }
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
        let stats = PlanStats { best_cost: costs[best], nominal_cost: costs[0], best, failed };
        self.nominal = cands[best].clone();
        self.last_candidates = cands;
        self.last_costs = costs;
        Ok(stats)
    }
}

/// `f(worker, i)` for every `i` in `0..n`, on one scoped thread per worker:
/// each thread takes the next unclaimed `i` when it is free (rollouts differ
/// in cost with their contacts, so fixed blocks leave one thread idle while
/// the other finishes). Returns every `(i, f(…, i))`, in no fixed order.
pub fn claim_each<W: Send, T: Send>(
    workers: &mut [W],
    n: usize,
    f: impl Fn(&mut W, usize) -> T + Sync,
) -> Vec<(usize, T)> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let (next, f) = (&next, &f);
    std::thread::scope(|s| {
        let handles: Vec<_> = workers
            .iter_mut()
            .map(|w| {
                s.spawn(move || {
                    let mut out = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n {
                            return out;
                        }
                        out.push((i, f(w, i)));
                    }
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().expect("a rollout thread panicked")).collect()
    })
}

/// The start state, read by every rollout thread at once.
pub(crate) struct Shared<'a>(pub(crate) &'a Data);

// SAFETY: `Data` is not `Sync` because it wraps a raw `mjData*`; its `&self`
// methods and `mj_copyData`'s source argument only read that memory, and no
// thread writes to the start state while the rollouts of a planning step run
// (it is borrowed immutably for the whole `thread::scope`).
unsafe impl Sync for Shared<'_> {}

impl<'a> Shared<'a> {
    /// The state (a method, so that a closure captures the `Shared`, not the `&Data`).
    pub(crate) fn get(&self) -> &'a Data {
        self.0
    }
}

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

/// One candidate's rollout from `state` on `d` over `states` states: its
/// average cost per state (infinite on a MuJoCo warning or error, or a
/// non-finite cost).
pub fn rollout(d: &mut Data, state: &Data, c: &Spline, states: usize, task: &dyn Task, lo: &[f64], hi: &[f64]) -> f64 {
    let mut total = 0.0;
    if !rollout_each(d, state, c, states, task, lo, hi, |cost| total += cost) {
        return f64::INFINITY;
    }
    let avg = total / states as f64;
    if avg.is_finite() {
        avg
    } else {
        f64::INFINITY
    }
}

/// The rollout's per-state costs, in order, passed to `each` (`states` of
/// them: the start state with its control, …, the last state with the
/// control before it repeated); false on a MuJoCo warning or error.
#[allow(clippy::too_many_arguments)]
pub fn rollout_each(
    d: &mut Data,
    state: &Data,
    c: &Spline,
    states: usize,
    task: &dyn Task,
    lo: &[f64],
    hi: &[f64],
    mut each: impl FnMut(f64),
) -> bool {
    d.copy_state_from(state);
    let (nq, nv) = (d.qpos().len(), d.qvel().len());
    let mut u = vec![0.0; c.dim];
    let mut r = vec![0.0; task.costs().dim()];
    // State k's time, qpos and qvel: `mj_step` overwrites them, its forward
    // pass (xpos, actuator_force, ...) having seen them.
    let mut at = vec![0.0; 1 + nq + nv];
    for _ in 1..states {
        c.eval(d.time(), &mut u);
        clamp(&mut u, lo, hi);
        d.ctrl_mut().copy_from_slice(&u);
        save_state(d, &mut at);
        if d.step().is_err() {
            return false;
        }
        // The residual of state k with uₖ (MJPC reads it from sensordata after
        // mj_step): state k put back beside its forward pass's quantities.
        swap_state(d, &mut at);
        task.residual(d, &mut r);
        swap_state(d, &mut at);
        each(task.costs().total(&r));
    }
    // The last state, with the last control still applied (MJPC's final mj_forward).
    if d.forward().is_err() {
        return false;
    }
    task.residual(d, &mut r);
    each(task.costs().total(&r));
    d.warnings().is_empty()
}

/// Copies `d`'s time, qpos and qvel into `at` (1 + nq + nv numbers).
fn save_state(d: &Data, at: &mut [f64]) {
    let nq = d.qpos().len();
    at[0] = d.time();
    at[1..1 + nq].copy_from_slice(d.qpos());
    at[1 + nq..].copy_from_slice(d.qvel());
}

/// Swaps `d`'s time, qpos and qvel with `at` (1 + nq + nv numbers).
fn swap_state(d: &mut Data, at: &mut [f64]) {
    let t = d.time();
    d.set_time(at[0]);
    at[0] = t;
    let nq = d.qpos().len();
    d.qpos_mut().swap_with_slice(&mut at[1..1 + nq]);
    d.qvel_mut().swap_with_slice(&mut at[1 + nq..]);
}
