//! Chunks pinned to threads: every parallel pass of a step (the pair and gather passes
//! of the force computation, the separate kick–drift pass, the list build's cell keys,
//! rows, pools and permutation) hands its pieces to a team whose threads meet at a
//! spinning rendezvous, and chunk c of the force passes goes to the same thread in every
//! pass, step after step (issue 13). The list build's rows, whose blocks differ in cost
//! and whose data no thread keeps, are handed out one by one instead ([`run_shared`]).
//!
//! Why (the 2500-particle `bench-pour` on 2 threads, a probe of per-thread times that is
//! not in the code; docs/measured/bench-pour/team.md):
//! - Rayon's work stealing gives each job to whichever thread is free, so about half of
//!   every pass ran on the core that had not touched its data in the pass before. On
//!   0.8 s of the pour the gather pass (cross-chunk sums, CDT, closing kick, next drift)
//!   took 2.92 s on two threads against 0.81 s on one.
//! - With the chunks of both force passes pinned through `rayon::broadcast` (thread k
//!   runs group k) the threads' pair work was 1.05× the one-thread work and the gather
//!   0.79 s, but each call cost about 10 µs of waking the second thread and joining, two
//!   calls a step.
//! - A helper that spins instead started its group 1.5 µs after the call.
//!
//! So [`run`] with several threads goes to a team: the calling thread runs group 0 and
//! helper threads, started once per process and thread count, run groups 1.. . After a
//! job a helper spins (a few hundred rounds, then yielding the core to any thread that
//! wants it) for [`SPIN`], about the gap between two passes, then parks; so it does not
//! hold a core between runs or while the engine writes output. With more threads than
//! cores the spinning costs time but not results. When the team is busy (two simulations
//! of one process at once, as in the tests) a call falls back to `rayon::broadcast`,
//! pinned the same way. ABBA against rayon's passes on the full pour, 2 threads: median
//! 1.19 (8 pairs, faster in all); 1 thread 1.02.
//!
//! The results do not depend on the assignment: a chunk is computed by one thread, alone,
//! whatever its group, and every result is returned in chunk order. So the bits are those
//! of any thread count (`tests/dem_determinism.rs`).

use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::{self, Thread};
use std::time::{Duration, Instant};

/// How long an idle helper spins before it parks.
pub const SPIN: Duration = Duration::from_micros(50);

/// Contiguous groups of `costs.len()` items for `groups` threads: group g holds items
/// `bounds[g]..bounds[g + 1]`, each boundary placed where the running cost comes closest
/// to g/groups of the total (every group may be empty; the first starts at 0 and the last
/// ends at the item count).
pub fn split(costs: &[u64], groups: usize) -> Vec<usize> {
    let groups = groups.max(1);
    let total: u64 = costs.iter().sum();
    let mut bounds = Vec::with_capacity(groups + 1);
    bounds.push(0);
    let mut acc = 0u64;
    let mut k = 0usize;
    for g in 1..groups {
        let target = (total as u128 * g as u128 / groups as u128) as u64;
        // advance while taking the next item brings the sum nearer the target
        while k < costs.len() && acc + costs[k] / 2 < target {
            acc += costs[k];
            k += 1;
        }
        bounds.push(k);
    }
    bounds.push(costs.len());
    bounds
}

/// A job as the helpers see it: the group index to run. Its lifetime is erased; [`Team`]
/// keeps it alive until every helper has finished it.
type Job = &'static (dyn Fn(usize) + Sync);

/// What the caller and its helpers share.
struct Shared {
    /// Bumped once per job; a helper runs the job when it sees a new value.
    epoch: AtomicU64,
    job: Mutex<Option<Job>>,
    /// Helpers that have finished the current job.
    done: AtomicUsize,
    /// A helper's job panicked.
    panicked: AtomicBool,
    /// Helper k is parked (or about to park) and needs an unpark.
    sleeping: Vec<AtomicBool>,
}

/// `threads − 1` helper threads (see the module docs).
struct Team {
    shared: Arc<Shared>,
    helpers: Vec<Thread>,
}

impl Team {
    fn start(threads: usize) -> std::io::Result<Self> {
        let n = threads - 1;
        let shared = Arc::new(Shared {
            epoch: AtomicU64::new(0),
            job: Mutex::new(None),
            done: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            sleeping: (0..n).map(|_| AtomicBool::new(false)).collect(),
        });
        let mut helpers = Vec::with_capacity(n);
        for k in 0..n {
            let sh = Arc::clone(&shared);
            let h = thread::Builder::new()
                .name(format!("heapseg-team-{}", k + 1))
                .spawn(move || helper(&sh, k))?;
            helpers.push(h.thread().clone());
        }
        Ok(Self { shared, helpers })
    }

    /// Run `f(0)` here and `f(k)` on helper k − 1, and return once all have finished.
    fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        let sh = &*self.shared;
        // SAFETY: the reference is only used by helpers between the epoch bump below and
        // their `done` increment, and this function does not return (nor unwind) before
        // every helper has incremented `done` for this epoch; the slot is cleared then.
        let job: Job = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), Job>(f) };
        *lock(&sh.job) = Some(job);
        sh.done.store(0, Ordering::SeqCst);
        sh.epoch.fetch_add(1, Ordering::SeqCst);
        for (k, t) in self.helpers.iter().enumerate() {
            if sh.sleeping[k].load(Ordering::SeqCst) {
                t.unpark();
            }
        }
        let mine = catch_unwind(AssertUnwindSafe(|| f(0)));
        let n = self.helpers.len();
        let start = Instant::now();
        while sh.done.load(Ordering::Acquire) < n {
            if start.elapsed() < SPIN {
                std::hint::spin_loop();
            } else {
                thread::yield_now();
            }
        }
        *lock(&sh.job) = None;
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if sh.panicked.swap(false, Ordering::SeqCst) {
            panic!("a force-pass helper thread panicked");
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Helper k's loop: wait for a new epoch (spinning, then parked), run its group k + 1.
fn helper(sh: &Shared, k: usize) {
    let mut seen = 0u64;
    loop {
        let idle = Instant::now();
        let mut spins = 0u32;
        loop {
            let e = sh.epoch.load(Ordering::Acquire);
            if e != seen {
                seen = e;
                break;
            }
            spins = spins.saturating_add(1);
            if spins < 256 {
                std::hint::spin_loop();
                continue;
            }
            if idle.elapsed() < SPIN {
                // give the core to any thread that wants it (more threads than cores,
                // another process)
                thread::yield_now();
                continue;
            }
            sh.sleeping[k].store(true, Ordering::SeqCst);
            if sh.epoch.load(Ordering::SeqCst) == seen {
                thread::park();
            }
            sh.sleeping[k].store(false, Ordering::SeqCst);
        }
        let job = *lock(&sh.job);
        if let Some(f) = job
            && catch_unwind(AssertUnwindSafe(|| f(k + 1))).is_err()
        {
            sh.panicked.store(true, Ordering::SeqCst);
        }
        sh.done.fetch_add(1, Ordering::Release);
    }
}

/// The process's team for a thread count (started on first use, never stopped: its
/// helpers park when idle).
fn team(threads: usize) -> Option<&'static Mutex<Team>> {
    /// The teams started so far, by thread count.
    type Teams = Vec<(usize, &'static Mutex<Team>)>;
    static TEAMS: Mutex<Teams> = Mutex::new(Vec::new());
    let mut teams = lock(&TEAMS);
    if let Some(&(_, t)) = teams.iter().find(|(n, _)| *n == threads) {
        return Some(t);
    }
    let t: &'static Mutex<Team> = Box::leak(Box::new(Mutex::new(Team::start(threads).ok()?)));
    teams.push((threads, t));
    Some(t)
}

/// Run `f(state, index, item)` on every item, group g of `bounds` (see [`split`]) on
/// thread g of a team of `rayon::current_num_threads()` (group 0 on the calling thread),
/// its items in order with one `init()` state; the results in item order. On one thread,
/// in order on the calling thread.
pub fn run<T, S, R>(
    items: Vec<T>,
    bounds: &[usize],
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, usize, T) -> R + Sync,
) -> Vec<R>
where
    T: Send,
    R: Send,
{
    let threads = rayon::current_num_threads();
    if threads <= 1 || bounds.len() != threads + 1 || items.len() <= 1 {
        let mut s = init();
        return items
            .into_iter()
            .enumerate()
            .map(|(c, x)| f(&mut s, c, x))
            .collect();
    }
    let n = items.len();
    let mut it = items.into_iter().enumerate();
    let groups: Vec<Mutex<Vec<(usize, T)>>> = bounds
        .windows(2)
        .map(|w| Mutex::new(it.by_ref().take(w[1] - w[0]).collect()))
        .collect();
    let outs: Vec<Mutex<Vec<R>>> = (0..threads).map(|_| Mutex::new(Vec::new())).collect();
    let group = |g: usize| {
        let mine = std::mem::take(&mut *lock(&groups[g]));
        if mine.is_empty() {
            return;
        }
        let mut s = init();
        let r: Vec<R> = mine.into_iter().map(|(c, x)| f(&mut s, c, x)).collect();
        *lock(&outs[g]) = r;
    };
    dispatch(threads, &group);
    let mut out = Vec::with_capacity(n);
    for o in outs {
        out.extend(o.into_inner().unwrap_or_else(|e| e.into_inner()));
    }
    out
}

/// `f(g)` on thread g of the team of `threads` (the caller is thread 0), or through
/// `rayon::broadcast` when the team is busy.
fn dispatch(threads: usize, f: &(dyn Fn(usize) + Sync)) {
    match team(threads).map(|t| t.try_lock()) {
        Some(Ok(t)) => t.run(f),
        _ => {
            rayon::broadcast(|ctx| f(ctx.index()));
        }
    }
}

/// Run `f(index, item)` on every item, the team's threads taking the next item as they
/// come free; the results in item order, so they do not depend on who ran what. For
/// pieces whose costs vary and whose data no thread keeps: the list build's row blocks,
/// which on a 3:1 mixture differ in cost (with equal counts per thread the build on
/// `segregation-slot-case3-ci` was 8 % slower than with rayon's stealing; handed out
/// one by one, 6–9 % faster than equal counts in 7 of 8 ABBA pairs,
/// docs/measured/bench-pour/team.md).
pub fn run_shared<T, R>(items: Vec<T>, f: impl Fn(usize, T) -> R + Sync) -> Vec<R>
where
    T: Send,
    R: Send,
{
    let threads = rayon::current_num_threads();
    let n = items.len();
    if threads <= 1 || n <= 1 {
        return items
            .into_iter()
            .enumerate()
            .map(|(c, x)| f(c, x))
            .collect();
    }
    let slots: Vec<Mutex<Option<T>>> = items.into_iter().map(|x| Mutex::new(Some(x))).collect();
    let next = AtomicUsize::new(0);
    let outs: Vec<Mutex<Vec<(usize, R)>>> = (0..threads).map(|_| Mutex::new(Vec::new())).collect();
    let work = |g: usize| {
        let mut mine = Vec::new();
        loop {
            let k = next.fetch_add(1, Ordering::Relaxed);
            if k >= n {
                break;
            }
            if let Some(x) = lock(&slots[k]).take() {
                mine.push((k, f(k, x)));
            }
        }
        *lock(&outs[g]) = mine;
    };
    dispatch(threads, &work);
    let mut all: Vec<Option<R>> = (0..n).map(|_| None).collect();
    for o in outs {
        for (k, r) in o.into_inner().unwrap_or_else(|e| e.into_inner()) {
            all[k] = Some(r);
        }
    }
    all.into_iter()
        .map(|r| r.expect("every item was run (a panic would have stopped the caller)"))
        .collect()
}

/// `v.iter().map(f)` on the team: one piece per thread, of at least `min_piece` items
/// (fewer threads when `v` is short); the results in order.
pub fn map<T: Sync, R: Send>(v: &[T], min_piece: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let threads = rayon::current_num_threads();
    let piece = v.len().div_ceil(threads).max(min_piece).max(1);
    let pieces: Vec<&[T]> = v.chunks(piece).collect();
    let bounds = split(&vec![1; pieces.len()], threads);
    let parts = run(
        pieces,
        &bounds,
        || (),
        |_, _, p: &[T]| p.iter().map(&f).collect::<Vec<R>>(),
    );
    let mut out = Vec::with_capacity(v.len());
    for p in parts {
        out.extend(p);
    }
    out
}

/// `a()` on the calling thread and `b()` on a helper (both here, in order, on one thread).
pub fn join(a: impl FnOnce() + Send, b: impl FnOnce() + Send) {
    let threads = rayon::current_num_threads();
    if threads <= 1 {
        a();
        b();
        return;
    }
    let (a, b) = (Mutex::new(Some(a)), Mutex::new(Some(b)));
    let mut bounds = vec![0, 1, 2];
    bounds.resize(threads + 1, 2);
    run(
        vec![(); 2],
        &bounds,
        || (),
        |_, c, ()| {
            if c == 0 {
                if let Some(f) = lock(&a).take() {
                    f();
                }
            } else if let Some(f) = lock(&b).take() {
                f();
            }
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    #[test]
    fn split_balances_and_covers() {
        assert_eq!(split(&[1, 1, 1, 1], 2), vec![0, 2, 4]);
        assert_eq!(split(&[10, 1, 1, 1, 1, 1], 2), vec![0, 1, 6]);
        assert_eq!(split(&[], 2), vec![0, 0, 0]);
        assert_eq!(split(&[5, 5, 5], 1), vec![0, 3]);
        let b = split(&[3, 1, 4, 1, 5, 9, 2, 6], 3);
        assert_eq!((b[0], b[3]), (0, 8));
        assert!(b.windows(2).all(|w| w[0] <= w[1]));
    }

    /// Every item once, results in item order, each group's items on one thread with one
    /// state, on pools of 1–3 threads and many calls (the helpers park and wake between
    /// some of them).
    #[test]
    fn results_come_in_item_order_on_any_pool() {
        for threads in [1, 2, 3] {
            let pool = pool(threads);
            for call in 0..200 {
                let got = pool.install(|| {
                    let b = split(&[1; 7], rayon::current_num_threads());
                    run(
                        (0..7).collect(),
                        &b,
                        || (0usize, thread::current().id()),
                        |seen: &mut (usize, thread::ThreadId), c, x: i32| {
                            seen.0 += 1;
                            (c, x * 10, seen.0, seen.1, thread::current().id())
                        },
                    )
                });
                let order: Vec<_> = got.iter().map(|g| (g.0, g.1)).collect();
                assert_eq!(
                    order,
                    (0..7).map(|c| (c, c as i32 * 10)).collect::<Vec<_>>()
                );
                let b = split(&[1; 7], threads);
                for w in b.windows(2) {
                    // a group's items share one state, in order, on the thread that made it
                    for (k, g) in got[w[0]..w[1]].iter().enumerate() {
                        assert_eq!(g.2, k + 1);
                        assert_eq!(g.3, g.4);
                    }
                }
                if call % 50 == 49 {
                    thread::sleep(Duration::from_millis(2));
                }
            }
        }
    }

    #[test]
    fn shared_items_come_back_in_order() {
        for threads in [1, 2, 3] {
            let pool = pool(threads);
            for _ in 0..50 {
                let got = pool.install(|| {
                    run_shared((0..37).collect(), |k, x: u64| {
                        // uneven costs, so that the threads interleave
                        let mut h = x;
                        for _ in 0..(x % 7) * 500 {
                            h = h.wrapping_mul(6364136223846793005).wrapping_add(1);
                        }
                        (k, x, h)
                    })
                });
                assert_eq!(got.len(), 37);
                for (k, g) in got.iter().enumerate() {
                    assert_eq!((g.0, g.1), (k, k as u64));
                }
            }
        }
    }

    #[test]
    fn a_panic_in_a_group_reaches_the_caller() {
        let pool = pool(2);
        for bad in [0usize, 3] {
            let r = catch_unwind(AssertUnwindSafe(|| {
                pool.install(|| {
                    run(
                        (0..4).collect(),
                        &[0, 2, 4],
                        || (),
                        |_, c, x: i32| {
                            assert!(c != bad, "item {c}");
                            x
                        },
                    )
                })
            }));
            assert!(r.is_err());
        }
        // and the team still works afterwards
        let ok = pool.install(|| run((0..4).collect(), &[0, 2, 4], || (), |_, _, x: i32| x));
        assert_eq!(ok, vec![0, 1, 2, 3]);
    }
}
