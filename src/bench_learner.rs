//! `hammerlab bench-learner`: the off-policy learner's cost per agent step.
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
use candle_core::{Device, Tensor, Var, D};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::buffers::{Batch, ReplayBuffer, ReplayConfig};
use crate::nets::{
    soft_update, Actor, ActorConfig, Adam, AdamConfig, CriticConfig, CriticEnsemble, Grad, Params,
};

const OBS: usize = 39;
const ACT: usize = 4;
const BATCH: usize = 256;
const STD: f64 = 0.1;
const CLIP: f64 = 0.3;
const TAU: f64 = 0.005;

/// The networks and optimisers of one off-policy agent.
pub struct Learner {
    pub actor: Actor,
    pub critic: CriticEnsemble,
    pub target: CriticEnsemble,
    actor_opt: Adam,
    /// One Adam per critic (Adam is elementwise, so this is one Adam over all).
    critic_opts: Vec<Adam>,
    /// Split the critic ensemble over two threads in the critic update.
    pub split_threads: bool,
    rng: ChaCha8Rng,
}

impl Learner {
    pub fn new(num_critics: usize, hidden: usize, seed: u64) -> Result<Self> {
        let dev = Device::Cpu;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut acfg = ActorConfig::off_policy(OBS, ACT);
        acfg.hidden = hidden;
        let actor = Actor::new(&acfg, &dev, &mut rng)?;
        let ccfg = CriticConfig {
            obs_dim: OBS,
            act_dim: ACT,
            hidden,
            num_critics,
        };
        let critic = CriticEnsemble::new(&ccfg, &dev, &mut rng)?;
        let target = critic.deep_clone()?;
        let actor_opt = Adam::new(actor.vars(), AdamConfig::new(1e-4));
        let critic_opts = (0..num_critics)
            .map(|i| Adam::new(critic.member_vars(i), AdamConfig::new(1e-4)))
            .collect();
        Ok(Self {
            actor,
            critic,
            target,
            actor_opt,
            critic_opts,
            split_threads: false,
            rng,
        })
    }

    /// One critic update; returns the loss.
    pub fn update_critic(&mut self, b: &Batch) -> Result<f32> {
        let n = self.critic.len();
        let next_a = self
            .actor
            .dist_with(&b.next_obs, Some(STD), Grad::Frozen)?
            .sample(Some(CLIP), &mut self.rng)?;
        let [i, j] = self.target.random_pair(&mut self.rng);
        let xn = CriticEnsemble::input(&b.next_obs, &next_a)?;
        let target = &self.target;
        let (qi, qj) = if self.split_threads {
            crate::nets::join(
                || target.forward_member(i, &xn, Grad::Frozen),
                || target.forward_member(j, &xn, Grad::Frozen),
            )
        } else {
            (
                target.forward_member(i, &xn, Grad::Frozen),
                target.forward_member(j, &xn, Grad::Frozen),
            )
        };
        let y = (&b.rew + b.discount.mul(&qi?.minimum(&qj?)?)?)?.detach();
        let x = CriticEnsemble::input(&b.obs, &b.act)?;
        let (critic, target, y, x) = (&self.critic, &self.target, &y, &x);
        // Members lo..hi: Σ MSE, one backward, each member's Adam step and EMA.
        // Members are independent given y, so halves can run on two threads.
        let run = move |lo: usize, opts: &mut [Adam]| -> candle_core::Result<f32> {
            let mut total: Option<Tensor> = None;
            for m in lo..lo + opts.len() {
                let l = (critic.forward_member(m, x, Grad::Track)? - y)?
                    .sqr()?
                    .mean_all()?;
                total = Some(match total {
                    None => l,
                    Some(t) => (t + l)?,
                });
            }
            let Some(total) = total else { return Ok(0.0) };
            let grads = total.backward()?;
            for (k, opt) in opts.iter_mut().enumerate() {
                opt.step(&grads)?;
                soft_update(
                    &critic.member_vars(lo + k),
                    &target.member_vars(lo + k),
                    TAU,
                )?;
            }
            total.to_scalar::<f32>()
        };
        let loss = if self.split_threads && n > 1 {
            let half = n / 2;
            let (first, second) = self.critic_opts.split_at_mut(half);
            let (l1, l2) = crate::nets::join(|| run(0, first), || run(half, second));
            l1? + l2?
        } else {
            run(0, &mut self.critic_opts)?
        };
        Ok(loss)
    }

    /// One actor update: −(1/N) Σ_i Q_i(s, a), a ~ π(s) (clip 0.3); critics frozen.
    pub fn update_actor(&mut self, obs: &Tensor) -> Result<f32> {
        let a = self
            .actor
            .dist(obs, Some(STD))?
            .sample(Some(CLIP), &mut self.rng)?;
        let n = self.critic.len();
        if !self.split_threads || n < 2 {
            let all: Vec<usize> = (0..n).collect();
            let q = self.critic.forward_members(obs, &a, &all, Grad::Frozen)?;
            let loss = q.mean_all()?.neg()?;
            self.actor_opt.step(&loss.backward()?)?;
            return Ok(loss.to_scalar::<f32>()?);
        }
        // Two-stage backprop so the critics can run on two threads: first
        // G = ∂loss/∂a through the frozen critics (halves in parallel), then
        // the actor's gradient from the surrogate Σ a ⊙ sg(G).
        let a_leaf = Var::from_tensor(&a.detach())?;
        let x = CriticEnsemble::input(obs, a_leaf.as_tensor())?;
        let (critic, x, a_leaf) = (&self.critic, &x, &a_leaf);
        let half_grad = move |lo: usize, hi: usize| -> candle_core::Result<(f32, Tensor)> {
            let mut total: Option<Tensor> = None;
            for m in lo..hi {
                let q = critic.forward_member(m, x, Grad::Frozen)?.sum_all()?;
                total = Some(match total {
                    None => q,
                    Some(t) => (t + q)?,
                });
            }
            let total = total.expect("non-empty half");
            let g = total.backward()?;
            let g = g
                .get(a_leaf.as_tensor())
                .expect("gradient reaches the action")
                .clone();
            Ok((total.to_scalar::<f32>()?, g))
        };
        let (r1, r2) = crate::nets::join(|| half_grad(0, n / 2), || half_grad(n / 2, n));
        let ((s1, g1), (s2, g2)) = (r1?, r2?);
        let scale = -1.0 / (n * obs.dim(0)?) as f64;
        let g = ((g1 + g2)? * scale)?;
        let surrogate = (&a * g)?.sum_all()?;
        self.actor_opt.step(&surrogate.backward()?)?;
        Ok(((s1 + s2) as f64 * scale) as f32)
    }

    /// One BC step: −mean_b Σ_d log π(a|s).
    pub fn update_bc(&mut self, b: &Batch) -> Result<f32> {
        let lp = self
            .actor
            .dist(&b.obs, Some(STD))?
            .log_prob(&b.act)?
            .sum(D::Minus1)?;
        let loss = lp.mean_all()?.neg()?;
        self.actor_opt.step(&loss.backward()?)?;
        Ok(loss.to_scalar::<f32>()?)
    }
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
        let obs: Vec<Vec<f32>> = (0..51)
            .map(|_| (0..OBS).map(|_| rng.gen_range(-1.0..1.0)).collect())
            .collect();
        let act: Vec<Vec<f32>> = (0..50)
            .map(|_| (0..ACT).map(|_| rng.gen_range(-1.0..1.0)).collect())
            .collect();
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
pub fn time_agent_step(
    learner: &mut Learner,
    utd: usize,
    rounds: usize,
    steps: usize,
) -> Result<f64> {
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
                l.update_bc(&d)?;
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
            let mut l = Learner::new(n, 256, 1)?;
            l.split_threads = split;
            let t = time_agent_step(&mut l, utd, rounds, steps)?;
            out += &format!(
                "agent step N={n:<2} UTD={utd} {:<13} {:8.2} ms\n",
                if split { "(2 threads)" } else { "(1 thread)" },
                t * 1e3
            );
        }
    }
    let l = Learner::new(2, 256, 1)?;
    out += &format!(
        "actor act batch 1              {:8.2} us\n",
        time_act(&l, rounds)? * 1e6
    );
    Ok(out)
}
