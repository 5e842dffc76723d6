//! The in-process tick allocates nothing once warmed up (issue 24, item 2): a counting global
//! allocator sees every allocation of the process, the rayon workers' included, and the run's
//! progress sink, called every 64 ticks from inside the run loop, reads the count. Every
//! window of 64 ticks after the first two (the warm-up, 128 ticks: the fault channels' queues, the
//! contact lists and the rayon deques reach their working size there) must allocate nothing,
//! through every stage: sensing, faults, the agents, the world step, the observers (digest,
//! settling, contacts) and the stage timings.
//!
//! Its own binary without the test harness (`harness = false`): the count is process-wide,
//! so nothing else may run beside it, libtest's own thread included.
//!
//! Two exceptions, both outside this project's code, are stated and bounded rather than
//! hidden:
//! - with 2 threads, each hand-off to the rayon pool from the tick loop's thread goes
//!   through rayon's injector queue (crossbeam-deque), which allocates one block of 63 job
//!   slots per 63 hand-offs: at most `4 * 64 / 63 + 1` per window (sense, exchange,
//!   integrate and the observers' pass, the digest beside settling, hand off once per
//!   tick), all of one size;
//! - `orca` calls `dodgy_2d`, which builds its ORCA lines in fresh `Vec`s per robot and
//!   tick: its counts are printed, not asserted.

use rendezvous_engine::run::{ProgressSink, RunPlan, run};
use rendezvous_engine::scenario::{DelayDistribution, OnCommandLoss, Overrides, Reorder};
use rendezvous_engine::workers::Workers;
use rendezvous_tests::load;
use shared_types::ControllerKind;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
/// `RDV_ALLOC_TRACE=N`: print the backtraces of the first N allocations after the warm-up
/// (to find what allocates when this test fails; `RDV_ALLOC_ONLY` picks the cases).
static TRACES_LEFT: AtomicU64 = AtomicU64::new(0);
static TRACING: AtomicBool = AtomicBool::new(false);
/// The sizes of the first allocations after the warm-up (0: empty slot).
static SIZES: [AtomicU64; 64] = [const { AtomicU64::new(0) }; 64];
static SIZES_SEEN: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static IN_TRACE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn counted(layout: Layout) {
    if !COUNTING.load(Ordering::Relaxed) {
        return;
    }
    ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    if !TRACING.load(Ordering::Relaxed) {
        return;
    }
    let k = SIZES_SEEN.fetch_add(1, Ordering::Relaxed) as usize;
    if let Some(slot) = SIZES.get(k) {
        slot.store(layout.size() as u64, Ordering::Relaxed);
    }
    if !IN_TRACE.get() {
        IN_TRACE.set(true);
        if TRACES_LEFT
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, |n| n.checked_sub(1))
            .is_ok()
        {
            let bt = std::backtrace::Backtrace::force_capture();
            eprintln!("allocation of {} bytes:\n{bt}", layout.size());
        }
        IN_TRACE.set(false);
    }
}

// SAFETY: every call is passed to the system allocator unchanged; the counters are atomics.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        counted(layout);
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        counted(layout);
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        counted(layout);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Ticks left out at the start: the first two windows.
const WARM_UP_TICKS: u64 = 128;
/// The run's length: 10 windows of 64 ticks at dt = 0.01 (and the final view).
const DURATION_S: f64 = 6.4;

/// The allocation count at every progress call, into a buffer reserved before the run.
struct Windows(Vec<(u64, u64)>);

impl ProgressSink for Windows {
    fn progress(&mut self, tick: u64, ticks: u64, _: f64, _: usize) {
        if self.0.len() < self.0.capacity() {
            self.0.push((tick, ALLOCATIONS.load(Ordering::Relaxed)));
        }
        // Sizes and traces from the warm-up's end to the last step (not the final view's).
        TRACING.store(tick >= WARM_UP_TICKS && tick < ticks, Ordering::Relaxed);
    }
}

/// `(first tick, allocations)` of each 64-tick window of one run after the first, and
/// last the final view's (first tick = the run's length).
fn windows(plan: &RunPlan) -> Vec<(u64, u64)> {
    let mut w = Windows(Vec::with_capacity(64));
    SIZES.iter().for_each(|s| s.store(0, Ordering::SeqCst));
    SIZES_SEEN.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    let summary = run(plan, &mut w);
    COUNTING.store(false, Ordering::SeqCst);
    TRACING.store(false, Ordering::SeqCst);
    let summary = summary.expect("an in-process run");
    assert!(summary.stage_us.is_some(), "the stage timings are on");
    let counts = w.0;
    counts
        .windows(2)
        .map(|p| (p[0].0, p[1].1 - p[0].1))
        .collect()
}

fn heavy_faults() -> Overrides {
    Overrides {
        sensing_delay_ticks: Some(4),
        sensing_jitter_ticks: Some(2.0),
        sensing_delay_distribution: Some(DelayDistribution::Normal),
        reorder: Some(Reorder::Deliver),
        command_delay_ticks: Some(2),
        command_jitter_ticks: Some(1.0),
        command_ge_p: Some(0.02),
        command_ge_r: Some(0.2),
        on_command_loss: Some(OnCommandLoss::HoldLast),
        command_timeout_ms: Some(200.0),
        sensing_loss: Some(0.1),
        sensing_loss_correlation: Some(0.3),
        noise: Some(0.05),
        neighbour_miss: Some(0.1),
        obstacle_miss: Some(0.05),
        ..Overrides::default()
    }
}

/// The distinct sizes of the allocations after the warm-up (of the first 64).
fn sizes() -> Vec<u64> {
    let mut v: Vec<u64> = SIZES
        .iter()
        .map(|s| s.load(Ordering::SeqCst))
        .filter(|&s| s > 0)
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// What one case may allocate per 64-tick window after the warm-up.
fn allowed(name: &str, threads: usize) -> Option<u64> {
    match (name, threads) {
        ("orca", _) => None,
        (_, 1) => Some(0),
        // Rayon's injector: one block per 63 hand-offs, four hand-offs per tick.
        _ => Some(4 * 64 / 63 + 1),
    }
}

/// `threads` workers, in chunks of 2 robots so that every stage goes through the pool, its
/// threads started (they allocate their queues as they start, which must not fall into a
/// run).
fn started(threads: usize) -> Workers {
    let workers = Workers::new(threads).unwrap().with_chunk(2);
    if let Some(pool) = workers.pool_for(usize::MAX) {
        pool.broadcast(|_| ());
    }
    workers
}

fn main() {
    let traces = std::env::var("RDV_ALLOC_TRACE").map_or(0, |v| v.parse().unwrap_or(0));
    TRACES_LEFT.store(traces, Ordering::SeqCst);
    let mut cases: Vec<(String, Overrides)> = ControllerKind::ALL
        .iter()
        .map(|&k| {
            let o = Overrides {
                controller: Some(k),
                ..Overrides::default()
            };
            (k.name().to_string(), o)
        })
        .collect();
    cases.push(("modified-nsb, heavy faults".into(), heavy_faults()));
    // `RDV_ALLOC_ONLY=orca`: only the cases whose name holds it (with RDV_ALLOC_TRACE).
    if let Ok(only) = std::env::var("RDV_ALLOC_ONLY") {
        cases.retain(|(name, _)| name.contains(&only));
    }
    // One pool for every case: a pool dropped lets its threads exit later, and their exit
    // (crossbeam-epoch's last garbage bag) allocates, in whatever run is going on then.
    let pool = started(2);
    let mut failures = Vec::new();
    for (name, mut overrides) in cases {
        overrides.duration = Some(DURATION_S);
        let sc = load("fig7-modified-swarm", &overrides);
        for workers in [started(1), pool.clone()] {
            let threads = workers.threads();
            let plan = RunPlan {
                workers,
                ..RunPlan::in_process(sc.clone())
            };
            let w = windows(&plan);
            assert!(w.len() >= 8, "{name}: {w:?}");
            let after: Vec<(u64, u64)> = w[..w.len() - 1]
                .iter()
                .copied()
                .filter(|&(from, _)| from >= WARM_UP_TICKS)
                .collect();
            let most = after.iter().map(|a| a.1).max().unwrap_or(0);
            let sizes = sizes();
            let verdict = match allowed(&name, threads) {
                None => "not asserted (dodgy_2d allocates)".to_string(),
                Some(limit) if most <= limit && sizes.len() <= 1 => format!("ok (at most {limit})"),
                Some(limit) => {
                    failures.push(format!(
                        "{name}, {threads} threads: (first tick, allocations) {after:?}, sizes {sizes:?}, allowed {limit} of one size"
                    ));
                    "FAILED".into()
                }
            };
            println!(
                "{name}, {threads} threads: most {most} per window after tick {WARM_UP_TICKS}, sizes {sizes:?}: {verdict}"
            );
        }
    }
    assert!(
        failures.is_empty(),
        "ticks allocated after the warm-up:\n{}",
        failures.join("\n")
    );
    println!("in-process ticks allocate nothing after the warm-up: ok");
}
