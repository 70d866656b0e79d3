//! Hammer env throughput against raw `mj_step` on the same model, and the cost
//! of a rendered frame. Not a test: a printable report for `hammerlab bench-env`.

use crate::envs::expert::expert_action;
use crate::envs::hammer::{HammerConfig, HammerEnv};
use crate::sim::render::{RenderConfig, Renderer};
use crate::sim::Data;
use anyhow::Result;
use rand::{Rng, SeedableRng};
use std::fmt::Write;
use std::time::{Duration, Instant};

/// Runs `f` repeatedly for about `secs`; returns (calls, elapsed seconds).
fn timed(secs: f64, mut f: impl FnMut() -> Result<u64>) -> Result<(u64, f64)> {
    let budget = Duration::from_secs_f64(secs.max(0.01));
    let start = Instant::now();
    let mut n = 0;
    while start.elapsed() < budget {
        n += f()?;
    }
    Ok((n, start.elapsed().as_secs_f64()))
}

/// Measures, on one thread: agent steps/s and env steps/s under random and
/// expert actions (resets included, as in training), raw `mj_step`/s on the
/// same model, the overhead ratio env-step time / (frame_skip × mj_step time),
/// and ms per rendered frame at the default (fast) render settings.
pub fn bench_env(cfg: &HammerConfig, seconds_per_case: f64) -> Result<String> {
    let model = HammerEnv::load_model(cfg)?;
    let mut report = String::new();
    let r = cfg.action_repeat as f64;
    writeln!(
        report,
        "hammer env benchmark ({} s per case, 1 thread): action_repeat {}, frame_skip {}, episode_length {}",
        seconds_per_case, cfg.action_repeat, cfg.frame_skip, cfg.episode_length
    )?;

    // Raw physics: mj_step with a constant control, reset every 10k steps.
    let mut data = Data::new(&model)?;
    data.forward()?;
    let (n, t) = timed(seconds_per_case, || {
        data.step_n(100)?;
        if data.time() > 25.0 {
            data.reset()?;
        }
        Ok(100)
    })?;
    let mj_step_s = t / n as f64;
    writeln!(report, "  raw mj_step:            {:>9.0} steps/s  ({:.1} µs/step)", n as f64 / t, mj_step_s * 1e6)?;
    drop(data);

    let mut env_step_times = Vec::new();
    for (name, expert) in [("random actions", false), ("expert actions", true)] {
        let mut env = HammerEnv::with_model(model.clone(), cfg, 0)?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut obs = env.reset()?;
        let mut resets = 0u64;
        let mut reset_time = 0.0;
        let (n, t) = timed(seconds_per_case, || {
            let a: [f32; 4] =
                if expert { expert_action(&obs) } else { std::array::from_fn(|_| rng.gen_range(-1.0..1.0)) };
            let out = env.step(&a)?;
            obs = out.obs;
            if out.done {
                let s = Instant::now();
                obs = env.reset()?;
                reset_time += s.elapsed().as_secs_f64();
                resets += 1;
            }
            Ok(1)
        })?;
        let step_t = (t - reset_time) / n as f64 / r;
        env_step_times.push(step_t);
        writeln!(
            report,
            "  env, {name}: {:>9.0} agent steps/s, {:>9.0} env steps/s incl. resets; {:.1} µs/env step excl. resets; reset {:.2} ms ({} resets)",
            n as f64 / t,
            n as f64 * r / t,
            step_t * 1e6,
            if resets > 0 { reset_time / resets as f64 * 1e3 } else { f64::NAN },
            resets
        )?;
    }
    let worst = env_step_times.iter().cloned().fold(0.0, f64::max);
    writeln!(
        report,
        "  overhead: env step / ({} × mj_step) = {:.3} (random {:.3}, expert {:.3})",
        cfg.frame_skip,
        worst / (cfg.frame_skip as f64 * mj_step_s),
        env_step_times[0] / (cfg.frame_skip as f64 * mj_step_s),
        env_step_times[1] / (cfg.frame_skip as f64 * mj_step_s),
    )?;

    let rcfg = RenderConfig::default();
    let mut env = HammerEnv::with_model(model.clone(), cfg, 0)?;
    env.reset()?;
    let mut renderer = Renderer::new(&model, &rcfg)?;
    let mut frame = vec![0u8; rcfg.width * rcfg.height * 3];
    renderer.render_into(env.data_mut(), &mut frame)?; // warm-up
    let (n, t) = timed(seconds_per_case, || {
        env.step(&[0.1, 0.0, 0.0, 0.0])?;
        if env.t() >= cfg.episode_length {
            env.reset()?;
        }
        renderer.render_into(env.data_mut(), &mut frame)?;
        Ok(1)
    })?;
    writeln!(
        report,
        "  render {}x{} (shadows {}, multisample {}): {:.1} ms/frame (incl. one agent step)",
        rcfg.width,
        rcfg.height,
        rcfg.shadows,
        rcfg.multisample,
        t / n as f64 * 1e3
    )?;
    Ok(report)
}
