//! `hammerlab bench learner`: the off-policy learner's cost per agent step,
//! timing `algos::ac::Agent` itself.
//!
//! Times, on random data shaped like the hammer task (obs 39, act 4), batch 256,
//! hidden 256, the off-policy update (CS224R HW2 2026 Problem 3) exactly as the AC loop runs it:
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
use crate::nets::fused::{self, Product};

const OBS: usize = 39;
const ACT: usize = 4;
const BATCH: usize = 256;
const STD: f64 = 0.1;
const CLIP: f64 = 0.3;
const TAU: f64 = 0.005;

/// The agent the `off_policy` job trains (`algos::ac::Agent`) with the course's
/// hyperparameters (CS224R HW2 starter code): the benchmark times exactly the
/// code that training runs.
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
    timed(rounds, 1000, |reps| {
        for _ in 0..reps {
            std::hint::black_box(learner.actor.act(&obs, Some(STD), false, &mut rng)?);
        }
        Ok(())
    })
}

/// The matmuls of one agent step: `(kind, in, out, times)` per Linear layer
/// and product, each time one product at batch `BATCH` ([`Product`]: the
/// forward `x·w`, the input gradient `g·wᵀ`, the weight gradient `xᵀ·g`).
/// Per critic update: the actor on s′, two target critics and the N members
/// forward; the members' weight gradients, and their input gradients below
/// the first layer. Per actor update: the actor forward, the N critics
/// forward and their input gradients (down to the action), the actor's
/// weight gradients and input gradients below its first layer; half a BC
/// step (the actor forward and backward).
pub fn agent_step_products(n: usize, utd: usize, hidden: usize) -> Vec<(Product, usize, usize, f64)> {
    let (n, utd) = (n as f64, utd as f64);
    let critic = [(OBS + ACT, hidden), (hidden, hidden), (hidden, 1)];
    let actor = [(OBS, hidden), (hidden, hidden), (hidden, ACT)];
    let mut out = Vec::new();
    for (l, (i, o)) in critic.into_iter().enumerate() {
        out.push((Product::Forward, i, o, utd * (2.0 + n) + n));
        out.push((Product::WeightGrad, i, o, utd * n));
        out.push((Product::InputGrad, i, o, if l > 0 { utd * n } else { 0.0 } + n));
    }
    for (l, (i, o)) in actor.into_iter().enumerate() {
        out.push((Product::Forward, i, o, utd + 1.0 + 0.5));
        out.push((Product::WeightGrad, i, o, 1.5));
        if l > 0 {
            out.push((Product::InputGrad, i, o, 1.5));
        }
    }
    out
}

/// FLOPs of [`agent_step_products`] at batch `BATCH` (2 per multiply-add).
pub fn agent_step_flops(n: usize, utd: usize, hidden: usize) -> f64 {
    agent_step_products(n, utd, hidden).iter().map(|(_, i, o, k)| 2.0 * BATCH as f64 * *i as f64 * *o as f64 * k).sum()
}

/// Seconds per repetition of `f(reps)` (which runs `reps` of them), median of `rounds`.
fn timed(rounds: usize, reps: usize, mut f: impl FnMut(usize) -> Result<()>) -> Result<f64> {
    let mut times = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let t0 = Instant::now();
        f(reps)?;
        times.push(t0.elapsed().as_secs_f64() / reps as f64);
    }
    Ok(median(times))
}

/// Seconds for the agent step's matmuls alone (median of `rounds`), each
/// product called as the layers call it (`fused::product`: the same shape,
/// operand layout and gemm call, into buffers made once): the step's GEMM
/// floor, on this thread (`threads` 1) or with the products shared by the two
/// threads of the learner's pool (`threads` 2, `nets::join`: half on each).
pub fn gemm_floor(n: usize, utd: usize, hidden: usize, rounds: usize, threads: usize) -> Result<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut rand = |len: usize| -> Vec<f32> { (0..len).map(|_| rng.gen_range(-1.0..1.0)).collect() };
    let mut total = 0.0;
    for (kind, i, o, k) in agent_step_products(n, utd, hidden) {
        let dims = (BATCH, i, o);
        let (lhs, rhs, dst) = match kind {
            Product::Forward => (rand(BATCH * i), rand(i * o), BATCH * o),
            Product::InputGrad => (rand(BATCH * o), rand(i * o), BATCH * i),
            Product::WeightGrad => (rand(BATCH * i), rand(BATCH * o), i * o),
        };
        let (mut d1, mut d2) = (vec![0f32; dst], vec![0f32; dst]);
        let t = timed(rounds, 50, |reps| {
            let run = |count: usize, d: &mut [f32]| {
                for _ in 0..count {
                    fused::product(kind, &lhs, &rhs, dims, d);
                    std::hint::black_box(&mut *d);
                }
            };
            if threads >= 2 {
                crate::nets::join(|| run(reps / 2, &mut d1), || run(reps - reps / 2, &mut d2));
            } else {
                run(reps, &mut d1);
            }
            Ok(())
        })?;
        total += t * k;
    }
    Ok(total)
}

/// The floor as it was first measured: every product (backward ones too)
/// timed as a forward-shaped `[B, in]·[in, out]` candle matmul, output
/// allocated each time. Printed beside [`gemm_floor`] for comparison with
/// the earlier reports.
pub fn gemm_floor_forward_shaped(n: usize, utd: usize, hidden: usize, rounds: usize, threads: usize) -> Result<f64> {
    let dev = Device::Cpu;
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut rand = |r: usize, c: usize| -> Result<candle_core::Tensor> {
        let v: Vec<f32> = (0..r * c).map(|_| rng.gen_range(-1.0..1.0)).collect();
        Ok(candle_core::Tensor::from_vec(v, (r, c), &dev)?)
    };
    let mut total = 0.0;
    for (_, i, o, k) in agent_step_products(n, utd, hidden) {
        let (x, w) = (rand(BATCH, i)?, rand(i, o)?);
        let products = |count: usize| -> Result<()> {
            for _ in 0..count {
                std::hint::black_box(x.matmul(&w)?);
            }
            Ok(())
        };
        let t = timed(rounds, 50, |reps| {
            if threads >= 2 {
                let (a, b) = crate::nets::join(|| products(reps / 2), || products(reps - reps / 2));
                a.and(b)
            } else {
                products(reps)
            }
        })?;
        total += t * k;
    }
    Ok(total)
}

/// The printable report: agent-step time for (N=2, UTD=1) and (N=10, UTD=5),
/// single-threaded and with the ensemble split over two threads, each beside
/// its GEMM floor on the same threads: step ÷ floor is the median of the
/// rounds' own ratios (a round times its steps, then its floor), plus acting.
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
        // Round by round, each step timing right beside its floor on the same
        // threads, so a host whose speed drifts between seconds (shared
        // machines do) moves both: the ratio is taken per round.
        let mut learners = [learner(n, 256, 1, false)?, learner(n, 256, 1, true)?];
        let (mut steps_t, mut floors, mut ratios) = ([vec![], vec![]], [vec![], vec![]], [vec![], vec![]]);
        for _ in 0..rounds {
            for (k, l) in learners.iter_mut().enumerate() {
                let t = time_agent_step(l, utd, 1, steps)?;
                let floor = gemm_floor(n, utd, 256, 1, k + 1)?;
                steps_t[k].push(t);
                floors[k].push(floor);
                ratios[k].push(t / floor);
            }
        }
        let flops = agent_step_flops(n, utd, 256);
        for (k, times) in steps_t.iter().enumerate() {
            let t = median(times.clone());
            out += &format!(
                "agent step N={n:<2} UTD={utd} {:<13} {:8.2} ms  {:6.1} GFLOP/s\n",
                if k == 1 { "(2 threads)" } else { "(1 thread)" },
                t * 1e3,
                flops / t / 1e9
            );
        }
        out += &format!("  its matmuls: {:.2} GFLOP\n", flops / 1e9);
        for k in 0..2 {
            let (threads, s) = (k + 1, if k == 0 { "" } else { "s" });
            let floor = median(floors[k].clone());
            let (lo, hi) = ratios[k].iter().fold((f64::INFINITY, 0f64), |(lo, hi), &r| (lo.min(r), hi.max(r)));
            out += &format!(
                "  its sgemms alone on {threads} thread{s}, as the layers call them: {:.2} ms ({:.1} GFLOP/s): \
                 step ({threads} thread{s}) ÷ floor {:.2} (median of the rounds' own ratios; range {lo:.2}–{hi:.2})\n",
                floor * 1e3,
                flops / floor / 1e9,
                median(ratios[k].clone())
            );
            let shaped = gemm_floor_forward_shaped(n, utd, 256, rounds, threads)?;
            out += &format!(
                "    (all as forward-shaped candle matmuls, the earlier floor: {:.2} ms; the step's median ÷ it {:.2}, \
                 timed apart)\n",
                shaped * 1e3,
                median(steps_t[k].clone()) / shaped
            );
        }
    }
    let l = learner(2, 256, 1, false)?;
    out += &format!("actor act batch 1              {:8.2} us\n", time_act(&l, rounds)? * 1e6);
    Ok(out)
}

#[cfg(test)]
mod tests {
    #[test]
    fn flop_count_of_the_n10_utd5_step() {
        // Critic member 43→256→256→1, actor 39→256→256→4, batch 256: the
        // forward FLOPs of a pass (fc, fa) and of its first layer (c1, a1).
        let (fc, fa) = (2.0 * 256.0 * 76800.0, 2.0 * 256.0 * 76544.0);
        let (c1, a1) = (2.0 * 256.0 * 43.0 * 256.0, 2.0 * 256.0 * 39.0 * 256.0);
        // Critic updates: the actor, 2 targets and 10 members forward, the
        // members' weight and (below the first layer) input gradients; actor update: 10 critics
        // forward and input gradients, the actor forward, its weight and
        // input gradients; half a BC step.
        let critic_updates = 5.0 * (fa + 12.0 * fc + 10.0 * fc + 10.0 * (fc - c1));
        let actor_update = 10.0 * fc + 10.0 * fc + fa + fa + (fa - a1);
        let bc = 0.5 * (fa + fa + (fa - a1));
        let got = super::agent_step_flops(10, 5, 256);
        let want = critic_updates + actor_update + bc;
        assert!((got - want).abs() < 1.0, "{got} vs {want}");
        assert!((6.5e9..7.5e9).contains(&got), "{got}");
    }
}
