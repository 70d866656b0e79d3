//! The `mpc` job: plan and act on a task for `duration` simulated seconds.
//!
//! Every `planner.agent_dt` the planner makes one planning step from the
//! current state, then the system steps with the nominal spline's controls
//! (read at each `mj_step`'s time) until the next one. Logs:
//! - `mpc.csv`, one row per planning step: `frame` (mj_steps so far), `step`,
//!   `time`, every cost term (weighted) and `total` of the state reached,
//!   the task's measurements, the planner's best and nominal cost, which
//!   candidate won, failed rollouts, `planner_ms`, and the real-time factor so far;
//! - `eval.csv`, one row: the task's summary (`episode_success` is its bar),
//!   the real-time factor and the mean planner time;
//! - `videos/mpc.mp4` with `save_video=true`, `video_fps` frames per simulated second.

use super::planner::Planner;
use super::task::End;
use super::MpcConfig;
use crate::logging::{check_interrupt, Cell, Progress, RunDir};
use crate::sim::render::Renderer;
use crate::sim::video::VideoWriter;
use crate::sim::Data;
use anyhow::{bail, Result};
use std::time::Instant;

/// The `mpc` job.
pub fn run(cfg: &MpcConfig, run: &mut RunDir) -> Result<()> {
    let r = cfg.resolved();
    let (task, mut data) = cfg.start()?;
    let model = task.model().clone();
    let task = &*task;
    let mut planner = Planner::new(&r.planner, task, data.time(), cfg.planner_rng())?;
    let dt = model.timestep();
    let substeps = ((r.planner.agent_dt / dt).round() as usize).max(1);
    let total = ((r.duration / (substeps as f64 * dt)) - 1e-9).ceil().max(1.0) as u64;
    let p = &r.planner;
    run.say(&format!(
        "mpc {}: {} s simulated; planner N {} P {} {:?} σ {} horizon {} s ({} mj_steps of {} s) every {} s ({} mj_steps), {} thread(s); cost w {:?} c {:?} norms {:?} p {:?}",
        task.name(), r.duration, p.samples, p.knots, p.interpolation, p.sigma, p.horizon, planner.rollout_steps(), dt,
        substeps as f64 * dt, substeps, p.threads, r.cost.w, r.cost.c, r.cost.norm, r.cost.p
    ))?;

    let terms: Vec<&'static str> = task.costs().terms.iter().map(|t| t.name).collect();
    let mut columns: Vec<&'static str> = vec!["frame", "step", "time"];
    columns.extend(&terms);
    columns.push("total");
    columns.extend(task.metric_names());
    columns.extend(["best_cost", "nominal_cost", "best", "failed", "planner_ms", "real_time_factor"]);
    let mut log = run.csv("mpc.csv", &columns)?;

    let mut video = None;
    if cfg.save_video {
        let rc = &cfg.task.render;
        let renderer = Renderer::new(&model, rc)?;
        let writer = VideoWriter::new(&run.file("videos/mpc.mp4"), rc.width, rc.height, cfg.video_fps)?;
        video = Some((renderer, writer, vec![0u8; rc.width * rc.height * 3]));
    }
    let frame_dt = 1.0 / cfg.video_fps as f64;
    let mut next_frame = 0.0;
    let mut render = |data: &mut Data, next_frame: &mut f64| -> Result<()> {
        if let Some((renderer, writer, buf)) = &mut video {
            while data.time() + 1e-9 >= *next_frame {
                renderer.render_into(data, buf)?;
                writer.push(buf)?;
                *next_frame += frame_dt;
            }
        }
        Ok(())
    };
    render(&mut data, &mut next_frame)?;

    let mut bar = Progress::new(&format!("mpc {}", task.name()), total, "steps");
    let (start, mut plan_s) = (Instant::now(), 0.0);
    let (mut times, mut metrics, mut end) = (Vec::new(), Vec::new(), None);
    let mut u = vec![0.0; model.nu()];
    let mut res = vec![0.0; task.costs().dim()];
    let mut frames = 0u64;
    for step in 0..total {
        check_interrupt()?;
        task.prepare(&mut data);
        let t0 = Instant::now();
        let stats = planner.plan(&data, task)?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        plan_s += ms / 1e3;
        for _ in 0..substeps {
            planner.action(data.time(), &mut u);
            data.ctrl_mut().copy_from_slice(&u);
            data.step()?;
            frames += 1;
            render(&mut data, &mut next_frame)?;
        }
        let warned = data.warnings();
        if !warned.is_empty() {
            let list: Vec<String> = warned.iter().map(ToString::to_string).collect();
            bail!("MuJoCo warned on the real system at t = {:.3} s: {}", data.time(), list.join(", "));
        }
        task.residual(&data, &mut res);
        let each = task.costs().each(&res);
        let m = task.metrics(&data);
        let rtf = data.time() / start.elapsed().as_secs_f64().max(1e-9);
        let mut row: Vec<Cell> = vec![frames.into(), (step + 1).into(), data.time().into()];
        row.extend(each.iter().map(|&c| Cell::from(c)));
        row.push(each.iter().sum::<f64>().into());
        row.extend(m.iter().map(|&v| Cell::from(v)));
        row.extend([
            Cell::from(stats.best_cost),
            Cell::from(stats.nominal_cost),
            Cell::from(stats.best),
            Cell::from(stats.failed),
            Cell::from(ms),
            Cell::from(rtf),
        ]);
        log.row(&row)?;
        bar.set(step + 1);
        bar.message(format!(
            "t {:.2} s, rtf {rtf:.3}, cost {:.3}, {} {:.3}",
            data.time(),
            each.iter().sum::<f64>(),
            task.metric_names()[0],
            m[0]
        ));
        times.push(data.time());
        metrics.push(m);
        end = task.ended(&data);
        if end.is_some() {
            break;
        }
    }
    bar.finish();
    let wall = start.elapsed().as_secs_f64();
    let sim = data.time();
    if let Some((_, writer, _)) = video {
        let path = writer.finish()?;
        run.note_video(&path)?;
        run.say(&format!("video: {}", path.display()))?;
    }
    match end {
        Some(End::Dropped) => run.say(&format!("the cube fell out of the hand at t = {sim:.2} s: episode over"))?,
        Some(End::Fell) => run.say(&format!("the quadruped fell at t = {sim:.2} s: episode over"))?,
        None => {}
    }

    let summary = task.summary(&times, &metrics, end, r.duration);
    let steps = times.len();
    let mut cols: Vec<&'static str> = vec!["frame", "step"];
    let mut row: Vec<Cell> = vec![frames.into(), steps.into()];
    for (k, v) in &summary {
        cols.push(k);
        row.push(v.clone());
    }
    let rtf = sim / wall.max(1e-9);
    let plan_ms = plan_s / steps.max(1) as f64 * 1e3;
    cols.extend(["simulated_s", "wall_s", "real_time_factor", "planner_ms_mean", "threads"]);
    row.extend([sim.into(), wall.into(), rtf.into(), plan_ms.into(), r.planner.threads.into()]);
    let mut eval = run.csv("eval.csv", &cols)?;
    eval.row(&row)?;
    let text: Vec<String> = summary.iter().map(|(k, v)| format!("{k} {}", show(v))).collect();
    run.say(&format!(
        "mpc {}: {sim:.2} s simulated in {wall:.1} s wall (real-time factor {rtf:.3}, planner {plan_ms:.1} ms per step); {}",
        task.name(),
        text.join(", ")
    ))?;
    Ok(())
}

fn show(c: &Cell) -> String {
    match c {
        Cell::Int(v) => v.to_string(),
        Cell::Float(v) => format!("{v:.3}"),
        Cell::Str(s) => s.clone(),
        Cell::Missing => "-".into(),
    }
}
