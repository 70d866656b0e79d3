//! `hammerlab bench mpc`: the planner's cost against the bare `mj_step`s of
//! its rollouts, and the real-time factor, for both tasks with their default
//! settings. Not a test: a printable report.
//!
//! For each of K planning steps along a run (the system stepped between them
//! as the job does), on one thread and interleaved:
//! - `planner`: [`Planner::choose`] on that step's candidates (copying the
//!   state into each rollout's `Data`, spline reads, residuals, costs, argmin);
//! - `bare`: the same rollouts as `mj_step` alone: the controls each rollout
//!   applies are computed beforehand, then only `ctrl` is set and `mj_step`
//!   called, from the same start states (so the same contacts).
//!
//! The ratio planner / bare is the planner's overhead over its physics,
//! reported as the median of the per-step ratios (robust to other load on
//! the machine, which hits both halves of a step alike) and of the totals. The
//! bare rollouts also run on the planner's threads, twice: taken one at a time
//! (as the planner shares them out: this machine's ceiling for them) and in
//! fixed blocks, whose per-thread busy times tell the blocks' imbalance from
//! the slowdown of each rollout while both cores run. The
//! real-time factor is simulated time over wall time of the job's loop
//! (planning steps plus the system's own steps), with 1 thread and with
//! `threads` from the config.

use crate::config;
use crate::mpc::planner::{claim_each, Planner, Shared};
use crate::mpc::spline::Spline;
use crate::mpc::MpcConfig;
use crate::sim::Data;
use anyhow::Result;
use std::fmt::Write;
use std::path::Path;
use std::time::Instant;

/// The controls candidate `c` applies at each of `steps` steps from time `t0`
/// (the times accumulate as `mj_step` advances `d.time`).
fn controls(c: &Spline, t0: f64, dt: f64, steps: usize, lo: &[f64], hi: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; steps * c.dim];
    let mut t = t0;
    for k in 0..steps {
        let u = &mut out[k * c.dim..(k + 1) * c.dim];
        c.eval(t, u);
        for ((v, &a), &b) in u.iter_mut().zip(lo).zip(hi) {
            *v = v.clamp(a, b);
        }
        t += dt;
    }
    out
}

/// One bare rollout: `seq`'s controls (`nu` a step) for `steps` `mj_step`s
/// from `start` on `w`.
fn bare_rollout(w: &mut Data, start: &Data, seq: &[f64], steps: usize, nu: usize) -> Result<()> {
    w.copy_state_from(start);
    for k in 0..steps {
        w.ctrl_mut().copy_from_slice(&seq[k * nu..(k + 1) * nu]);
        w.step()?;
    }
    Ok(())
}

/// One task's figures over `plans` planning steps.
fn bench_task(cfg: &MpcConfig, plans: usize, report: &mut String) -> Result<()> {
    let r = cfg.resolved();
    let (task, mut data) = cfg.start()?;
    let model = task.model().clone();
    let task = &*task;
    let one = crate::mpc::planner::PlannerConfig { threads: 1, ..r.planner.clone() };
    let rng = || cfg.planner_rng();
    let mut planner = Planner::new(&one, task, data.time(), rng())?;
    let mut multi = Planner::new(&r.planner, task, data.time(), rng())?;
    let dt = model.timestep();
    let steps = planner.rollout_steps();
    let substeps = ((r.planner.agent_dt / dt).round() as usize).max(1);
    let mut bare_data = Data::new(&model)?;
    let (mut t_plan, mut t_bare, mut t_multi, mut t_system) = (0.0, 0.0, 0.0, 0.0);
    let mut ratios = Vec::with_capacity(plans);
    let mut u = vec![0.0; model.nu()];
    // The same bare rollouts on the planner's threads, each thread with its own
    // start state and Data: what this machine's cores allow these rollouts.
    let threads = r.planner.threads.max(1);
    let mut side_by_side =
        (0..threads).map(|_| Ok((Data::new(&model)?, Data::new(&model)?))).collect::<Result<Vec<_>>>()?;
    let (mut t_bare_multi, mut t_blocks, mut t_busy_max, mut t_busy_sum) = (0.0, 0.0, 0.0, 0.0);
    let nu = model.nu();
    for i in 0..plans {
        task.prepare(&mut data);
        let cands = planner.candidates(data.time());
        let (lo, hi) = planner.bounds();
        let seqs: Vec<Vec<f64>> = cands.iter().map(|c| controls(c, data.time(), dt, steps, lo, hi)).collect();
        // The same candidates on the multi-threaded planner (same seed, same draws).
        let same = multi.candidates(data.time());
        let s = Instant::now();
        multi.choose(&data, task, same)?;
        t_multi += s.elapsed().as_secs_f64();
        // Planner and bare rollouts alternate which goes first.
        let plan_step = |planner: &mut Planner, cands| -> Result<f64> {
            let s = Instant::now();
            planner.choose(&data, task, cands)?;
            Ok(s.elapsed().as_secs_f64())
        };
        let mut bare_step = || -> Result<f64> {
            let mut bare = 0.0;
            for seq in &seqs {
                bare_data.copy_state_from(&data);
                let s = Instant::now();
                for k in 0..steps {
                    bare_data.ctrl_mut().copy_from_slice(&seq[k * u.len()..(k + 1) * u.len()]);
                    bare_data.step()?;
                }
                bare += s.elapsed().as_secs_f64();
            }
            Ok(bare)
        };
        let (plan, bare) = if i % 2 == 0 {
            let p = plan_step(&mut planner, cands)?;
            (p, bare_step()?)
        } else {
            let b = bare_step()?;
            (plan_step(&mut planner, cands)?, b)
        };
        t_plan += plan;
        t_bare += bare;
        ratios.push(plan / bare);
        for (start, _) in side_by_side.iter_mut() {
            start.copy_state_from(&data);
        }
        // Fixed blocks, each thread's busy time kept: the blocks' imbalance and
        // the slowdown of one rollout when both cores run.
        let block = seqs.len().div_ceil(threads);
        let s = Instant::now();
        let busy = std::thread::scope(|scope| -> Result<Vec<f64>> {
            let handles: Vec<_> = side_by_side
                .iter_mut()
                .zip(seqs.chunks(block))
                .map(|((start, w), chunk)| {
                    scope.spawn(move || -> Result<f64> {
                        let t0 = Instant::now();
                        for seq in chunk {
                            bare_rollout(w, start, seq, steps, nu)?;
                        }
                        Ok(t0.elapsed().as_secs_f64())
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().map_err(|_| anyhow::anyhow!("a bare rollout thread panicked"))?)
                .collect()
        })?;
        t_blocks += s.elapsed().as_secs_f64();
        t_busy_max += busy.iter().cloned().fold(0.0, f64::max);
        t_busy_sum += busy.iter().sum::<f64>();
        // Claimed one at a time, as the planner does.
        let start = &Shared(&data);
        let s = Instant::now();
        let mut workers: Vec<&mut Data> = side_by_side.iter_mut().map(|(_, w)| w).collect();
        let done = claim_each(&mut workers, seqs.len(), |w, i| bare_rollout(w, start.get(), &seqs[i], steps, nu));
        t_bare_multi += s.elapsed().as_secs_f64();
        done.into_iter().try_for_each(|(_, r)| r)?;
        let s = Instant::now();
        for _ in 0..substeps {
            planner.action(data.time(), &mut u);
            data.ctrl_mut().copy_from_slice(&u);
            data.step()?;
        }
        t_system += s.elapsed().as_secs_f64();
    }
    let n = plans as f64;
    let rollouts = n * r.planner.samples as f64;
    let sim = n * substeps as f64 * dt;
    writeln!(
        report,
        "  {}: N {} × {} mj_steps per planning step, {} planning steps (every {} s simulated)",
        task.name(),
        r.planner.samples,
        steps,
        plans,
        substeps as f64 * dt
    )?;
    writeln!(
        report,
        "    bare mj_step of the rollouts: {:.1} µs/step; planner, 1 thread: {:.2} ms per planning step ({:.1} µs per rollout step)",
        t_bare / (rollouts * steps as f64) * 1e6,
        t_plan / n * 1e3,
        t_plan / (rollouts * steps as f64) * 1e6
    )?;
    ratios.sort_by(f64::total_cmp);
    writeln!(
        report,
        "    ratio planner / bare mj_steps (1 thread): {:.3} median over the planning steps (quartiles {:.3}, {:.3}), {:.3} of the totals",
        ratios[plans / 2],
        ratios[plans / 4],
        ratios[(3 * plans) / 4],
        t_plan / t_bare
    )?;
    writeln!(
        report,
        "    planner, {} threads: {:.2} ms per planning step (speed-up {:.2}×)",
        r.planner.threads,
        t_multi / n * 1e3,
        t_plan / t_multi
    )?;
    writeln!(
        report,
        "    bare mj_steps of the rollouts on {threads} threads side by side, taken one at a time: speed-up {:.2}× over one thread (this machine's ceiling for them); the planner reaches {:.2} of it",
        t_bare / t_bare_multi,
        t_bare_multi / t_multi
    )?;
    writeln!(
        report,
        "    the same in fixed blocks of {}: speed-up {:.2}×; the slower block's busy time is {:.3} of the wall time and {:.3} of the mean block's (imbalance); both blocks' busy time is {:.3} of one thread's (slowdown per rollout with both cores busy)",
        r.planner.samples.div_ceil(threads),
        t_bare / t_blocks,
        t_busy_max / t_blocks,
        t_busy_max / (t_busy_sum / threads as f64),
        t_busy_sum / t_bare
    )?;
    let (rtf_planner, rtf_bare) = (sim / (t_multi + t_system), sim / (t_bare_multi + t_system));
    writeln!(
        report,
        "    real-time factor: {:.3} with 1 thread, {:.3} with {} threads (simulated s / wall s, system steps included); the bare rollouts on {threads} threads allow {:.3} ({:.2} of it reached)",
        sim / (t_plan + t_system),
        rtf_planner,
        r.planner.threads,
        rtf_bare,
        rtf_planner / rtf_bare
    )?;
    Ok(())
}

/// The report for both tasks, `plans` (≥ 4) planning steps each.
pub fn bench_mpc(dir: &Path, plans: usize) -> Result<String> {
    let plans = plans.max(4);
    let mut report = String::new();
    writeln!(report, "mpc planner benchmark (default settings of each task, seed 1):")?;
    for task in ["hand", "quadruped"] {
        let cfg: MpcConfig = config::compose(dir, "mpc", &[format!("task={task}")])?.typed()?;
        bench_task(&cfg, plans, &mut report)?;
    }
    Ok(report)
}
