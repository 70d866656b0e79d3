//! The worker pool: the threads that step vectorised envs, run evaluation
//! episodes and split the learner's critic ensemble (`nets::join`).
//!
//! Lockstep collection hands the pool a job every agent step (~0.3–0.6 ms of
//! physics per env), the learner one every critic update: what matters is how
//! fast a job starts and how fast the caller learns it is over. A general pool
//! (rayon) parks the calling thread on a futex and wakes sleeping workers one
//! by one: ~10–20 µs to start and ~30 µs to return per step, 7 % of a 2-env
//! step on this machine. Here the caller is one of the `threads` runners
//! itself, the `threads − 1` helpers wait for the next job a short while
//! (20 µs busy, then yielding the core between looks, 200 µs in all) before
//! they park, and the caller waits for the helpers the same way. The yielding
//! keeps a sweep's jobs that share the cores from starving each other.
//!
//! Items are handed out one at a time from a shared counter to whichever
//! runner is free, so a slow item does not hold up the items behind it;
//! results come back in item order, whatever ran them.

use anyhow::{bail, Result};
use std::cell::Cell;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a waiting thread (a helper for the next job, the caller for the
/// helpers) keeps looking before it parks.
const SPIN: Duration = Duration::from_micros(200);
/// The first part of [`SPIN`] is a busy loop; after it the waiting thread
/// yields between looks, so that another process's threads (a sweep's other
/// job) get the core while it waits.
const BUSY: Duration = Duration::from_micros(20);

/// One look's pause while waiting `since` this long.
fn pause(since: Duration) {
    if since < BUSY {
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
}

/// The index a job is called with on the calling thread (helpers get 0, 1, …).
const CALLER: usize = usize::MAX;

thread_local! {
    /// This thread is running an item of some pool's job.
    static IN_JOB: Cell<bool> = const { Cell::new(false) };
}

/// `f()` with [`IN_JOB`] set (and put back as it was, also on a panic).
fn in_job<R>(f: impl FnOnce() -> R) -> R {
    struct Reset(bool);
    impl Drop for Reset {
        fn drop(&mut self) {
            IN_JOB.with(|c| c.set(self.0));
        }
    }
    let _reset = Reset(IN_JOB.with(|c| c.replace(true)));
    f()
}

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
    /// Parking: helpers wait on `wake` for a job, the caller on `done` for the helpers.
    park: Mutex<()>,
    wake: Condvar,
    done: Condvar,
    /// Helpers parked on `wake` (a job is announced to them only then).
    parked: AtomicUsize,
    /// The caller is parked on `done` (the last helper of a job then wakes it).
    caller_parked: AtomicBool,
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
        Self::named(threads, "env")
    }

    /// As [`Workers::new`], the helper threads named `hammerlab-{what}-{i}`.
    pub fn named(threads: usize, what: &str) -> Result<Self> {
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
            done: Condvar::new(),
            parked: AtomicUsize::new(0),
            caller_parked: AtomicBool::new(false),
        });
        let mut helpers = Vec::new();
        for index in 0..threads - 1 {
            let s = shared.clone();
            let spawned =
                std::thread::Builder::new().name(format!("hammerlab-{what}-{index}")).spawn(move || helper(&s, index));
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
        let busy = match (runners > 1).then(|| self.claim()).flatten() {
            Some(g) => g,
            // One runner, or a call from inside a job: here, in order.
            None => return items.iter_mut().enumerate().map(|(i, item)| f(i, item)).collect(),
        };
        let cells: Vec<Mutex<(&mut T, Option<R>)>> = items.iter_mut().map(|t| Mutex::new((t, None))).collect();
        let next = AtomicUsize::new(0);
        let run = |_: usize| loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(cell) = cells.get(i) else { break };
            let mut cell = cell.lock().unwrap_or_else(|p| p.into_inner());
            let r = f(i, &mut *cell.0);
            cell.1 = Some(r);
        };
        self.run_locked(runners - 1, &run, busy);
        cells
            .into_iter()
            .map(|c| c.into_inner().unwrap_or_else(|p| p.into_inner()).1.expect("every item run"))
            .collect()
    }

    /// `a()` on the caller and `b()` on a helper, at once; both results.
    /// A pool of one thread, or a call from inside a job (of any pool), runs
    /// them one after the other; another thread's call waits for the pool.
    pub fn join<A, B, RA, RB>(&self, a: A, b: B) -> (RA, RB)
    where
        A: FnOnce() -> RA + Send,
        B: FnOnce() -> RB + Send,
        RA: Send,
        RB: Send,
    {
        let busy = match (self.threads > 1).then(|| self.claim()).flatten() {
            Some(g) => g,
            None => return (a(), b()),
        };
        let (a, b) = (Mutex::new(Some(a)), Mutex::new(Some(b)));
        let (ra, rb) = (Mutex::new(None), Mutex::new(None));
        let job = |who: usize| {
            if who == CALLER {
                let f = a.lock().unwrap_or_else(|p| p.into_inner()).take().expect("a runs once");
                *ra.lock().unwrap_or_else(|p| p.into_inner()) = Some(f());
            } else {
                let f = b.lock().unwrap_or_else(|p| p.into_inner()).take().expect("b runs once");
                *rb.lock().unwrap_or_else(|p| p.into_inner()) = Some(f());
            }
        };
        self.run_locked(1, &job, busy);
        let ra = ra.into_inner().unwrap_or_else(|p| p.into_inner()).expect("a ran");
        let rb = rb.into_inner().unwrap_or_else(|p| p.into_inner()).expect("b ran");
        (ra, rb)
    }

    /// The pool for one job, waiting while another thread's job runs on it;
    /// none from inside a job of any pool (that call runs in turn, here: a
    /// job never waits for a pool, so pools cannot wait for each other). A
    /// job that panicked leaves the lock poisoned; that says nothing about the pool.
    fn claim(&self) -> Option<MutexGuard<'_, ()>> {
        if IN_JOB.with(Cell::get) {
            return None;
        }
        Some(self.busy.lock().unwrap_or_else(|p| p.into_inner()))
    }

    /// `job` on the caller and on helpers `0..helpers` at once (the pool
    /// held by `_busy`); returns when all of them are done, re-raising the
    /// first panic of any of them.
    fn run_locked(&self, helpers: usize, job: &(dyn Fn(usize) + Sync), _busy: MutexGuard<'_, ()>) {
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
            if s.parked.load(Ordering::Relaxed) > 0 {
                s.wake.notify_all();
            }
        }
        let mine = catch_unwind(AssertUnwindSafe(|| in_job(|| job(CALLER))));
        // The helpers' last items: spin a while, then park until the last one is done.
        let start = Instant::now();
        loop {
            let since = start.elapsed();
            if s.pending.load(Ordering::Acquire) == 0 || since >= SPIN {
                break;
            }
            pause(since);
        }
        if s.pending.load(Ordering::Acquire) != 0 {
            let mut g = s.park.lock().unwrap_or_else(|p| p.into_inner());
            s.caller_parked.store(true, Ordering::SeqCst);
            while s.pending.load(Ordering::SeqCst) != 0 {
                g = s.done.wait(g).unwrap_or_else(|p| p.into_inner());
            }
            s.caller_parked.store(false, Ordering::SeqCst);
        }
        s.slot.lock().unwrap_or_else(|p| p.into_inner()).job = None;
        // Both taken now, so no panic of this job is left for the next one.
        let theirs = s.panic.lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(p) = mine.err().or(theirs) {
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
            if spins % 64 != 0 {
                std::hint::spin_loop();
                continue;
            }
            let since = start.elapsed();
            if since < SPIN {
                pause(since);
                continue;
            }
            let mut g = s.park.lock().unwrap_or_else(|p| p.into_inner());
            s.parked.fetch_add(1, Ordering::Relaxed);
            while s.generation.load(Ordering::Acquire) == seen && !s.stop.load(Ordering::Acquire) {
                g = s.wake.wait(g).unwrap_or_else(|p| p.into_inner());
            }
            s.parked.fetch_sub(1, Ordering::Relaxed);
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
                if let Err(p) = catch_unwind(AssertUnwindSafe(|| in_job(|| job(index)))) {
                    s.panic.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(p);
                }
            }
            // The caller parks only after setting `caller_parked` and seeing
            // `pending` above 0 (both SeqCst, as here): one of the two sees the other.
            if s.pending.fetch_sub(1, Ordering::SeqCst) == 1 && s.caller_parked.load(Ordering::SeqCst) {
                let _g = s.park.lock().unwrap_or_else(|p| p.into_inner());
                s.done.notify_all();
            }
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
        // Both runners panic: one panic comes out, and none is left for the next job.
        let r = catch_unwind(AssertUnwindSafe(|| w.join(|| panic!("a failed"), || panic!("b failed"))));
        assert!(r.is_err());
        let mut items = vec![1u32; 4];
        assert_eq!(w.map_mut(&mut items, 2, |i, x| *x + i as u32), vec![1, 2, 3, 4]);
        assert_eq!(meet(&w), 2, "after a panic the pool still runs two at once");
        let r = catch_unwind(AssertUnwindSafe(|| w.join(|| 1, || panic!("b failed"))));
        assert_eq!(r.expect_err("lost").downcast_ref::<&str>(), Some(&"b failed"));
        assert_eq!(meet(&w), 2);
    }

    /// Two items that each wait (up to 10 s) for the other: how many met.
    fn meet(w: &Workers) -> usize {
        let met = AtomicUsize::new(0);
        let mut items = [0u8; 2];
        let arrive = || {
            met.fetch_add(1, Ordering::SeqCst);
            let t0 = Instant::now();
            while met.load(Ordering::SeqCst) < 2 && t0.elapsed() < Duration::from_secs(10) {
                std::hint::spin_loop();
            }
        };
        w.map_mut(&mut items, 2, |_, _| arrive());
        met.load(Ordering::SeqCst)
    }

    #[test]
    fn join_runs_both_at_once_and_nested_ones_in_turn() {
        let w = Workers::new(2).unwrap();
        let met = AtomicUsize::new(0);
        let arrive = |v: u32| {
            met.fetch_add(1, Ordering::SeqCst);
            let t0 = Instant::now();
            while met.load(Ordering::SeqCst) < 2 {
                assert!(t0.elapsed() < Duration::from_secs(10), "join ran its halves one after the other");
                std::hint::spin_loop();
            }
            v
        };
        let me = std::thread::current().id();
        let (a, b) = w.join(|| (arrive(1), std::thread::current().id()), || (arrive(2), std::thread::current().id()));
        assert_eq!((a.0, b.0), (1, 2));
        assert_eq!(a.1, me, "a runs on the caller");
        assert_ne!(b.1, me);
        // Inside a job the pool is taken: the inner join runs here, in order.
        let (x, y) = w.join(|| w.join(|| 3, || std::thread::current().id()), || 4);
        assert_eq!((x.0, x.1, y), (3, me, 4));
        // Two other threads joining at once: each waits for the pool, neither runs in turn.
        std::thread::scope(|sc| {
            for _ in 0..2 {
                sc.spawn(|| {
                    for _ in 0..50 {
                        let here = std::thread::current().id();
                        let (p, q) = w.join(|| std::thread::current().id(), || std::thread::current().id());
                        assert!(p == here && q != here, "a concurrent join ran its halves in turn");
                    }
                });
            }
        });
        let one = Workers::new(1).unwrap();
        assert_eq!(one.join(|| 5, || std::thread::current().id()), (5, me));
    }

    #[test]
    fn the_caller_waits_out_a_slow_helper() {
        // Item 1 takes far longer than the spin; item 0 holds its runner until
        // 1 has started, so the two run on different threads. When the caller
        // has item 0 (it usually takes the first), it parks and is woken.
        let w = Workers::new(2).unwrap();
        for _ in 0..5 {
            let started = AtomicUsize::new(0);
            let mut items = [0u64, 1];
            let out = w.map_mut(&mut items, 2, |i, x| {
                if i == 0 {
                    while started.load(Ordering::SeqCst) == 0 {
                        std::hint::spin_loop();
                    }
                } else {
                    started.store(1, Ordering::SeqCst);
                    std::thread::sleep(SPIN * 50);
                }
                *x * 10
            });
            assert_eq!(out, vec![0, 10]);
        }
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
