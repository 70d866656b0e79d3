//! Several copies of an env stepped together by a pool of worker threads.
//!
//! [`Env`] is what the workers need of an env: reset, step, and whether a step
//! ended the episode. [`VecEnv`] holds `num_envs` of them, each with its own
//! seed, and steps them in lockstep: one action per env in, one outcome per env
//! out, in env order, with an env whose episode ended reset at once (the
//! outcome still carries the episode's last observation, for bootstrapping).
//! Every env owns its simulator and RNG, so the outcomes do not depend on how
//! many threads step them: `env_threads` is speed only.
//!
//! [`Workers`] is the pool itself, shared with the evaluation of the same run
//! (evaluation episodes are independent jobs on the same threads).

use crate::snapshot::{Resumable, State};
use anyhow::{bail, Result};
use std::sync::Arc;

pub use crate::base::workers::Workers;
pub use crate::envs::spaces::{ActionSpace, Spaces};

/// An env as the vectorised workers step it.
pub trait Env: Send {
    type Action: Sync;
    /// Its observation and action spaces.
    fn spaces(&self) -> Spaces;
    /// One step's outcome (observation after the step, reward, flags).
    type Out: Send;
    /// Start a new episode; the start state comes from the env's own RNG.
    fn reset_episode(&mut self) -> Result<()>;
    fn step_with(&mut self, action: &Self::Action) -> Result<Self::Out>;
    /// The step ended the episode (terminal or time limit).
    fn ends_episode(out: &Self::Out) -> bool;
}

/// `num_envs` envs stepped in lockstep on `env_threads` of a [`Workers`] pool.
pub struct VecEnv<E> {
    envs: Vec<E>,
    workers: Arc<Workers>,
    env_threads: usize,
}

impl<E: Env> VecEnv<E> {
    /// `envs` (each already reset, with its own seed) stepped by up to
    /// `env_threads` threads of `workers`.
    pub fn new(envs: Vec<E>, workers: Arc<Workers>, env_threads: usize) -> Result<Self> {
        if envs.is_empty() {
            bail!("a vectorised env needs at least one env");
        }
        if env_threads == 0 {
            bail!("env_threads must be at least 1");
        }
        Ok(VecEnv { envs, workers, env_threads })
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    pub fn envs(&self) -> &[E] {
        &self.envs
    }

    pub fn envs_mut(&mut self) -> &mut [E] {
        &mut self.envs
    }

    /// Step envs `0..actions.len()` (a prefix: the last rollout of a run may
    /// need fewer) with their actions; an env whose episode ended is reset.
    pub fn step(&mut self, actions: &[E::Action]) -> Result<Vec<E::Out>> {
        if actions.len() > self.envs.len() {
            bail!("{} actions for {} envs", actions.len(), self.envs.len());
        }
        let active = &mut self.envs[..actions.len()];
        let outs = self.workers.map_mut(active, self.env_threads, |i, env| -> Result<E::Out> {
            let out = env.step_with(&actions[i])?;
            if E::ends_episode(&out) {
                env.reset_episode()?;
            }
            Ok(out)
        });
        outs.into_iter().collect()
    }
}

/// Each env's state under its own key: env 0 under `key` itself (so a run of
/// one env keeps the snapshot layout of a plain env), env k under `key/k`.
impl<E: Env + Resumable> Resumable for VecEnv<E> {
    fn save_state(&self, st: &mut State, key: &str) -> Result<()> {
        for (k, env) in self.envs.iter().enumerate() {
            env.save_state(st, &env_key(key, k))?;
        }
        Ok(())
    }

    fn load_state(&mut self, st: &State, key: &str) -> Result<()> {
        for (k, env) in self.envs.iter_mut().enumerate() {
            env.load_state(st, &env_key(key, k))?;
        }
        Ok(())
    }
}

fn env_key(key: &str, k: usize) -> String {
    if k == 0 {
        key.to_string()
    } else {
        format!("{key}/{k}")
    }
}

/// `Env` for an env whose `reset()` returns a `Result` and whose `step` takes
/// the action by reference; `$ends` tells an episode end from the outcome.
macro_rules! env_by_ref {
    ($env:ty, $act:ty, $out:ty, $spaces:expr, $ends:expr) => {
        impl Env for $env {
            type Action = $act;
            type Out = $out;
            fn spaces(&self) -> Spaces {
                let spaces: fn(&$env) -> Spaces = $spaces;
                spaces(self)
            }
            fn reset_episode(&mut self) -> Result<()> {
                self.reset().map(|_| ())
            }
            fn step_with(&mut self, action: &$act) -> Result<$out> {
                self.step(action)
            }
            fn ends_episode(out: &$out) -> bool {
                let ends: fn(&$out) -> bool = $ends;
                ends(out)
            }
        }
    };
}

/// `Env` for a discrete env: `reset()` cannot fail, `step` takes an action index.
macro_rules! env_discrete {
    ($env:ty, $out:ty, $spaces:expr) => {
        impl Env for $env {
            type Action = usize;
            type Out = $out;
            fn spaces(&self) -> Spaces {
                let spaces: fn(&$env) -> Spaces = $spaces;
                spaces(self)
            }
            fn reset_episode(&mut self) -> Result<()> {
                self.reset();
                Ok(())
            }
            fn step_with(&mut self, action: &usize) -> Result<$out> {
                self.step(*action)
            }
            fn ends_episode(out: &$out) -> bool {
                out.terminated || out.truncated
            }
        }
    };
}

use crate::envs::{cartpole, fetch, gridworlds, hammer, recorded};
env_by_ref!(recorded::RecordedEnv, [f32; 4], hammer::StepOut, |_| hammer::HammerConfig::spaces(), |o| o.done);
env_by_ref!(hammer::HammerEnv, [f32; 4], hammer::StepOut, |_| hammer::HammerConfig::spaces(), |o| o.done);
env_by_ref!(fetch::FetchEnv, [f32; fetch::ACT_DIM], fetch::FetchStep, |e| e.config().spaces(), |o| o.truncated);
env_discrete!(cartpole::CartPole, cartpole::Step, |_| cartpole::CartPoleConfig::spaces());
env_discrete!(gridworlds::GridEnv, gridworlds::GridStep, gridworlds::GridEnv::spaces);

#[cfg(test)]
mod tests {
    use super::*;

    /// A counter env: the observation is a hash of (seed, steps), episodes of 3.
    /// With `meet`, each step waits (up to 5 s) until as many steps as the
    /// counter's target have started: two envs that are stepped on one thread
    /// one after the other never meet.
    struct Counter {
        seed: u64,
        t: u64,
        thread: Option<std::thread::ThreadId>,
        meet: Option<(Arc<std::sync::atomic::AtomicUsize>, usize)>,
        met: bool,
    }

    impl Env for Counter {
        type Action = u64;
        type Out = (u64, bool);
        fn spaces(&self) -> Spaces {
            Spaces { obs_dim: 1, action: ActionSpace::Discrete(1), goal_dim: None }
        }
        fn reset_episode(&mut self) -> Result<()> {
            self.t = 0;
            Ok(())
        }
        fn step_with(&mut self, a: &u64) -> Result<(u64, bool)> {
            self.t += 1;
            self.thread = Some(std::thread::current().id());
            if let Some((count, target)) = &self.meet {
                use std::sync::atomic::Ordering::SeqCst;
                count.fetch_add(1, SeqCst);
                let until = std::time::Instant::now() + std::time::Duration::from_secs(5);
                while count.load(SeqCst) < *target && std::time::Instant::now() < until {
                    std::thread::yield_now();
                }
                self.met = count.load(SeqCst) >= *target;
            }
            Ok((self.seed * 1000 + self.t * 10 + a, self.t == 3))
        }
        fn ends_episode(out: &(u64, bool)) -> bool {
            out.1
        }
    }

    fn counters(n: u64) -> Vec<Counter> {
        (0..n).map(|seed| Counter { seed, t: 0, thread: None, meet: None, met: false }).collect()
    }

    #[test]
    fn outcomes_in_env_order_whatever_the_threads() {
        let mut runs = Vec::new();
        for threads in [1, 2, 3] {
            let workers = Arc::new(Workers::new(threads).unwrap());
            let mut v = VecEnv::new(counters(5), workers, threads).unwrap();
            let mut outs = Vec::new();
            for step in 0..7u64 {
                let acts: Vec<u64> = (0..5).map(|k| (step + k) % 10).collect();
                outs.push(v.step(&acts).unwrap());
            }
            // The 4th step of env 2: its episode ended at the 3rd, so t restarted.
            assert_eq!(outs[3][2], (2000 + 10 + 5, false));
            assert_eq!(outs[2][2], (2000 + 30 + 4, true));
            runs.push(outs);
        }
        assert_eq!(runs[0], runs[1]);
        assert_eq!(runs[0], runs[2]);
    }

    #[test]
    fn two_threads_step_envs_at_once_and_a_prefix_only() {
        let workers = Arc::new(Workers::new(2).unwrap());
        let mut envs = counters(4);
        // The first env of each half waits for the other: both halves run at once.
        let count = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        for k in [0, 2] {
            envs[k].meet = Some((count.clone(), 2));
        }
        let mut v = VecEnv::new(envs, workers, 2).unwrap();
        v.step(&[0, 0, 0, 0]).unwrap();
        assert!(v.envs()[0].met && v.envs()[2].met, "env_threads=2 did not step the two halves at once");
        let ids: Vec<_> = v.envs().iter().map(|e| e.thread.unwrap()).collect();
        assert_ne!(ids[0], ids[2]);
        assert!(ids.contains(&std::thread::current().id()), "the caller is one of the two runners");
        for e in v.envs_mut() {
            e.meet = None;
        }
        let outs = v.step(&[1, 1]).unwrap();
        assert_eq!(outs.len(), 2);
        assert_eq!(v.envs()[1].t, 2);
        assert_eq!(v.envs()[2].t, 1, "env 2 was not in the prefix");
        assert!(v.step(&[0; 5]).is_err());
    }

    #[test]
    fn one_thread_runs_on_the_caller() {
        let workers = Arc::new(Workers::new(1).unwrap());
        let mut v = VecEnv::new(counters(3), workers, 4).unwrap();
        v.step(&[0, 0, 0]).unwrap();
        let me = std::thread::current().id();
        assert!(v.envs().iter().all(|e| e.thread == Some(me)));
        assert!(Workers::new(0).is_err());
    }
}
