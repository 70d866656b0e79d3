//! `hammerlab bench rollout`: does PPO's rollout collection keep up with the
//! env? Measures, in one process and interleaved, agent steps/s of the hammer
//! env under uniform random actions, and of the PPO collection loop (actor
//! sample + log-prob per step, env step, values in one batch per rollout).

use crate::algos::ppo;
use crate::envs::hammer::{HammerConfig, HammerEnv};
use anyhow::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write;
use std::time::Instant;

const OBS: usize = 39;

fn env_only(env: &mut HammerEnv, steps: usize, rng: &mut ChaCha8Rng) -> Result<f64> {
    let t0 = Instant::now();
    env.reset()?;
    for _ in 0..steps {
        let a: [f32; 4] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
        if env.step(&a)?.done {
            env.reset()?;
        }
    }
    Ok(steps as f64 / t0.elapsed().as_secs_f64())
}

fn collection(env: &mut HammerEnv, agent: &mut ppo::Agent, steps: usize) -> Result<f64> {
    let t0 = Instant::now();
    let mut obs = env.reset()?;
    let mut all = Vec::with_capacity(steps * OBS);
    let mut next = Vec::with_capacity(steps * OBS);
    for _ in 0..steps {
        let (a, _logp) = agent.sample(&obs)?;
        let out = env.step(&a)?;
        all.extend_from_slice(&obs);
        next.extend_from_slice(&out.obs);
        obs = if out.done { env.reset()? } else { out.obs };
    }
    std::hint::black_box(agent.values(&all)?);
    std::hint::black_box(agent.values(&next)?);
    Ok(steps as f64 / t0.elapsed().as_secs_f64())
}

/// The printable report; `steps` agent steps per case, 3 interleaved rounds.
pub fn bench_rollout(cfg: &HammerConfig, agent_cfg: &ppo::AgentConfig, steps: usize) -> Result<String> {
    let model = HammerEnv::load_model(cfg)?;
    let mut env = HammerEnv::with_model(model, cfg, 7)?;
    let mut agent = ppo::Agent::new(agent_cfg, 7)?;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut e, mut c) = (Vec::new(), Vec::new());
    for _ in 0..3 {
        e.push(env_only(&mut env, steps, &mut rng)?);
        c.push(collection(&mut env, &mut agent, steps)?);
    }
    e.sort_by(f64::total_cmp);
    c.sort_by(f64::total_cmp);
    let (e, c) = (e[1], c[1]);
    let mut out = String::new();
    writeln!(out, "rollout benchmark: {steps} agent steps per case, median of 3 interleaved rounds, 1 thread")?;
    writeln!(out, "  env, random actions:      {e:>8.0} agent steps/s")?;
    writeln!(out, "  PPO rollout collection:   {c:>8.0} agent steps/s (actor hidden {})", agent_cfg.hidden_dim)?;
    writeln!(out, "  ratio env / collection:   {:>8.3} (time per collected step ÷ time per env step)", e / c)?;
    Ok(out)
}
