//! A pool of persistent worker threads for the per-step phases.
//!
//! A step has three short parallel phases. Fork-join pools (rayon) wake
//! their workers through the kernel, which costs tens of microseconds per
//! phase on these machines, as much as a whole step of a 1024-grain system.
//! These workers spin on an epoch counter between phases, so a phase starts
//! in well under a microsecond. Spinning is bounded: when the machine is
//! oversubscribed a spinning thread only steals time from the thread it waits
//! for, so after a short spin a waiter yields its time slice, and an idle
//! worker parks after a longer spell.

use std::cell::UnsafeCell;
use std::ops::Range;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::thread::{self, JoinHandle};

/// Spin iterations (`spin_loop` hints, tens of cycles each) before a waiting
/// thread starts yielding: some tens of microseconds, longer than the gap
/// between two phases of a step.
const SPINS: u32 = 1 << 11;
/// `yield_now` calls after the spin before an idle worker parks (a
/// millisecond or more).
const YIELDS_BEFORE_PARK: u32 = 1 << 10;

/// Wait step `n` of a waiting thread: spin, then yield.
#[inline]
fn backoff(n: u32) {
    if n < SPINS {
        std::hint::spin_loop();
    } else {
        thread::yield_now();
    }
}

type Job = *const (dyn Fn(usize) + Sync);

struct Shared {
    epoch: AtomicUsize,
    done: AtomicUsize,
    panicked: AtomicBool,
    shutdown: AtomicBool,
    sleeping: Vec<AtomicBool>,
    job: UnsafeCell<Option<Job>>,
}

// SAFETY: `job` is written by `run` only while every worker is idle (before
// the epoch is bumped) and read by workers only after they observe the bump.
unsafe impl Sync for Shared {}
unsafe impl Send for Shared {}

/// Persistent threads that each run one closure per phase.
pub struct WorkerPool {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
    n_threads: usize,
}

impl WorkerPool {
    /// A pool of `n_threads` threads in all, the calling thread included.
    pub fn new(n_threads: usize) -> Self {
        let n_threads = n_threads.max(1);
        let shared = Arc::new(Shared {
            epoch: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            shutdown: AtomicBool::new(false),
            sleeping: (0..n_threads).map(|_| AtomicBool::new(false)).collect(),
            job: UnsafeCell::new(None),
        });
        let workers = (1..n_threads)
            .map(|id| {
                let shared = Arc::clone(&shared);
                thread::Builder::new()
                    .name(format!("dem-worker-{id}"))
                    .spawn(move || worker_loop(&shared, id))
                    .expect("spawn worker thread")
            })
            .collect();
        WorkerPool {
            shared,
            workers,
            n_threads,
        }
    }

    /// Number of threads, the caller included.
    pub fn n_threads(&self) -> usize {
        self.n_threads
    }

    /// Run `f(thread_index)` on every thread and wait for all to finish.
    pub fn run<F: Fn(usize) + Sync>(&self, f: F) {
        if self.n_threads == 1 {
            f(0);
            return;
        }
        let job: &(dyn Fn(usize) + Sync) = &f;
        // SAFETY: the pointer is used only until every worker has reported
        // done below, while `f` is alive; the lifetime is erased for storage.
        let job: Job = unsafe { std::mem::transmute::<_, Job>(job) };
        unsafe { *self.shared.job.get() = Some(job) };
        self.shared.done.store(0, Ordering::Relaxed);
        self.shared.epoch.fetch_add(1, Ordering::SeqCst);
        for (id, w) in self.workers.iter().enumerate() {
            if self.shared.sleeping[id + 1].swap(false, Ordering::SeqCst) {
                w.thread().unpark();
            }
        }
        let own = catch_unwind(AssertUnwindSafe(|| f(0)));
        let others = self.n_threads - 1;
        let mut waited = 0u32;
        while self.shared.done.load(Ordering::Acquire) < others {
            backoff(waited);
            waited = waited.saturating_add(1);
        }
        if own.is_err() || self.shared.panicked.swap(false, Ordering::SeqCst) {
            panic!("a worker thread panicked during a parallel phase");
        }
    }
}

fn worker_loop(shared: &Shared, id: usize) {
    let mut seen = 0usize;
    loop {
        let mut spins = 0u32;
        loop {
            let epoch = shared.epoch.load(Ordering::Acquire);
            if epoch != seen {
                seen = epoch;
                break;
            }
            if shared.shutdown.load(Ordering::Acquire) {
                return;
            }
            if spins < SPINS + YIELDS_BEFORE_PARK {
                backoff(spins);
                spins += 1;
            } else {
                shared.sleeping[id].store(true, Ordering::SeqCst);
                if shared.epoch.load(Ordering::SeqCst) == seen
                    && !shared.shutdown.load(Ordering::SeqCst)
                {
                    thread::park();
                }
                shared.sleeping[id].store(false, Ordering::SeqCst);
            }
        }
        // SAFETY: see `WorkerPool::run`.
        let job = unsafe { (*shared.job.get()).expect("job set before epoch bump") };
        if catch_unwind(AssertUnwindSafe(|| unsafe { (*job)(id) })).is_err() {
            shared.panicked.store(true, Ordering::SeqCst);
        }
        shared.done.fetch_add(1, Ordering::Release);
    }
}

impl Drop for WorkerPool {
    fn drop(&mut self) {
        self.shared.shutdown.store(true, Ordering::SeqCst);
        for w in &self.workers {
            w.thread().unpark();
        }
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

/// The `part`-th of `parts` contiguous, nearly equal pieces of `0..len`.
pub fn split_range(len: usize, parts: usize, part: usize) -> Range<usize> {
    let start = len * part / parts;
    let end = len * (part + 1) / parts;
    start..end
}

/// A slice that several threads write at disjoint indices.
pub struct SharedSlice<'a, T> {
    ptr: *mut T,
    len: usize,
    _life: std::marker::PhantomData<&'a mut [T]>,
}

unsafe impl<T: Send> Sync for SharedSlice<'_, T> {}
unsafe impl<T: Send> Send for SharedSlice<'_, T> {}

impl<'a, T> SharedSlice<'a, T> {
    pub fn new(s: &'a mut [T]) -> Self {
        SharedSlice {
            ptr: s.as_mut_ptr(),
            len: s.len(),
            _life: std::marker::PhantomData,
        }
    }

    /// A mutable view of `range`.
    ///
    /// # Safety
    /// No two threads may hold views of overlapping ranges at once.
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn range(&self, range: Range<usize>) -> &mut [T] {
        assert!(range.start <= range.end && range.end <= self.len);
        std::slice::from_raw_parts_mut(self.ptr.add(range.start), range.end - range.start)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;

    #[test]
    fn every_thread_runs_each_phase_once() {
        let pool = WorkerPool::new(3);
        let hits = AtomicU64::new(0);
        for _ in 0..1000 {
            pool.run(|t| {
                hits.fetch_add(1 << (16 * t), Ordering::Relaxed);
            });
        }
        assert_eq!(
            hits.load(Ordering::Relaxed),
            1000 + (1000 << 16) + (1000 << 32)
        );
    }

    #[test]
    fn split_covers_range() {
        let v: Vec<_> = (0..3).map(|p| split_range(10, 3, p)).collect();
        assert_eq!(v, vec![0..3, 3..6, 6..10]);
    }
}
