//! The worker pool that steps vectorised envs and runs evaluation episodes.
//!
//! Lockstep collection hands the pool a job every agent step (~0.3–0.6 ms of
//! physics per env), so what matters is how fast a job starts and how fast the
//! caller learns it is over. A general pool (rayon) parks the calling thread
//! on a futex and wakes sleeping workers one by one: ~10–20 µs to start and
//! ~30 µs to return per step, 7 % of a 2-env step on this machine. Here the
//! caller is one of the `threads` runners itself, the `threads − 1` helpers
//! spin for a short while after each job before they park, and the caller
//! spins (then yields) until the helpers are done.
//!
//! Items are handed out one at a time from a shared counter to whichever
//! runner is free, so a slow item does not hold up the items behind it;
//! results come back in item order, whatever ran them.

use anyhow::{bail, Result};
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle helper keeps spinning for the next job before it parks.
const SPIN: Duration = Duration::from_micros(200);

/// A job as the helpers see it: called with the helper's index.
type Job = &'static (dyn Fn(usize) + Sync);

/// The current job, as one value: a helper reads all three together.
struct Slot {
    generation: u64,
    job: Option<Job>,
    /// Helpers `0..runners` take part in the job.
    runners: usize,
}

struct Shared {
    /// `slot.generation`, for spinning on without the lock.
    generation: AtomicU64,
    slot: Mutex<Slot>,
    /// Helpers of the current job that have not finished it.
    pending: AtomicUsize,
    panic: Mutex<Option<Box<dyn std::any::Any + Send>>>,
    stop: AtomicBool,
    park: Mutex<()>,
    wake: Condvar,
}

/// Worker threads: `threads` = 1 runs everything on the calling thread;
/// otherwise the caller and `threads − 1` helper threads.
pub struct Workers {
    threads: usize,
    shared: Arc<Shared>,
    helpers: Vec<JoinHandle<()>>,
    /// One job at a time, whoever calls.
    busy: Mutex<()>,
}

impl Workers {
    pub fn new(threads: usize) -> Result<Self> {
        if threads == 0 {
            bail!("a worker pool needs at least one thread");
        }
        let shared = Arc::new(Shared {
            generation: AtomicU64::new(0),
            slot: Mutex::new(Slot { generation: 0, job: None, runners: 0 }),
            pending: AtomicUsize::new(0),
            panic: Mutex::new(None),
            stop: AtomicBool::new(false),
            park: Mutex::new(()),
            wake: Condvar::new(),
        });
        let mut helpers = Vec::new();
        for index in 0..threads - 1 {
            let s = shared.clone();
            let spawned =
                std::thread::Builder::new().name(format!("hammerlab-env-{index}")).spawn(move || helper(&s, index));
            match spawned {
                Ok(h) => helpers.push(h),
                Err(e) => {
                    // The ones already started are stopped by the drop of this partial pool.
                    drop(Workers { threads, shared, helpers, busy: Mutex::new(()) });
                    bail!("cannot start {threads} env worker threads: {e}");
                }
            }
        }
        Ok(Workers { threads, shared, helpers, busy: Mutex::new(()) })
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    /// `f(i, &mut items[i])` for every item, on at most `parallel` threads at
    /// once (capped at the pool's threads, the caller among them); results in
    /// item order, whatever the threads.
    pub fn map_mut<T, R, F>(&self, items: &mut [T], parallel: usize, f: F) -> Vec<R>
    where
        T: Send,
        R: Send,
        F: Fn(usize, &mut T) -> R + Sync,
    {
        let n = items.len();
        let runners = parallel.clamp(1, self.threads).min(n.max(1));
        if runners == 1 {
            return items.iter_mut().enumerate().map(|(i, item)| f(i, item)).collect();
        }
        let cells: Vec<Mutex<(&mut T, Option<R>)>> = items.iter_mut().map(|t| Mutex::new((t, None))).collect();
        let next = AtomicUsize::new(0);
        let run = |_: usize| loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(cell) = cells.get(i) else { break };
            let mut cell = cell.lock().unwrap_or_else(|p| p.into_inner());
            let r = f(i, &mut *cell.0);
            cell.1 = Some(r);
        };
        self.run_on(runners - 1, &run);
        cells
            .into_iter()
            .map(|c| c.into_inner().unwrap_or_else(|p| p.into_inner()).1.expect("every item run"))
            .collect()
    }

    /// `job` on the caller and on helpers `0..helpers` at once; returns when
    /// all of them are done, re-raising the first panic of any of them.
    fn run_on(&self, helpers: usize, job: &(dyn Fn(usize) + Sync)) {
        let _one = self.busy.lock().unwrap_or_else(|p| p.into_inner());
        let s = &*self.shared;
        // SAFETY: the reference is handed to the helpers only for this job,
        // and this function does not return (nor unwind) before every helper
        // of it has finished with it (`pending` back at 0, below).
        let job: Job = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), Job>(job) };
        s.pending.store(helpers, Ordering::Relaxed);
        {
            let mut slot = s.slot.lock().unwrap_or_else(|p| p.into_inner());
            slot.generation += 1;
            slot.job = Some(job);
            slot.runners = helpers;
            // Under the park lock, so a helper about to park sees the new generation.
            let _g = s.park.lock().unwrap_or_else(|p| p.into_inner());
            s.generation.store(slot.generation, Ordering::Release);
            s.wake.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| job(usize::MAX)));
        let start = Instant::now();
        while s.pending.load(Ordering::Acquire) != 0 {
            if start.elapsed() < SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        s.slot.lock().unwrap_or_else(|p| p.into_inner()).job = None;
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if let Some(p) = s.panic.lock().unwrap_or_else(|p| p.into_inner()).take() {
            resume_unwind(p);
        }
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        {
            let _g = self.shared.park.lock().unwrap_or_else(|p| p.into_inner());
            self.shared.stop.store(true, Ordering::Release);
            self.shared.wake.notify_all();
        }
        for h in self.helpers.drain(..) {
            let _ = h.join();
        }
    }
}

/// A helper: wait for the next generation (spinning for [`SPIN`], then
/// parked), run the job if it is one of its runners, report done.
fn helper(s: &Shared, index: usize) {
    let mut seen = 0u64;
    loop {
        let start = Instant::now();
        let mut spins = 0u32;
        loop {
            if s.generation.load(Ordering::Acquire) != seen || s.stop.load(Ordering::Acquire) {
                break;
            }
            spins = spins.wrapping_add(1);
            if spins % 64 != 0 || start.elapsed() < SPIN {
                std::hint::spin_loop();
                continue;
            }
            let mut g = s.park.lock().unwrap_or_else(|p| p.into_inner());
            while s.generation.load(Ordering::Acquire) == seen && !s.stop.load(Ordering::Acquire) {
                g = s.wake.wait(g).unwrap_or_else(|p| p.into_inner());
            }
        }
        if s.stop.load(Ordering::Acquire) {
            return;
        }
        // The newest job: a helper that was not a runner of the ones it missed
        // had nothing to do in them (the caller waits for every runner).
        let (generation, job, runners) = {
            let slot = s.slot.lock().unwrap_or_else(|p| p.into_inner());
            (slot.generation, slot.job, slot.runners)
        };
        seen = generation;
        if index < runners {
            if let Some(job) = job {
                if let Err(p) = catch_unwind(AssertUnwindSafe(|| job(index))) {
                    s.panic.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(p);
                }
            }
            s.pending.fetch_sub(1, Ordering::Release);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_once_in_order_on_any_threads() {
        for threads in [1, 2, 3, 5] {
            let w = Workers::new(threads).unwrap();
            for round in 0..200u64 {
                let mut items: Vec<u64> = (0..7).collect();
                let out = w.map_mut(&mut items, threads, |i, x| {
                    *x += round;
                    (i, *x * 2)
                });
                let want: Vec<(usize, u64)> = (0..7).map(|i| (i as usize, (i + round) * 2)).collect();
                assert_eq!(out, want, "{threads} threads, round {round}");
                assert_eq!(items, (0..7).map(|i| i + round).collect::<Vec<_>>());
            }
        }
    }

    #[test]
    fn runners_are_capped_by_parallel_and_the_pool() {
        let w = Workers::new(3).unwrap();
        let ids = |w: &Workers, parallel: usize| {
            let mut items = vec![0u8; 64];
            let out = w.map_mut(&mut items, parallel, |_, _| {
                std::thread::sleep(Duration::from_micros(200));
                std::thread::current().id()
            });
            let mut distinct = out.clone();
            distinct.sort_by_key(|t| format!("{t:?}"));
            distinct.dedup();
            (out, distinct.len())
        };
        let me = std::thread::current().id();
        let (out, n) = ids(&w, 1);
        assert!(n == 1 && out[0] == me, "parallel 1 runs on the caller");
        assert!(ids(&w, 2).1 <= 2);
        assert!(ids(&w, 9).1 <= 3);
    }

    #[test]
    fn a_panic_in_an_item_reaches_the_caller_and_the_pool_goes_on() {
        let w = Workers::new(2).unwrap();
        for bad in [0usize, 5] {
            let mut items = vec![0u32; 6];
            let r = catch_unwind(AssertUnwindSafe(|| {
                w.map_mut(&mut items, 2, |i, _| {
                    if i == bad {
                        panic!("item {i} failed");
                    }
                    i
                })
            }));
            let msg = r.expect_err("the panic was lost");
            assert_eq!(msg.downcast_ref::<String>().map(String::as_str), Some(format!("item {bad} failed").as_str()));
        }
        let mut items = vec![1u32; 4];
        assert_eq!(w.map_mut(&mut items, 2, |i, x| *x + i as u32), vec![1, 2, 3, 4]);
    }

    #[test]
    fn parked_helpers_wake_for_the_next_job() {
        let w = Workers::new(2).unwrap();
        let mut items = vec![0u8; 2];
        for _ in 0..3 {
            std::thread::sleep(SPIN * 10);
            // Both items wait for each other: only two runners at once finish.
            let met = AtomicUsize::new(0);
            w.map_mut(&mut items, 2, |_, _| {
                met.fetch_add(1, Ordering::SeqCst);
                let t0 = Instant::now();
                while met.load(Ordering::SeqCst) < 2 {
                    assert!(t0.elapsed() < Duration::from_secs(10), "the helper never woke");
                    std::hint::spin_loop();
                }
            });
        }
    }
}
