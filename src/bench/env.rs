//! Hammer env throughput against raw `mj_step` on the same model, and the cost
//! of a rendered frame. Not a test: a printable report for `hammerlab bench env`.

use crate::envs::expert::expert_action;
use crate::envs::hammer::{HammerConfig, HammerEnv};
use crate::sim::render::{RenderConfig, Renderer};
use crate::sim::Data;
use anyhow::Result;
use rand::{Rng, SeedableRng};
use std::fmt::Write;
use std::time::{Duration, Instant};

/// Runs `f` repeatedly for about `secs`; returns (calls, elapsed seconds).
pub(crate) fn timed(secs: f64, mut f: impl FnMut() -> Result<u64>) -> Result<(u64, f64)> {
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

    // Env cases. The ratio uses the time spent inside the env's own mj_step
    // calls (same states, same contacts), so it isolates env overhead from
    // the state dependence of the physics cost.
    let mut ratios = Vec::new();
    for (name, expert, full) in [
        ("random actions", false, true),
        ("expert actions", true, true),
        ("expert, forward_after_step=false", true, false),
    ] {
        let case_cfg = HammerConfig { forward_after_step: full && cfg.forward_after_step, ..cfg.clone() };
        let mut env = HammerEnv::with_model(model.clone(), &case_cfg, 0)?;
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
        let env_steps = n as f64 * r;
        let step_t = (t - reset_time) / env_steps;
        let phys_t = env.physics_time().as_secs_f64() / env_steps;
        ratios.push((name, step_t / phys_t, step_t / (cfg.frame_skip as f64 * mj_step_s)));
        writeln!(
            report,
            "  env, {name}: {:.0} agent steps/s, {:.0} env steps/s (resets included); {:.1} µs/env step, of which {:.1} µs in {} mj_step; reset {:.2} ms",
            n as f64 / t,
            env_steps / t,
            step_t * 1e6,
            phys_t * 1e6,
            cfg.frame_skip,
            if resets > 0 { reset_time / resets as f64 * 1e3 } else { f64::NAN },
        )?;
    }
    for (name, in_env, vs_raw) in ratios {
        writeln!(
            report,
            "  ratio env step / ({} × mj_step), {name}: {:.3} against its own mj_steps, {:.3} against the raw mj_step above",
            cfg.frame_skip, in_env, vs_raw
        )?;
    }

    let rcfg = RenderConfig::default();
    let mut env = HammerEnv::with_model(model.clone(), cfg, 0)?;
    env.reset()?;
    let mut renderer = Renderer::new(&model, &rcfg)?;
    let mut frame = vec![0u8; rcfg.width * rcfg.height * 3];
    renderer.render_into(env.data_mut(), &mut frame)?; // warm-up
    let mut render_time = 0.0;
    let (n, _) = timed(seconds_per_case, || {
        env.step(&[0.1, 0.0, 0.0, 0.0])?;
        if env.t() >= cfg.episode_length {
            env.reset()?;
        }
        let s = Instant::now();
        renderer.render_into(env.data_mut(), &mut frame)?;
        render_time += s.elapsed().as_secs_f64();
        Ok(1)
    })?;
    writeln!(
        report,
        "  render {}x{} (shadows {}, multisample {}): {:.1} ms/frame",
        rcfg.width,
        rcfg.height,
        rcfg.shadows,
        rcfg.multisample,
        render_time / n as f64 * 1e3
    )?;
    Ok(report)
}
