//! `hammerlab bench rollout`: how close PPO's rollout collection comes to the
//! physics floor. Measured in one process, interleaved (3 rounds, median):
//!
//! - the floor: bare `mj_step` on the hammer model, one `Data` per thread, on
//!   1 and 2 threads; in agent steps/s it is that rate ÷
//!   (frame_skip × action_repeat), the `mj_step`s of one agent step, and
//!   (the floor of the env as it is) ÷ the `mj_step`s per agent step with the
//!   episode's reset counted too (the hand settle and the zero-action steps:
//!   16 instead of 10 with the course's settings);
//! - collection for `num_envs × env_threads` ∈ {1×1, 2×2, 4×2}: the PPO loop
//!   (one batched actor forward for all envs, the envs stepped on the worker
//!   pool, V of every observation at the end), in agent steps/s over all envs;
//! - one PPO update of a full rollout and one evaluation, so that the time of
//!   a whole run can be put together from its parts.

use crate::algos::ppo::{self, OnPolicyConfig, Segment};
use crate::buffers::rollout::RolloutBuffer;
use crate::envs::hammer::{HammerEnv, ACT, OBS};
use crate::envs::recorded::RecordedEnv;
use crate::envs::vec::{VecEnv, Workers};
use crate::harness::evaluate::{eval_seeds, evaluate, mean_action};
use crate::sim::{Data, Model};
use anyhow::Result;
use std::fmt::Write;
use std::sync::Arc;
use std::time::Instant;

/// Bare `mj_step`s per second on `threads` threads, each stepping its own
/// `Data` `per_thread` times (reset every 20 s of simulated time).
fn physics(model: &Arc<Model>, threads: usize, per_thread: usize) -> Result<f64> {
    let mut datas = (0..threads)
        .map(|_| {
            let mut d = Data::new(model)?;
            d.forward()?;
            Ok(d)
        })
        .collect::<Result<Vec<_>>>()?;
    let t0 = Instant::now();
    std::thread::scope(|s| {
        let handles: Vec<_> = datas
            .iter_mut()
            .map(|d| {
                s.spawn(move || -> Result<()> {
                    for _ in 0..per_thread / 100 {
                        d.step_n(100)?;
                        if d.time() > 20.0 {
                            d.reset()?;
                            d.forward()?;
                        }
                    }
                    Ok(())
                })
            })
            .collect();
        handles.into_iter().try_for_each(|h| h.join().expect("physics thread"))
    })?;
    Ok((threads * (per_thread / 100) * 100) as f64 / t0.elapsed().as_secs_f64())
}

/// One collection of `steps` agent steps over `venv` (lockstep, as PPO's),
/// returned as a filled rollout buffer, and the agent steps/s it took.
fn collection(venv: &mut VecEnv<RecordedEnv>, agent: &mut ppo::Agent, steps: usize) -> Result<(RolloutBuffer, f64)> {
    let n = venv.len();
    let t0 = Instant::now();
    let mut segments: Vec<Segment> = (0..n).map(|_| Segment { rows: Vec::new(), next_obs: Vec::new() }).collect();
    for _ in 0..steps / n {
        let obs: Vec<[f32; OBS]> = venv.envs().iter().map(|e| *e.obs()).collect();
        let (acts, logps) = agent.sample_batch(obs.as_flattened())?;
        for (k, out) in venv.step(&acts)?.into_iter().enumerate() {
            segments[k].rows.push((obs[k], acts[k], logps[k], out.reward, out.done));
            segments[k].next_obs.extend_from_slice(&out.obs);
        }
    }
    let all: Vec<f32> = segments.iter().flat_map(|s| s.rows.iter().flat_map(|r| r.0)).collect();
    let next: Vec<f32> = segments.iter().flat_map(|s| s.next_obs.iter().copied()).collect();
    let (values, next_values) = (agent.values(&all)?, agent.values(&next)?);
    let rate = (steps / n * n) as f64 / t0.elapsed().as_secs_f64();
    let mut roll = RolloutBuffer::new(OBS, ACT, steps);
    // As PPO fills its buffer (bootstrap at time limits masked, the course's rule).
    ppo::fill(&mut roll, &segments, &values, &next_values, false)?;
    Ok((roll, rate))
}

/// The env alone on one thread: agent steps/s under a fixed action (resets included).
fn env_only(env: &mut RecordedEnv, steps: usize) -> Result<f64> {
    let t0 = Instant::now();
    for i in 0..steps {
        let a = if i % 20 < 10 { [0.5, -0.2, 0.3, 0.8] } else { [-0.4, 0.3, -0.3, -0.8] };
        if env.step(&a)?.done {
            env.reset()?;
        }
    }
    Ok(steps as f64 / t0.elapsed().as_secs_f64())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The printable report; `steps` agent steps per collection case.
pub fn bench_rollout(cfg: &OnPolicyConfig, steps: usize) -> Result<String> {
    let env_cfg = &cfg.env;
    let model = HammerEnv::load_model(env_cfg)?;
    let cores = crate::harness::evaluate::workers(0);
    let per_agent_step = (env_cfg.frame_skip * env_cfg.action_repeat) as f64;
    let cases: [(usize, usize); 3] = [(1, 1), (2, 2), (4, 2)];
    let mut agent = ppo::Agent::new(&cfg.agent, 7)?;
    let mut venvs = Vec::new();
    for (n, threads) in cases {
        let envs = (0..n)
            .map(|k| RecordedEnv::new(model.clone(), env_cfg, crate::seeding::derive(7, "bench_env", k as u64)))
            .collect::<Result<Vec<_>>>()?;
        venvs.push(VecEnv::new(envs, Arc::new(Workers::new(threads)?), threads)?);
    }
    let mj_steps = steps * per_agent_step as usize;
    let (mut floor1, mut floor_all, mut bare) = (Vec::new(), Vec::new(), Vec::new());
    let mut lone = RecordedEnv::new(model.clone(), env_cfg, 7)?;
    let mut rates: Vec<Vec<f64>> = vec![Vec::new(); cases.len()];
    let mut last_roll = None;
    for _ in 0..3 {
        floor1.push(physics(&model, 1, mj_steps)?);
        floor_all.push(physics(&model, 2, mj_steps)?);
        bare.push(env_only(&mut lone, steps)?);
        for (k, venv) in venvs.iter_mut().enumerate() {
            let (roll, rate) = collection(venv, &mut agent, steps)?;
            rates[k].push(rate);
            last_roll = Some(roll);
        }
    }
    let (floor1, floor_all, bare) = (median(floor1), median(floor_all), median(bare));
    let mut out = String::new();
    writeln!(
        out,
        "rollout benchmark: {steps} agent steps per collection case, median of 3 interleaved rounds; \
         one agent step = {per_agent_step} mj_step (frame_skip {} × action_repeat {}) + the env's own work",
        env_cfg.frame_skip, env_cfg.action_repeat
    )?;
    let floor = |r: f64| r / per_agent_step;
    let with_resets = env_cfg.mj_steps_per_episode() as f64 / env_cfg.episode_length as f64;
    let whole = |r: f64| r / with_resets;
    writeln!(
        out,
        "  physics floor, 1 thread:   {floor1:>9.0} mj_step/s = {:>7.0} agent steps/s ({:.0} with resets' {with_resets} mj_step per agent step)",
        floor(floor1),
        whole(floor1)
    )?;
    writeln!(
        out,
        "  physics floor, 2 threads:  {floor_all:>9.0} mj_step/s = {:>7.0} agent steps/s ({:.0} with resets)",
        floor(floor_all),
        whole(floor_all)
    )?;
    writeln!(
        out,
        "  env alone, 1 thread:                 {bare:>7.0} agent steps/s; ÷ floor on 1 thread: {:.3}; ÷ floor with resets: {:.3}",
        bare / floor(floor1),
        bare / whole(floor1)
    )?;
    for ((n, threads), r) in cases.iter().zip(rates) {
        let r = median(r);
        writeln!(
            out,
            "  collection {n}×{threads} (num_envs × env_threads): {r:>7.0} agent steps/s; ÷ floor on {threads} thread{}: {:.3}; ÷ floor with resets: {:.3}",
            if *threads == 1 { "" } else { "s" },
            r / floor(if *threads == 1 { floor1 } else { floor_all }),
            r / whole(if *threads == 1 { floor1 } else { floor_all })
        )?;
    }
    // One update of a collected rollout and one evaluation, for a run's total.
    if let Some(mut roll) = last_roll {
        roll.finish(cfg.agent.gamma as f32, cfg.agent.gae_lambda as f32);
        roll.normalize_advantages();
        let t0 = Instant::now();
        agent.update(&roll, cfg)?;
        let per_step = t0.elapsed().as_secs_f64() / roll.len() as f64;
        let rollout_s = per_step * cfg.rollout_length as f64;
        writeln!(
            out,
            "  PPO update ({} epochs, batch {}): {:.2} s per {}-step rollout ({:.0} µs per collected step)",
            cfg.agent.ppo_epochs,
            cfg.batch_size,
            rollout_s,
            cfg.rollout_length,
            per_step * 1e6
        )?;
    }
    let seeds = eval_seeds(7, cores * 4);
    let pool = Workers::new(cores)?;
    let t0 = Instant::now();
    let r = evaluate(&model, env_cfg, &seeds, &pool, cores, &mean_action(&agent.actor, None))?;
    let eval_rate = r.episodes.iter().map(|e| e.length).sum::<usize>() as f64 / t0.elapsed().as_secs_f64();
    writeln!(out, "  evaluation on {cores} threads: {eval_rate:>7.0} agent steps/s ({} episodes)", seeds.len())?;
    Ok(out)
}
