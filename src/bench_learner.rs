//! `hammerlab bench learner`: the off-policy learner's cost per agent step,
//! timing `algos::ac::Agent` itself.
//!
//! Times, on random data shaped like the hammer task (obs 39, act 4), batch 256,
//! hidden 256, the update of SPEC §5 exactly as the AC loop runs it:
//! `utd` critic updates (a′ ~ π(s′) clip 0.3; y = r + γⁿ·min of two distinct
//! random target critics; loss Σ_i MSE(Q_i, y); Adam; EMA τ 0.005), one actor
//! update (−mean_i Q_i(s, π(s)); Adam) and half a BC step (bc_freq 2:
//! −log π(a|s) on a demo batch; Adam). Replay sampling is included.
//! Also the batch-1 actor forward used for acting.
//! `bench/torch_learner.py` runs the same networks and update in PyTorch.

use std::time::Instant;

use anyhow::Result;
use candle_core::Device;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::buffers::{ReplayBuffer, ReplayConfig};

const OBS: usize = 39;
const ACT: usize = 4;
const BATCH: usize = 256;
const STD: f64 = 0.1;
const CLIP: f64 = 0.3;
const TAU: f64 = 0.005;

/// The agent the `off_policy` job trains (`algos::ac::Agent`) with SPEC §5's
/// hyperparameters: the benchmark times exactly the code that training runs.
pub type Learner = crate::algos::ac::Agent;

/// An off-policy agent with `n` critics of width `hidden`; `split` runs the
/// ensemble on two threads (`agent.learner_threads=2`).
pub fn learner(n: usize, hidden: usize, seed: u64, split: bool) -> Result<Learner> {
    let cfg = crate::algos::ac::AgentConfig {
        lr: 1e-4,
        hidden_dim: hidden,
        num_critics: n,
        critic_target_tau: TAU,
        stddev: STD,
        stddev_clip: CLIP,
        learner_threads: if split { 2 } else { 1 },
    };
    crate::algos::ac::Agent::new(&cfg, seed)
}

fn random_replay(seed: u64, episodes: usize) -> Result<ReplayBuffer> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut rb = ReplayBuffer::new(ReplayConfig {
        obs_dim: OBS,
        act_dim: ACT,
        capacity: 1_000_000,
        nstep: 3,
        gamma: 0.99,
        seed,
    });
    for _ in 0..episodes {
        let obs: Vec<Vec<f32>> = (0..51).map(|_| (0..OBS).map(|_| rng.gen_range(-1.0..1.0)).collect()).collect();
        let act: Vec<Vec<f32>> = (0..50).map(|_| (0..ACT).map(|_| rng.gen_range(-1.0..1.0)).collect()).collect();
        let rew: Vec<f32> = (0..50).map(|_| rng.gen_range(0.0..1.0)).collect();
        rb.add_episode(&obs, &act, &rew, &[1.0; 50])?;
    }
    Ok(rb)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    v[v.len() / 2]
}

/// Median seconds of one agent step (utd critic updates, one actor update,
/// half a BC step), from `rounds` rounds of `steps` pairs of agent steps.
pub fn time_agent_step(learner: &mut Learner, utd: usize, rounds: usize, steps: usize) -> Result<f64> {
    let dev = Device::Cpu;
    let mut replay = random_replay(1, 200)?;
    let mut demos = random_replay(2, 20)?;
    let mut one_pair = |l: &mut Learner| -> Result<()> {
        for s in 0..2 {
            for _ in 0..utd {
                let b = replay.sample(BATCH, &dev)?;
                l.update_critic(&b)?;
            }
            let b = replay.sample(BATCH, &dev)?;
            l.update_actor(&b.obs)?;
            if s == 0 {
                let d = demos.sample(BATCH, &dev)?;
                l.bc(&d)?;
            }
        }
        Ok(())
    };
    one_pair(learner)?; // warm-up
    let mut times = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let t0 = Instant::now();
        for _ in 0..steps {
            one_pair(learner)?;
        }
        times.push(t0.elapsed().as_secs_f64() / (2 * steps) as f64);
    }
    Ok(median(times))
}

/// Median seconds of one batch-1 actor forward + sample (acting).
pub fn time_act(learner: &Learner, rounds: usize) -> Result<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let obs: Vec<f32> = (0..OBS).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let reps = 1000;
    let mut times = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let t0 = Instant::now();
        for _ in 0..reps {
            std::hint::black_box(learner.actor.act(&obs, Some(STD), false, &mut rng)?);
        }
        times.push(t0.elapsed().as_secs_f64() / reps as f64);
    }
    Ok(median(times))
}

/// The printable report: agent-step time for (N=2, UTD=1) and (N=10, UTD=5),
/// single-threaded and with the ensemble split over two threads, plus acting.
pub fn bench_learner(rounds: usize) -> Result<String> {
    let rounds = rounds.max(1);
    let env = |k: &str| std::env::var(k).unwrap_or_else(|_| "unset".into());
    let mut out = format!(
        "bench-learner: batch {BATCH}, hidden 256, obs {OBS}, act {ACT}; median of {rounds} rounds\n\
         RAYON_NUM_THREADS={} CANDLE_NUM_THREADS={}\n",
        env("RAYON_NUM_THREADS"),
        env("CANDLE_NUM_THREADS")
    );
    for (n, utd, steps) in [(2usize, 1usize, 20usize), (10, 5, 4)] {
        for split in [false, true] {
            let mut l = learner(n, 256, 1, split)?;
            let t = time_agent_step(&mut l, utd, rounds, steps)?;
            out += &format!(
                "agent step N={n:<2} UTD={utd} {:<13} {:8.2} ms\n",
                if split { "(2 threads)" } else { "(1 thread)" },
                t * 1e3
            );
        }
    }
    let l = learner(2, 256, 1, false)?;
    out += &format!("actor act batch 1              {:8.2} us\n", time_act(&l, rounds)? * 1e6);
    Ok(out)
}
