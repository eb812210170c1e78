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
//! hold a core between runs or while the engine writes output. When the team is busy
//! (two simulations of one process at once, as in the tests) a call falls back to
//! `rayon::broadcast`, pinned the same way. ABBA against rayon's passes on the full pour,
//! 2 threads: median 1.19 (8 pairs, faster in all); 1 thread 1.02.
//!
//! **A busy machine.** The pinning is a preference, not a rule. With another process on
//! the second core, a helper may start its group milliseconds late or be preempted in
//! it, and a caller that waited for it made two threads 3× slower than one (0.5 s of
//! `bench-pour`, 2 threads, the other core running a 2-thread simulation: 9.1–10.3 s
//! against 3.2–3.9 s on one thread and 3.2–3.5 s with rayon's stealing). So:
//! - a thread that has finished its own group and has waited [`GRACE`] takes the chunks
//!   of any group whose owner has not begun it, from its end, one at a time (an owner
//!   that has begun keeps its chunks, so that on a quiet machine, where every helper
//!   begins within a few microseconds, nothing moves); the caller waits only for the
//!   helpers that have entered the job, and a helper that wakes after the job has ended
//!   finds no job. A helper enters only a job of an epoch newer than the last it has
//!   seen: the caller fills the slot before it publishes the epoch, so a late helper may
//!   already have run the job whose epoch it reads next (taking that for a new job ran
//!   it twice, and lost `run_shared` results: the fault of 2303474);
//! - an owner preempted inside its group still holds the pass, so the team times its
//!   calls shared and alone on the caller, now and then, in alternate blocks, and runs
//!   the calls in between alone when that was clearly faster ([`Team::run`]).
//!
//! The results do not depend on the assignment: a chunk is computed by one thread, alone,
//! whatever its group, and every result is returned in chunk order. So the bits are those
//! of any thread count (`tests/dem_determinism.rs`).

use std::collections::VecDeque;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::{self, Thread};
use std::time::{Duration, Instant};

/// How long an idle helper spins before it parks.
pub const SPIN: Duration = Duration::from_micros(50);
/// How long a thread that has finished its own group waits before it takes chunks of
/// the others' (see the module docs).
pub const GRACE: Duration = Duration::from_micros(30);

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
    /// Bumped once per job; a helper looks for the job when it sees a new value.
    epoch: AtomicU64,
    /// The current job and its epoch, until the caller has finished it: a helper enters
    /// it (`active` + 1) under this lock, so none enters after the caller has cleared it.
    job: Mutex<Option<(u64, Job)>>,
    /// Helpers inside a job.
    active: AtomicUsize,
    /// A helper's job panicked.
    panicked: AtomicBool,
    /// Helper k is parked (or about to park) and needs an unpark.
    sleeping: Vec<AtomicBool>,
}

/// `threads − 1` helper threads (see the module docs).
struct Team {
    shared: Arc<Shared>,
    helpers: Vec<Thread>,
    /// Whether calls are shared or run alone on the caller, and when to measure again
    /// (see [`Team::run`]).
    pace: Pace,
}

/// How the team runs its calls: a probe of `2 × WINDOW` calls, shared and alone in
/// alternate blocks of [`BLOCK`] calls (so that both ways see the same passes, the same
/// particle count and the same load on the host), then [`RUN_CALLS`] calls the way the
/// probe chose, then another probe. Alone wins only by a clear margin ([`ALONE_GAIN`]).
#[derive(Debug, Clone, Copy)]
struct Pace {
    /// In a probe (else in a run).
    probing: bool,
    /// The way of the run (in a run).
    run_alone: bool,
    /// Calls left in the probe or the run.
    left: u32,
    /// Time of the probe's shared and alone calls so far.
    shared: Duration,
    alone: Duration,
}

impl Pace {
    fn new() -> Self {
        Self {
            probing: true,
            run_alone: false,
            left: 2 * WINDOW,
            shared: Duration::ZERO,
            alone: Duration::ZERO,
        }
    }

    /// Whether the next call runs alone.
    fn alone(&self) -> bool {
        if self.probing {
            // blocks counted from the probe's start: even shared, odd alone
            ((2 * WINDOW - self.left) / BLOCK) % 2 == 1
        } else {
            self.run_alone
        }
    }

    /// A call ended after `took` (run the way [`Pace::alone`] said).
    fn record(&mut self, took: Duration) {
        if self.probing {
            if self.alone() {
                self.alone += took;
            } else {
                self.shared += took;
            }
        }
        self.left = self.left.saturating_sub(1);
        if self.left > 0 {
            return;
        }
        if self.probing {
            self.run_alone = self.alone.as_secs_f64() < ALONE_GAIN * self.shared.as_secs_f64();
            self.probing = false;
            self.left = RUN_CALLS;
        } else {
            *self = Self {
                run_alone: self.run_alone,
                ..Self::new()
            };
        }
    }
}

/// Calls of the process's teams so far: shared, run alone ([`Team::solo`]), and chunks
/// a thread took from another's group (`metrics.json`: `team`).
static CALLS_SHARED: AtomicU64 = AtomicU64::new(0);
static CALLS_SOLO: AtomicU64 = AtomicU64::new(0);
static TAKEN: AtomicU64 = AtomicU64::new(0);

/// The counts above: (shared calls, calls run alone, chunks taken from another group).
pub fn counts() -> (u64, u64, u64) {
    (
        CALLS_SHARED.load(Ordering::Relaxed),
        CALLS_SOLO.load(Ordering::Relaxed),
        TAKEN.load(Ordering::Relaxed),
    )
}

/// Calls of each way in a probe of [`Pace`] (about 70 steps of a pour each).
const WINDOW: u32 = 256;
/// Calls in a block of a probe (a few steps: every pass of a step in both ways).
const BLOCK: u32 = 16;
/// Alone is chosen when the probe's alone calls took less than this fraction of its
/// shared calls' time. On a busy machine alone takes about half (the helper late or
/// preempted); on a quiet one the two differ by the noise of the host in the early pour
/// and shared wins later, and a wrong "alone" costs the run's second core.
const ALONE_GAIN: f64 = 0.85;
/// Calls between two probes.
const RUN_CALLS: u32 = 16384;

impl Team {
    fn start(threads: usize) -> std::io::Result<Self> {
        let n = threads - 1;
        let shared = Arc::new(Shared {
            epoch: AtomicU64::new(0),
            job: Mutex::new(None),
            active: AtomicUsize::new(0),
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
        Ok(Self {
            shared,
            helpers,
            pace: Pace::new(),
        })
    }

    /// Run `f(0)` here and `f(k)` on helper k − 1 if it comes in time: `f(0)` returns
    /// once no work of the job is left to take (see [`run`]); then the job is closed and
    /// this returns once every helper that entered it has left.
    ///
    /// Shared calls are timed, and so are the calls run alone ([`Team::solo`],
    /// [`Team::alone_took`]). A helper that starts late or is preempted inside a chunk
    /// (another process on its core) holds the pass for up to a scheduler slice,
    /// milliseconds against the pass's tens of microseconds; and some passes are too
    /// small to share (the first particles of a pour). So the team measures: [`WINDOW`]
    /// calls shared and as many alone on the caller (as on one thread: the same bits),
    /// in alternate blocks, and runs the next [`RUN_CALLS`] calls alone if that was
    /// clearly faster, else shared ([`Pace`]); then it measures again.
    fn run(&mut self, f: &(dyn Fn(usize) + Sync)) {
        CALLS_SHARED.fetch_add(1, Ordering::Relaxed);
        let t0 = Instant::now();
        self.run_job(f);
        self.pace.record(t0.elapsed());
    }

    /// Whether this call runs alone (see [`Team::run`]); if so, the caller reports its
    /// time with [`Team::alone_took`].
    fn solo(&self) -> bool {
        self.pace.alone()
    }

    fn alone_took(&mut self, took: Duration) {
        CALLS_SOLO.fetch_add(1, Ordering::Relaxed);
        self.pace.record(took);
    }

    fn run_job(&self, f: &(dyn Fn(usize) + Sync)) {
        let sh = &*self.shared;
        // SAFETY: a helper uses the reference only between entering the job (under the
        // `job` lock, while the slot holds it) and its `active` decrement. The slot is
        // cleared before this function waits for `active` to reach zero, and it does
        // not return (nor unwind) before, so no helper holds the reference afterwards.
        let job: Job = unsafe { std::mem::transmute::<&(dyn Fn(usize) + Sync), Job>(f) };
        let epoch = sh.epoch.load(Ordering::SeqCst) + 1;
        *lock(&sh.job) = Some((epoch, job));
        #[cfg(test)]
        tests::publish_delay();
        sh.epoch.store(epoch, Ordering::SeqCst);
        for (k, t) in self.helpers.iter().enumerate() {
            if sh.sleeping[k].load(Ordering::SeqCst) {
                t.unpark();
            }
        }
        let mine = catch_unwind(AssertUnwindSafe(|| f(0)));
        *lock(&sh.job) = None;
        let start = Instant::now();
        while sh.active.load(Ordering::Acquire) > 0 {
            if start.elapsed() < SPIN {
                std::hint::spin_loop();
            } else {
                thread::yield_now();
            }
        }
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
            // Newer only: `seen` may be ahead of the epoch. A helper that saw epoch e
            // late can find job e + 1 in the slot before its caller has published
            // e + 1; it runs it and must not take the older e for a new job after it
            // (it would run job e + 1 twice, the fault 2303474 had).
            let e = sh.epoch.load(Ordering::Acquire);
            if e > seen {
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
            if sh.epoch.load(Ordering::SeqCst) <= seen {
                thread::park();
            }
            sh.sleeping[k].store(false, Ordering::SeqCst);
        }
        let job = {
            let g = lock(&sh.job);
            let j = *g;
            if j.is_some() {
                sh.active.fetch_add(1, Ordering::SeqCst);
            }
            j
        };
        // (none: the caller finished the job before this helper came)
        if let Some((e, f)) = job {
            seen = seen.max(e);
            if catch_unwind(AssertUnwindSafe(|| f(k + 1))).is_err() {
                sh.panicked.store(true, Ordering::SeqCst);
            }
            sh.active.fetch_sub(1, Ordering::Release);
        }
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
/// its items in order with one `init()` state per thread; the results in item order. A
/// thread that has finished its group and waited [`GRACE`] takes the items left in the
/// others' groups, last first (a busy machine: see the module docs). On one thread, in
/// order on the calling thread.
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
    let serial = |items: Vec<T>| {
        let mut s = init();
        items
            .into_iter()
            .enumerate()
            .map(|(c, x)| f(&mut s, c, x))
            .collect()
    };
    if threads <= 1 || bounds.len() != threads + 1 || items.len() <= 1 {
        return serial(items);
    }
    if let Some(t) = solo(threads) {
        return timed_alone(t, || serial(items));
    }
    let n = items.len();
    let mut it = items.into_iter().enumerate();
    let groups: Vec<Mutex<VecDeque<(usize, T)>>> = bounds
        .windows(2)
        .map(|w| Mutex::new(it.by_ref().take(w[1] - w[0]).collect()))
        .collect();
    // items not yet taken by any thread; groups whose owner has begun them
    let left = AtomicUsize::new(n);
    let begun: Vec<AtomicBool> = (0..threads).map(|_| AtomicBool::new(false)).collect();
    let outs: Vec<Mutex<Vec<(usize, R)>>> = (0..threads).map(|_| Mutex::new(Vec::new())).collect();
    let group = |g: usize| {
        let take = |h: usize, back: bool| {
            let mut q = lock(&groups[h]);
            let x = if back { q.pop_back() } else { q.pop_front() };
            if x.is_some() {
                left.fetch_sub(1, Ordering::AcqRel);
            }
            x
        };
        let mut s: Option<S> = None;
        let mut mine = Vec::new();
        begun[g].store(true, Ordering::Release);
        // A panic leaves this group's items to nobody (the others do not take from a
        // group that has begun): drop them so that the others stop waiting for them.
        struct Drain<'a, T>(&'a Mutex<VecDeque<(usize, T)>>, &'a AtomicUsize);
        impl<T> Drop for Drain<'_, T> {
            fn drop(&mut self) {
                if thread::panicking() {
                    let mut q = lock(self.0);
                    self.1.fetch_sub(q.len(), Ordering::AcqRel);
                    q.clear();
                }
            }
        }
        let _drain = Drain(&groups[g], &left);
        while let Some((c, x)) = take(g, false) {
            mine.push((c, f(s.get_or_insert_with(&init), c, x)));
        }
        // the groups of owners that have not come, after a grace (an owner that has
        // begun keeps its chunks: taking the last ones from a busy owner would move its
        // data to this core for the next pass)
        let idle = Instant::now();
        let mut worked = Duration::ZERO;
        'steal: while left.load(Ordering::Acquire) > 0 {
            let waited = idle.elapsed().saturating_sub(worked);
            if waited < GRACE {
                std::hint::spin_loop();
                continue;
            }
            for h in (0..groups.len()).filter(|&h| h != g) {
                if begun[h].load(Ordering::Acquire) {
                    continue;
                }
                if let Some((c, x)) = take(h, true) {
                    TAKEN.fetch_add(1, Ordering::Relaxed);
                    let t = Instant::now();
                    mine.push((c, f(s.get_or_insert_with(&init), c, x)));
                    worked += t.elapsed();
                    continue 'steal;
                }
            }
            if waited > SPIN {
                thread::yield_now();
            }
        }
        if !mine.is_empty() {
            lock(&outs[g]).extend(mine);
        }
    };
    dispatch(threads, &group);
    in_item_order(outs, n)
}

/// The team of `threads` when it runs this call alone on the caller (see
/// [`Team::run`]; a busy team is not asked); time it with [`timed_alone`].
fn solo(threads: usize) -> Option<&'static Mutex<Team>> {
    let t = team(threads)?;
    let alone = t.try_lock().ok()?.solo();
    alone.then_some(t)
}

/// `run()` on the caller, a call that [`solo`] sent there, timed for the team's pace.
fn timed_alone<R>(t: &Mutex<Team>, run: impl FnOnce() -> R) -> R {
    let t0 = Instant::now();
    let out = run();
    if let Ok(mut t) = t.try_lock() {
        t.alone_took(t0.elapsed());
    }
    out
}

/// `f(g)` on thread g of the team of `threads` (the caller is thread 0), or through
/// `rayon::broadcast` when the team is busy.
fn dispatch(threads: usize, f: &(dyn Fn(usize) + Sync)) {
    match team(threads).map(|t| t.try_lock()) {
        Some(Ok(mut t)) => t.run(f),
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
    let serial = |items: Vec<T>| {
        items
            .into_iter()
            .enumerate()
            .map(|(c, x)| f(c, x))
            .collect()
    };
    if threads <= 1 || n <= 1 {
        return serial(items);
    }
    if let Some(t) = solo(threads) {
        return timed_alone(t, || serial(items));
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
        // appended, not assigned: a result once stored stays
        lock(&outs[g]).extend(mine);
    };
    dispatch(threads, &work);
    in_item_order(outs, n)
}

/// The results of `n` items, each thread's as (item index, result), in item order.
fn in_item_order<R>(outs: Vec<Mutex<Vec<(usize, R)>>>, n: usize) -> Vec<R> {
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

/// `a()` on the calling thread and `b()` on a helper (on the caller too when the helper
/// comes late; both here, in order, on one thread).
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

    /// Every item once, results in item order, a thread's items in order with one state,
    /// on pools of 1–3 threads and many calls (the helpers park and wake between some of
    /// them, so some calls find a helper late and its items taken by another thread).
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
                // a state stays on the thread that made it and counts its items
                assert!(got.iter().all(|g| g.3 == g.4));
                let mut per_thread: Vec<(thread::ThreadId, Vec<usize>)> = Vec::new();
                for g in &got {
                    match per_thread.iter_mut().find(|(t, _)| *t == g.4) {
                        Some((_, v)) => v.push(g.2),
                        None => per_thread.push((g.4, vec![g.2])),
                    }
                }
                for (_, mut v) in per_thread {
                    v.sort_unstable();
                    assert_eq!(v, (1..=v.len()).collect::<Vec<_>>());
                }
                if call % 50 == 49 {
                    thread::sleep(Duration::from_millis(2));
                }
            }
        }
    }

    /// A helper held up inside its group (as by another process on its core) makes the
    /// caller wait; after the team's probes it runs the calls alone on the caller, in
    /// item order, and the results are the same. (Four threads: no other test uses
    /// that team.)
    #[test]
    fn a_held_up_helper_sends_the_calls_to_the_caller() {
        let pool = pool(4);
        let call = |slow: bool| {
            pool.install(|| {
                let caller = thread::current().id();
                run(
                    (0..4).collect(),
                    &[0, 1, 2, 3, 4],
                    || (),
                    |_, c, x: i32| {
                        // held up on a helper only (a caller that takes the item while
                        // the helper is late waits as long for nothing)
                        if slow && c == 1 && thread::current().id() != caller {
                            thread::sleep(Duration::from_millis(1));
                        }
                        (x, thread::current().id())
                    },
                )
            })
        };
        // a shared probe, then an alone probe, which is faster
        for _ in 0..2 * WINDOW {
            let got = call(true);
            assert_eq!(
                got.iter().map(|g| g.0).collect::<Vec<_>>(),
                vec![0, 1, 2, 3]
            );
        }
        let got = call(false);
        assert_eq!(
            got.iter().map(|g| g.0).collect::<Vec<_>>(),
            vec![0, 1, 2, 3]
        );
        let first = got[0].1;
        assert!(got.iter().all(|g| g.1 == first), "{got:?}");
    }

    /// The team whose callers [`publish_delay`] holds up (no other test uses six threads).
    const DELAYED_TEAM: usize = 6;
    static DELAY_ON: AtomicBool = AtomicBool::new(false);

    /// Called between putting a job in the slot and publishing its epoch: a caller
    /// preempted there (a loaded machine) left a window in which a helper ran a job
    /// twice. The test below holds that window open for a millisecond.
    pub(super) fn publish_delay() {
        let me = thread::current();
        if DELAY_ON.load(Ordering::SeqCst) && me.name() == Some("heapseg-delayed-caller") {
            thread::sleep(Duration::from_millis(1));
        }
    }

    /// Every helper runs its group at most once per job, even when it comes late to one
    /// job and finds the next in the slot before that job's epoch is published (the
    /// caller preempted in between). With `e != seen` instead of `e > seen` in
    /// [`helper`] it ran the next job twice, and `run_shared`, which then assigned a
    /// group's results, lost the first run's: "every item was run" in the full suite.
    #[test]
    fn a_helper_runs_a_job_once_when_the_epoch_comes_late() {
        DELAY_ON.store(true, Ordering::SeqCst);
        let (worst, late) = thread::Builder::new()
            .name("heapseg-delayed-caller".into())
            .spawn(|| {
                let mut worst = 0usize;
                let mut late = 0usize;
                for _ in 0..100 {
                    // let the helpers park, so that they wake late for the next job
                    thread::sleep(Duration::from_micros(300));
                    for _ in 0..2 {
                        let runs: Vec<AtomicUsize> =
                            (0..DELAYED_TEAM).map(|_| AtomicUsize::new(0)).collect();
                        dispatch(DELAYED_TEAM, &|g| {
                            runs[g].fetch_add(1, Ordering::SeqCst);
                        });
                        let r: Vec<usize> = runs.iter().map(|a| a.load(Ordering::SeqCst)).collect();
                        assert_eq!(r[0], 1, "the caller runs group 0 once: {r:?}");
                        late += r[1..].iter().filter(|&&x| x == 0).count();
                        worst = worst.max(*r.iter().max().unwrap_or(&0));
                    }
                }
                (worst, late)
            })
            .unwrap()
            .join()
            .unwrap();
        DELAY_ON.store(false, Ordering::SeqCst);
        assert_eq!(worst, 1, "a group ran more than once in one job");
        // the scenario happened: some helpers came too late for a job
        assert!(
            late > 0,
            "no helper came late; the test did not open the window"
        );
    }

    /// The probe alternates blocks of both ways, chooses alone only when it is clearly
    /// faster, runs `RUN_CALLS` calls that way and probes again.
    #[test]
    fn the_pace_probes_in_alternate_blocks_and_needs_a_clear_gain() {
        let probe = |shared_us: u64, alone_us: u64| {
            let mut p = Pace::new();
            let mut ways = Vec::new();
            for _ in 0..2 * WINDOW {
                let a = p.alone();
                ways.push(a);
                p.record(Duration::from_micros(if a { alone_us } else { shared_us }));
            }
            (p, ways)
        };
        let (p, ways) = probe(100, 50);
        assert_eq!(ways.iter().filter(|&&a| a).count() as u32, WINDOW);
        assert!(ways[..BLOCK as usize].iter().all(|&a| !a));
        assert!(ways[BLOCK as usize..2 * BLOCK as usize].iter().all(|&a| a));
        assert!(p.alone(), "alone at half the time");
        // 10 % faster alone is not enough; 20 % is
        assert!(!probe(100, 90).0.alone());
        assert!(probe(100, 80).0.alone());
        // after the run, a new probe that begins shared
        let (mut p, _) = probe(100, 50);
        for _ in 0..RUN_CALLS {
            assert!(p.alone());
            p.record(Duration::from_micros(50));
        }
        assert!(!p.alone());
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
