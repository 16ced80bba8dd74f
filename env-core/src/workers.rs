//! A small persistent worker set for short, repeated parallel steps, and the one thread convention of every
//! batch ([`resolve_threads`]).
//!
//! A batch step of 1024 reduced-model envs takes about 45 µs on one thread and 27 µs on two (the README's
//! Performance table: 22.7 and 37.2 M env-steps/s), which is comparable to the time a sleeping thread needs to
//! wake up; a general-purpose pool (rayon) parks its workers between steps and loses most of the gain.
//! Here every worker owns a fixed, contiguous partition of the items, spins for a short while
//! ([`SPIN_BEFORE_PARK`]) waiting for the next step and only then parks, and the calling thread steps partition 0
//! itself. Everything is safe Rust: partitions sit behind uncontended mutexes, the step's shared data behind a
//! `RwLock`, and an epoch counter says when a new step is ready.
//!
//! Partitions are fixed at construction, so which thread steps an item never depends on timing; the results do
//! not depend on the thread count either, because items are independent.
//!
//! **Fork.** A `fork()` copies only the forking thread: in the child the workers are gone. A worker set knows the
//! process it was made in, and in any other process it steps every partition on the calling thread (the same
//! partitions, so the same bits) and never waits for, wakes or joins the missing workers.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError, RwLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::error::{Error, Result};

/// Environment variable read when no thread count is given (see [`resolve_threads`]).
pub const THREADS_ENV_VAR: &str = "QUADGYM_NUM_THREADS";

/// Fewest envs per thread of an RL env batch (task, experts and physics per env): a step of fewer costs less
/// than waking a thread for it.
pub const MIN_ENVS_PER_THREAD: usize = 16;

/// The one thread convention of every batch (the physics batch, the env batch, the Python vector envs and the
/// SB3 adapter): `requested`, else `$QUADGYM_NUM_THREADS`, else the cores this process may use; then at most
/// one thread per `min_envs_per_thread` envs ([`MIN_ENVS_PER_THREAD`] for env batches,
/// [`MIN_PHYSICS_ENVS_PER_THREAD`](crate::MIN_PHYSICS_ENVS_PER_THREAD) for the physics batch), and at least one. With one thread nothing is spawned.
///
/// # Errors
/// [`Error::InvalidConfig`] for `Some(0)` (field `threads`) or a variable that is not a positive integer
/// (field `QUADGYM_NUM_THREADS`).
pub fn resolve_threads(
    requested: Option<usize>,
    num_envs: usize,
    min_envs_per_thread: usize,
) -> Result<usize> {
    let wanted = match requested {
        Some(0) => {
            return Err(Error::InvalidConfig {
                field: "threads".into(),
                reason: "must be a positive integer".into(),
            });
        }
        Some(n) => n,
        None => match std::env::var(THREADS_ENV_VAR) {
            Ok(raw) => raw
                .trim()
                .parse::<usize>()
                .ok()
                .filter(|n| *n > 0)
                .ok_or_else(|| Error::InvalidConfig {
                    field: THREADS_ENV_VAR.into(),
                    reason: format!("{raw:?} is not a positive integer"),
                })?,
            Err(_) => std::thread::available_parallelism().map_or(1, std::num::NonZero::get),
        },
    };
    Ok(wanted
        .min(num_envs.div_ceil(min_envs_per_thread.max(1)))
        .max(1))
}

/// How long an idle worker spins before it parks.
pub const SPIN_BEFORE_PARK: Duration = Duration::from_micros(300);

/// The per-item step function: `(shared job data, global item index, item)`.
pub type StepFn<T, J> = fn(&J, usize, &mut T);

struct Shared<T, J> {
    partitions: Vec<Mutex<Vec<T>>>,
    offsets: Vec<usize>,
    job: RwLock<J>,
    epoch: AtomicU64,
    done: AtomicUsize,
    stop: AtomicBool,
    step: StepFn<T, J>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A poisoned partition only means a previous step panicked; the data itself is plain numbers.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl<T, J> Shared<T, J> {
    fn run_partition(&self, p: usize) {
        let job = self.job.read().unwrap_or_else(PoisonError::into_inner);
        let mut items = lock(&self.partitions[p]);
        let offset = self.offsets[p];
        for (k, item) in items.iter_mut().enumerate() {
            (self.step)(&job, offset + k, item);
        }
    }
}

/// Items split over `threads` partitions, stepped together by [`Workers::run`].
pub struct Workers<T: Send + 'static, J: Send + Sync + 'static> {
    shared: Arc<Shared<T, J>>,
    handles: Vec<JoinHandle<()>>,
    len: usize,
    /// The process the workers were started in (a forked child has none of them).
    pid: u32,
}

impl<T: Send + 'static, J: Send + Sync + 'static> std::fmt::Debug for Workers<T, J> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Workers")
            .field("threads", &self.threads())
            .field("len", &self.len)
            .finish_non_exhaustive()
    }
}

impl<T: Send + 'static, J: Send + Sync + 'static> Workers<T, J> {
    /// Splits `items` into `threads` contiguous partitions and starts `threads − 1` workers
    /// (none for one thread).
    ///
    /// # Errors
    /// [`Error::ThreadPool`] if a thread cannot be spawned.
    pub fn new(items: Vec<T>, threads: usize, job: J, step: StepFn<T, J>) -> Result<Self> {
        let len = items.len();
        let threads = threads.clamp(1, len.max(1));
        let share = len.div_ceil(threads).max(1);
        let mut partitions = Vec::with_capacity(threads);
        let mut offsets = Vec::with_capacity(threads);
        let mut rest = items;
        let mut offset = 0;
        while !rest.is_empty() || partitions.is_empty() {
            let tail = rest.split_off(share.min(rest.len()));
            offsets.push(offset);
            offset += rest.len();
            partitions.push(Mutex::new(rest));
            rest = tail;
        }
        let shared = Arc::new(Shared {
            partitions,
            offsets,
            job: RwLock::new(job),
            epoch: AtomicU64::new(0),
            done: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            step,
        });
        let mut handles = Vec::new();
        for p in 1..shared.partitions.len() {
            let s = Arc::clone(&shared);
            let handle = std::thread::Builder::new()
                .name(format!("quadgym-worker-{p}"))
                .spawn(move || worker_loop(&s, p))
                .map_err(|e| Error::ThreadPool {
                    threads,
                    message: e.to_string(),
                })?;
            handles.push(handle);
        }
        Ok(Self {
            shared,
            handles,
            len,
            pid: std::process::id(),
        })
    }

    /// Whether this process is the one the workers were started in (false in a forked child).
    fn workers_alive_here(&self) -> bool {
        std::process::id() == self.pid
    }

    /// Number of threads taking part in a step, the caller's included.
    pub fn threads(&self) -> usize {
        self.handles.len() + 1
    }

    /// Number of items.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True if there are no items.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Updates the shared job data, then steps every item once, in parallel. Returns when all are done.
    ///
    /// # Errors
    /// [`Error::ThreadPool`] if a worker thread died (it can only die by panicking).
    pub fn run(&self, update: impl FnOnce(&mut J)) -> Result<()> {
        {
            let mut job = self
                .shared
                .job
                .write()
                .unwrap_or_else(PoisonError::into_inner);
            update(&mut job);
        }
        if !self.workers_alive_here() {
            // A forked child: its workers were not copied. Every partition is stepped here, in order.
            for p in 0..self.shared.partitions.len() {
                self.shared.run_partition(p);
            }
            return Ok(());
        }
        self.shared.done.store(0, Ordering::Release);
        self.shared.epoch.fetch_add(1, Ordering::AcqRel);
        for h in &self.handles {
            h.thread().unpark();
        }
        self.shared.run_partition(0);
        let workers = self.handles.len();
        let mut spins = 0_u32;
        let mut dead = 0;
        while self.shared.done.load(Ordering::Acquire) + dead < workers {
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(1024) {
                // A worker that died (by panicking) never reports; the call still waits for the live ones, so
                // that no worker is still stepping when it returns.
                dead = self.handles.iter().filter(|h| h.is_finished()).count();
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
        }
        if dead > 0 {
            return Err(Error::ThreadPool {
                threads: self.threads(),
                message: "a worker thread panicked".into(),
            });
        }
        Ok(())
    }

    /// Updates the shared job data without stepping.
    pub fn update(&self, update: impl FnOnce(&mut J)) {
        let mut job = self
            .shared
            .job
            .write()
            .unwrap_or_else(PoisonError::into_inner);
        update(&mut job);
    }

    /// Calls `f` with the global index and a reference of every item, in order.
    pub fn for_each(&self, mut f: impl FnMut(usize, &T)) {
        for (p, part) in self.shared.partitions.iter().enumerate() {
            let items = lock(part);
            for (k, item) in items.iter().enumerate() {
                f(self.shared.offsets[p] + k, item);
            }
        }
    }

    /// Calls `f` on item `i`, or returns `None` if out of range.
    pub fn with_item<R>(&self, i: usize, f: impl FnOnce(&T) -> R) -> Option<R> {
        self.with_item_mut(i, |t| f(t))
    }

    /// Calls `f` on item `i` mutably, or returns `None` if out of range.
    pub fn with_item_mut<R>(&self, i: usize, f: impl FnOnce(&mut T) -> R) -> Option<R> {
        if i >= self.len {
            return None;
        }
        let p = self.shared.offsets.partition_point(|&o| o <= i) - 1;
        let mut items = lock(&self.shared.partitions[p]);
        items.get_mut(i - self.shared.offsets[p]).map(f)
    }
}

fn worker_loop<T, J>(shared: &Shared<T, J>, p: usize) {
    // Epoch 0 is the construction state; a worker that starts late must still run step 1.
    let mut seen = 0;
    loop {
        let start = Instant::now();
        let mut spins = 0_u32;
        loop {
            if shared.stop.load(Ordering::Acquire) {
                return;
            }
            let e = shared.epoch.load(Ordering::Acquire);
            if e != seen {
                seen = e;
                break;
            }
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(64) || start.elapsed() < SPIN_BEFORE_PARK {
                std::hint::spin_loop();
            } else {
                std::thread::park_timeout(Duration::from_millis(50));
            }
        }
        shared.run_partition(p);
        shared.done.fetch_add(1, Ordering::AcqRel);
    }
}

impl<T: Send + 'static, J: Send + Sync + 'static> Drop for Workers<T, J> {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if !self.workers_alive_here() {
            // A forked child: the handles name threads of the parent, which cannot be woken or joined here.
            for h in self.handles.drain(..) {
                std::mem::forget(h);
            }
            return;
        }
        for h in &self.handles {
            h.thread().unpark();
        }
        for h in self.handles.drain(..) {
            // A worker that panicked has nothing left to clean up.
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[allow(clippy::trivially_copy_pass_by_ref)] // the signature is fixed by `StepFn`
    fn add(job: &u64, i: usize, item: &mut u64) {
        *item += *job * (i as u64 + 1);
    }

    #[test]
    fn every_item_is_stepped_once_per_run_whatever_the_thread_count() {
        for threads in [1, 2, 3, 7, 20] {
            let w = Workers::new(vec![0_u64; 10], threads, 0_u64, add).unwrap();
            for k in 1..=100 {
                w.run(|j| *j = k).unwrap();
            }
            let mut out = Vec::new();
            w.for_each(|i, v| out.push((i, *v)));
            let expected: Vec<_> = (0..10).map(|i| (i, 5050 * (i as u64 + 1))).collect();
            assert_eq!(out, expected, "threads = {threads}");
            assert_eq!(w.with_item(9, |v| *v), Some(50_500));
            assert_eq!(w.with_item(10, |v| *v), None);
        }
    }

    #[test]
    fn one_thread_spawns_nothing() {
        let w = Workers::new(vec![0_u64; 4], 1, 0, add).unwrap();
        assert_eq!(w.threads(), 1);
        assert!(w.handles.is_empty());
    }
}
