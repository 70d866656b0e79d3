//! Policy iteration and value iteration on a small tabular MDP typed into the
//! config (USC CSCI699 HW2 Problem 1c), printing what the handout
//! asks a student to show: the Bellman equations of each evaluation, V(s),
//! Q(s, a) for every action and the improved policy.
//!
//! Evaluation is exact: V_π solves (I − γ·P_π) V = R_π (Gaussian elimination
//! with partial pivoting, f64). Improvement keeps the current action unless
//! another is better by more than 1e-12, so ties cannot make it cycle.

use crate::error::ConfigError;
use crate::harness::{require, JobConfig};
use crate::logging::{check_interrupt, Row, RunDir};
use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `method:`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    PolicyIteration,
    ValueIteration,
}

/// `cfgs/policy_iteration.yaml`: the MDP and how to solve it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PolicyIterationConfig {
    pub job: String,
    pub method: Method,
    /// Discount γ ∈ [0, 1).
    pub gamma: f64,
    /// Value iteration stops when sup_s |V_{k+1}(s) − V_k(s)| < tolerance.
    pub tolerance: f64,
    /// At most this many policy iterations or value sweeps.
    pub max_iterations: usize,
    /// State names, in order.
    pub states: Vec<String>,
    /// Action names, in order.
    pub actions: Vec<String>,
    /// R(s, a): one row per state, one column per action.
    pub rewards: Vec<Vec<f64>>,
    /// P(s′ | s, a) by action name: one row per state s, one column per s′.
    pub transitions: BTreeMap<String, Vec<Vec<f64>>>,
    /// The starting policy: an action name per state.
    pub initial_policy: Vec<String>,
}

/// The MDP with names resolved to indices.
#[derive(Debug, Clone)]
pub struct Mdp {
    pub states: Vec<String>,
    pub actions: Vec<String>,
    pub gamma: f64,
    /// `r[s][a]`
    pub r: Vec<Vec<f64>>,
    /// `p[a][s][s′]`
    pub p: Vec<Vec<Vec<f64>>>,
}

impl PolicyIterationConfig {
    /// The MDP, checked: shapes, probabilities, γ.
    pub fn mdp(&self) -> Result<Mdp, ConfigError> {
        let (n, m) = (self.states.len(), self.actions.len());
        require(n >= 1, "states", "needs at least one state")?;
        require(m >= 1, "actions", "needs at least one action")?;
        for (key, names) in [("states", &self.states), ("actions", &self.actions)] {
            let mut seen = std::collections::BTreeSet::new();
            if let Some(d) = names.iter().find(|s| !seen.insert(s.as_str())) {
                return Err(ConfigError::at(key, format!("'{d}' appears twice")));
            }
        }
        // γ = 1 would leave the values infinite.
        crate::error::within("gamma", self.gamma, "[0, 1)")?;
        crate::error::within("tolerance", self.tolerance, "(0, inf)")?;
        crate::error::at_least("max_iterations", self.max_iterations as f64, 1)?;
        require(self.rewards.len() == n, "rewards", &format!("has {} rows for {n} states", self.rewards.len()))?;
        for (s, row) in self.rewards.iter().enumerate() {
            let key = format!("rewards.{s}");
            require(row.len() == m, &key, &format!("has {} values for {m} actions", row.len()))?;
            require(row.iter().all(|v| v.is_finite()), &key, "must be finite")?;
        }
        if let Some(extra) = self.transitions.keys().find(|k| !self.actions.contains(k)) {
            return Err(ConfigError::at(
                "transitions",
                format!("'{extra}' is not an action ({})", self.actions.join(", ")),
            ));
        }
        let mut p = Vec::with_capacity(m);
        for a in &self.actions {
            let key = format!("transitions.{a}");
            let Some(rows) = self.transitions.get(a) else {
                return Err(ConfigError::at(&key, "missing: every action needs its transition rows"));
            };
            require(rows.len() == n, &key, &format!("has {} rows for {n} states", rows.len()))?;
            for (s, row) in rows.iter().enumerate() {
                let key = format!("{key}.{s}");
                require(row.len() == n, &key, &format!("has {} probabilities for {n} states", row.len()))?;
                require(row.iter().all(|&q| (0.0..=1.0).contains(&q)), &key, "probabilities must be in [0, 1]")?;
                let sum: f64 = row.iter().sum();
                require((sum - 1.0).abs() <= 1e-9, &key, &format!("sums to {sum}, not 1"))?;
            }
            p.push(rows.clone());
        }
        require(
            self.initial_policy.len() == n,
            "initial_policy",
            &format!("has {} actions for {n} states", self.initial_policy.len()),
        )?;
        if let Some(bad) = self.initial_policy.iter().find(|a| !self.actions.contains(a)) {
            return Err(ConfigError::at(
                "initial_policy",
                format!("'{bad}' is not an action ({})", self.actions.join(", ")),
            ));
        }
        Ok(Mdp {
            states: self.states.clone(),
            actions: self.actions.clone(),
            gamma: self.gamma,
            r: self.rewards.clone(),
            p,
        })
    }

    fn initial(&self, mdp: &Mdp) -> Vec<usize> {
        self.initial_policy.iter().map(|a| mdp.actions.iter().position(|b| b == a).unwrap_or(0)).collect()
    }
}

impl JobConfig for PolicyIterationConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.mdp().map(drop)
    }
}

impl Mdp {
    /// V_π exactly: the solution of (I − γ P_π) V = R_π.
    pub fn evaluate(&self, pi: &[usize]) -> Result<Vec<f64>> {
        let n = self.states.len();
        let mut a: Vec<Vec<f64>> = (0..n)
            .map(|s| (0..n).map(|t| f64::from(u8::from(s == t)) - self.gamma * self.p[pi[s]][s][t]).collect())
            .collect();
        let mut b: Vec<f64> = (0..n).map(|s| self.r[s][pi[s]]).collect();
        solve(&mut a, &mut b)?;
        Ok(b)
    }

    /// Q(s, a) = R(s, a) + γ Σ_s′ P(s′|s, a) V(s′).
    pub fn q(&self, v: &[f64]) -> Vec<Vec<f64>> {
        let n = self.states.len();
        (0..n)
            .map(|s| {
                (0..self.actions.len())
                    .map(|a| self.r[s][a] + self.gamma * (0..n).map(|t| self.p[a][s][t] * v[t]).sum::<f64>())
                    .collect()
            })
            .collect()
    }

    /// The Bellman equation of state `s` under policy `pi`, as text.
    pub fn bellman_equation(&self, pi: &[usize], s: usize) -> String {
        let a = pi[s];
        let terms: Vec<String> = (0..self.states.len())
            .filter(|&t| self.p[a][s][t] != 0.0)
            .map(|t| format!("{}·V({})", self.p[a][s][t], self.states[t]))
            .collect();
        format!("V({}) = {} + {}·({})", self.states[s], self.r[s][a], self.gamma, terms.join(" + "))
    }
}

/// Solve `a x = b` in place (`b` becomes x); Gaussian elimination with partial pivoting.
fn solve(a: &mut [Vec<f64>], b: &mut [f64]) -> Result<()> {
    let n = b.len();
    for c in 0..n {
        let piv = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs())).unwrap_or(c);
        if a[piv][c].abs() < 1e-300 {
            bail!("the policy's evaluation equations are singular");
        }
        a.swap(c, piv);
        b.swap(c, piv);
        for i in c + 1..n {
            let f = a[i][c] / a[c][c];
            for j in c..n {
                a[i][j] -= f * a[c][j];
            }
            b[i] -= f * b[c];
        }
    }
    for c in (0..n).rev() {
        let s: f64 = (c + 1..n).map(|j| a[c][j] * b[j]).sum();
        b[c] = (b[c] - s) / a[c][c];
    }
    Ok(())
}

/// The greedy policy of `q`, keeping `current`'s action unless another beats it by > 1e-12.
pub fn improve(q: &[Vec<f64>], current: &[usize]) -> Vec<usize> {
    q.iter()
        .zip(current)
        .map(|(row, &cur)| {
            let best = (0..row.len()).max_by(|&i, &j| row[i].total_cmp(&row[j])).unwrap_or(cur);
            if row[best] > row[cur] + 1e-12 {
                best
            } else {
                cur
            }
        })
        .collect()
}

/// One iteration of policy iteration (or one value sweep).
#[derive(Debug, Clone)]
pub struct Iteration {
    pub policy: Vec<usize>,
    pub v: Vec<f64>,
    pub q: Vec<Vec<f64>>,
    /// The greedy policy with respect to `q`.
    pub improved: Vec<usize>,
}

/// Policy iteration from `pi`: evaluate, improve, until the policy is stable.
pub fn policy_iteration(mdp: &Mdp, mut pi: Vec<usize>, max_iterations: usize) -> Result<Vec<Iteration>> {
    let mut out = Vec::new();
    for _ in 0..max_iterations {
        let v = mdp.evaluate(&pi)?;
        let q = mdp.q(&v);
        let improved = improve(&q, &pi);
        let stable = improved == pi;
        out.push(Iteration { policy: pi.clone(), v, q, improved: improved.clone() });
        if stable {
            return Ok(out);
        }
        pi = improved;
    }
    bail!("the policy did not settle within max_iterations={max_iterations}")
}

/// Value iteration from V = 0 until sup|ΔV| < `tolerance`: every sweep.
pub fn value_iteration(mdp: &Mdp, tolerance: f64, max_sweeps: usize) -> Result<Vec<Iteration>> {
    let n = mdp.states.len();
    let mut v = vec![0.0; n];
    let mut pi = vec![0; n];
    let mut out = Vec::new();
    for _ in 0..max_sweeps {
        let q = mdp.q(&v);
        let improved = improve(&q, &pi);
        let next: Vec<f64> = q.iter().zip(&improved).map(|(row, &a)| row[a]).collect();
        let delta = next.iter().zip(&v).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        pi = improved.clone();
        v = next;
        out.push(Iteration { policy: improved.clone(), v: v.clone(), q, improved });
        if delta < tolerance {
            return Ok(out);
        }
    }
    bail!("value iteration did not converge to tolerance={tolerance} within max_iterations={max_sweeps} sweeps")
}

crate::csv_row! {
    /// `iterations.csv`: per iteration (value iteration: per sweep), state and action.
    pub struct IterationRow {
        pub iteration: usize,
        pub state: String,
        pub action: String,
        /// Q(s, a) under the iteration's V.
        pub q: f64,
        /// V(s) of the iteration's policy (value iteration: after the sweep).
        pub value: f64,
        /// The iteration's action at s (`policy_action`: a result, not a
        /// series name like A2C's `policy`), and the greedy one after it.
        pub policy_action: String,
        pub improved: String,
    }
}

crate::csv_row! {
    /// `eval.csv`: the final values and policy.
    pub struct ValueRow {
        pub state: String,
        pub value: f64,
        pub action: String,
        pub iterations: usize,
    }
}

fn names(mdp: &Mdp, pi: &[usize]) -> String {
    pi.iter().enumerate().map(|(s, &a)| format!("{}→{}", mdp.states[s], mdp.actions[a])).collect::<Vec<_>>().join(", ")
}

/// The `policy_iteration` job.
pub fn run(cfg: &PolicyIterationConfig, run: &mut RunDir) -> Result<()> {
    let mdp = cfg.mdp()?;
    let iters = match cfg.method {
        Method::PolicyIteration => policy_iteration(&mdp, cfg.initial(&mdp), cfg.max_iterations)?,
        Method::ValueIteration => value_iteration(&mdp, cfg.tolerance, cfg.max_iterations)?,
    };
    let mut log = run.csv("iterations.csv", IterationRow::COLUMNS)?;
    for (k, it) in iters.iter().enumerate() {
        check_interrupt()?;
        for s in 0..mdp.states.len() {
            for a in 0..mdp.actions.len() {
                log.write(&IterationRow {
                    iteration: k,
                    state: mdp.states[s].clone(),
                    action: mdp.actions[a].clone(),
                    q: it.q[s][a],
                    value: it.v[s],
                    policy_action: mdp.actions[it.policy[s]].clone(),
                    improved: mdp.actions[it.improved[s]].clone(),
                })?;
            }
        }
        if cfg.method == Method::PolicyIteration {
            say_iteration(run, &mdp, k, it)?;
        }
    }
    let last = iters.last().expect("at least one iteration");
    let mut eval = run.csv("eval.csv", ValueRow::COLUMNS)?;
    for s in 0..mdp.states.len() {
        let (state, action) = (mdp.states[s].clone(), mdp.actions[last.improved[s]].clone());
        eval.write(&ValueRow { state, value: last.v[s], action, iterations: iters.len() })?;
    }
    let v: Vec<String> = (0..mdp.states.len()).map(|s| format!("V({}) = {:.12}", mdp.states[s], last.v[s])).collect();
    match cfg.method {
        Method::PolicyIteration => {
            run.say(&format!("policy stable after {} iterations: π* = {}", iters.len(), names(&mdp, &last.improved)))?
        }
        Method::ValueIteration => run.say(&format!(
            "value iteration: sup|ΔV| < {:e} after {} sweeps; greedy policy {}",
            cfg.tolerance,
            iters.len(),
            names(&mdp, &last.improved)
        ))?,
    }
    run.say(&format!("  {}", v.join(", ")))
}

fn say_iteration(run: &mut RunDir, mdp: &Mdp, k: usize, it: &Iteration) -> Result<()> {
    run.say(&format!("iteration {k}: policy {}", names(mdp, &it.policy)))?;
    run.say("  policy evaluation, V = R_π + γ·P_π·V:")?;
    for s in 0..mdp.states.len() {
        run.say(&format!("    {}", mdp.bellman_equation(&it.policy, s)))?;
    }
    let v: Vec<String> = (0..mdp.states.len()).map(|s| format!("V({}) = {:.9}", mdp.states[s], it.v[s])).collect();
    run.say(&format!("  solved: {}", v.join(", ")))?;
    run.say("  Q(s, a) = R(s, a) + γ·Σ P(s′|s, a)·V(s′):")?;
    for s in 0..mdp.states.len() {
        let q: Vec<String> = (0..mdp.actions.len())
            .map(|a| format!("Q({}, {}) = {:.9}", mdp.states[s], mdp.actions[a], it.q[s][a]))
            .collect();
        run.say(&format!("    {}", q.join("   ")))?;
    }
    let changed: Vec<String> = (0..mdp.states.len())
        .filter(|&s| it.improved[s] != it.policy[s])
        .map(|s| format!("{}: {} → {}", mdp.states[s], mdp.actions[it.policy[s]], mdp.actions[it.improved[s]]))
        .collect();
    let what =
        if changed.is_empty() { "no change: stable".to_string() } else { format!("changes {}", changed.join(", ")) };
    run.say(&format!("  improvement: {} ({what})", names(mdp, &it.improved)))
}
