//! Where a HER run's time goes (`hammerlab bench her`): raw `mj_step` on each
//! Fetch scene, the env step against its 20 physics steps, the actor's
//! per-step forward, a HER minibatch, and one DDPG update on one and on two
//! threads; then what those rates make of an epoch and of a 1M-step FetchPush
//! run at the baselines' settings. Not a test: a printable report.

use crate::algos::ddpg_her::{Agent, HerJobConfig};
use super::env::timed;
use crate::buffers::her::HerBuffer;
use crate::envs::fetch::{compute_reward, FetchEnv, FetchTask, ACT_DIM, N_SUBSTEPS};
use crate::sim::Data;
use anyhow::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write;

/// The report; `cfg` is `cfgs/her.yaml` as composed (its nets, batch size,
/// cycle structure), `secs` the time per case.
pub fn bench_her(cfg: &HerJobConfig, secs: f64) -> Result<String> {
    let mut out = String::new();
    writeln!(out, "HER benchmark ({secs} s per case; physics and env on 1 thread)")?;
    let mut per_task = Vec::new();
    for task in [FetchTask::FetchReach, FetchTask::FetchPush] {
        let mut ecfg = cfg.env.clone();
        ecfg.name = task;
        let mut env = FetchEnv::new(&ecfg, 1)?;
        // Raw physics from the env's own settled state, mocap held still.
        let mut data = Data::new(env.model())?;
        data.copy_from(env.data());
        let (n, t) = timed(secs, || {
            data.step_n(100)?;
            if data.time() > 10.0 {
                data.copy_from(env.data());
            }
            Ok(100)
        })?;
        let mj = t / n as f64;
        // Env steps with random actions, resets every 50 as in training.
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        env.reset()?;
        let (n, t) = timed(secs, || {
            let a: [f32; ACT_DIM] = std::array::from_fn(|_| rng.gen_range(-1.0..=1.0));
            if env.step(&a)?.truncated {
                env.reset()?;
            }
            Ok(1)
        })?;
        let step = t / n as f64;
        writeln!(
            out,
            "  {:<11} mj_step {:>6.1} µs; env step {:>7.1} µs = {:.2} × {N_SUBSTEPS} mj_step ({:.0} env steps/s)",
            task.name(),
            mj * 1e6,
            step * 1e6,
            step / (N_SUBSTEPS as f64 * mj),
            1.0 / step
        )?;
        per_task.push((task, step));
    }

    // The learner at the config's sizes, on push's observation.
    let mut pcfg = cfg.clone();
    pcfg.env.name = FetchTask::FetchPush;
    let mut env = FetchEnv::new(&pcfg.env, 3)?;
    let mut agent = Agent::new(&pcfg)?;
    let obs = env.reset()?;
    let (n, t) = timed(secs, || {
        std::hint::black_box(agent.act(&obs)?);
        Ok(1)
    })?;
    let act = t / n as f64;
    writeln!(out, "  actor forward (batch 1): {:.1} µs", act * 1e6)?;
    // A buffer of random episodes.
    let horizon = pcfg.env.max_episode_steps;
    let mut buf = HerBuffer::new(pcfg.obs_dim(), ACT_DIM, horizon, 200 * horizon);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..200 {
        let mut ep = crate::buffers::her::Episode::default();
        for t in 0..=horizon {
            ep.obs.extend((0..pcfg.obs_dim()).map(|_| rng.gen_range(-1.0f32..1.0)));
            ep.ag.extend((0..3).map(|_| rng.gen_range(0.0f32..0.2)));
            if t < horizon {
                ep.g.extend((0..3).map(|_| rng.gen_range(0.0f32..0.2)));
                ep.u.extend((0..ACT_DIM).map(|_| rng.gen_range(-1.0f32..1.0)));
            }
        }
        buf.store(&ep);
    }
    let thr = pcfg.env.distance_threshold;
    let reward = |a: &[f32], g: &[f32]| compute_reward(a, g, thr);
    let (n, t) = timed(secs, || {
        std::hint::black_box(buf.sample(pcfg.batch_size, &pcfg.her, None, &mut rng, reward));
        Ok(1)
    })?;
    let sample = t / n as f64;
    writeln!(out, "  HER minibatch of {}: {:.0} µs", pcfg.batch_size, sample * 1e6)?;
    let batch = buf.sample(pcfg.batch_size, &pcfg.her, None, &mut rng, reward);
    agent.update_normalizers(&batch);
    let mut update_s = [0.0; 2];
    for (i, threads) in [1usize, 2].into_iter().enumerate() {
        let mut c = pcfg.clone();
        c.learner_threads = threads;
        let mut a = Agent::new(&c)?;
        a.update_normalizers(&batch);
        a.update(&batch)?; // warm
        let (n, t) = timed(secs, || {
            a.update(&batch)?;
            Ok(1)
        })?;
        update_s[i] = t / n as f64;
        writeln!(
            out,
            "  update (actor {:?}, critic {:?}, batch {}), learner_threads={threads}: {:.2} ms ({:.0} updates/s)",
            c.actor_hidden,
            c.critic_hidden,
            c.batch_size,
            update_s[i] * 1e3,
            1.0 / update_s[i]
        )?;
    }
    writeln!(out, "  two learner threads: {:.2}× one", update_s[0] / update_s[1])?;

    // What that makes of push at the baselines' 50 cycles per epoch.
    let (cycles, rollouts, batches) = (50u64, pcfg.rollouts_per_cycle, pcfg.batches_per_cycle);
    let steps = (cycles * rollouts) as f64 * horizon as f64;
    let push_step = per_task.iter().find(|(t, _)| *t == FetchTask::FetchPush).map(|p| p.1).unwrap_or(0.0);
    let env_s =
        steps * (push_step + act) + (cycles * rollouts) as f64 * horizon as f64 * sample / pcfg.batch_size as f64;
    let eval_s = (pcfg.num_eval_episodes * horizon) as f64 * (push_step + act);
    for (threads, u) in [(1, update_s[0]), (2, update_s[1])] {
        let learn_s = (cycles * batches) as f64 * (u + sample);
        let epoch = env_s + learn_s + eval_s;
        writeln!(
            out,
            "  fetch_push epoch ({cycles} cycles × {rollouts} episodes, {} updates), learner_threads={threads}: \
             env {env_s:.1} s + learner {learn_s:.1} s + eval {eval_s:.1} s = {epoch:.1} s; 1M env steps ≈ {:.0} min",
            cycles * batches,
            1e6 / steps * epoch / 60.0
        )?;
    }
    Ok(out)
}
