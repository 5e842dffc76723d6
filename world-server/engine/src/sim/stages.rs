//! Per-stage wall time of the ticks (the summary's `stage_us`, `world-server bench`).
//!
//! Each stage of a tick (sense, deliver, exchange, apply, integrate, then the observers and
//! the recording hand-off in the run loop) is measured between two reads of the monotonic
//! clock, the only cost on the tick path: one `Instant::now` (a vDSO call, no syscall on
//! Linux) per stage boundary, a few additions, and one histogram increment per stage at the
//! tick's end. Nothing allocates after [`StageTimes::on`]: the per-tick times go into fixed
//! log-bucketed histograms, not a list of samples, so a run of any length costs the same
//! memory. A disabled [`StageTimes::off`] reads no clock at all (the bench's baseline for
//! the overhead of the timings themselves).
//!
//! Precision: the buckets of `sim/log_buckets.rs`, 8 per power of two, so a reported
//! quantile is within 6.25% of the true sample, exact below 16 ns.

use serde::Serialize;
use std::time::Instant;

/// The stages of a tick, in the order they run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Sensing and the tick's ground-truth facts (`sim/sensing.rs`, metrics).
    Sense,
    /// Fault injection on what each robot receives (`sim/faults.rs`).
    Deliver,
    /// The transport: sensing out, commands back (the wait for the agents).
    Exchange,
    /// Validation, realtime hold, command faults.
    Apply,
    /// The world step.
    Integrate,
    /// Every observer but the recording (digest, metrics, settling, progress).
    Observe,
    /// Building the recording frame and handing it to the recorder or live view.
    Record,
}

impl Stage {
    pub const ALL: [Stage; STAGES] = [
        Stage::Sense,
        Stage::Deliver,
        Stage::Exchange,
        Stage::Apply,
        Stage::Integrate,
        Stage::Observe,
        Stage::Record,
    ];
}

const STAGES: usize = 7;

use super::log_buckets::{bucket, buckets_below_bit, quantile};

/// Buckets for every `u64` nanosecond count (`sim/log_buckets.rs`).
const BUCKETS: usize = buckets_below_bit(64);

/// A histogram of durations in nanoseconds over fixed logarithmic buckets.
#[derive(Clone)]
pub struct LogHistogram {
    counts: [u64; BUCKETS],
    samples: u64,
    total_ns: u64,
    max_ns: u64,
}

impl Default for LogHistogram {
    fn default() -> Self {
        Self {
            counts: [0; BUCKETS],
            samples: 0,
            total_ns: 0,
            max_ns: 0,
        }
    }
}

impl LogHistogram {
    pub fn record(&mut self, ns: u64) {
        self.counts[bucket(ns, BUCKETS)] += 1;
        self.samples += 1;
        self.total_ns = self.total_ns.saturating_add(ns);
        self.max_ns = self.max_ns.max(ns);
    }

    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The `q` quantile (0..=1) in nanoseconds: its bucket's value, at most the maximum.
    pub fn quantile_ns(&self, q: f64) -> f64 {
        quantile(self.samples, self.max_ns, q, BUCKETS, |b| self.counts[b])
    }

    /// p50, p99, max and mean, in microseconds.
    pub fn summary_us(&self) -> StageLatency {
        StageLatency {
            p50: self.quantile_ns(0.5) / 1e3,
            p99: self.quantile_ns(0.99) / 1e3,
            max: self.max_ns as f64 / 1e3,
            mean: self.total_ns as f64 / self.samples.max(1) as f64 / 1e3,
        }
    }
}

/// One stage's time per tick, microseconds (quantiles within 6.25%, see the module).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct StageLatency {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
    /// The mean: with the tick count, the stage's share of the run.
    pub mean: f64,
}

/// The summary's `stage_us`: every stage of the timed ticks, `null` for a stage the run
/// never entered (`record` without a recording or live view).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StageReport {
    /// Ticks measured (every stepped tick; the final sensing of the end state is not one).
    pub ticks: u64,
    pub sense: Option<StageLatency>,
    pub deliver: Option<StageLatency>,
    pub exchange: Option<StageLatency>,
    pub apply: Option<StageLatency>,
    pub integrate: Option<StageLatency>,
    pub observe: Option<StageLatency>,
    pub record: Option<StageLatency>,
}

/// What the tick so far spent in each stage, then the histograms it is committed to.
struct Timing {
    pending_ns: [u64; STAGES],
    entered: [bool; STAGES],
    histograms: [LogHistogram; STAGES],
}

/// The run's stage clock: [`lap`](Self::lap) at each stage's end, [`end_tick`](Self::end_tick)
/// after the tick's last stage.
pub struct StageTimes {
    /// `None`: timings off, no clock is read.
    timing: Option<Box<Timing>>,
    /// The previous lap (or the tick's start).
    mark: Option<Instant>,
}

impl StageTimes {
    /// Timings on: the histograms are allocated here, once.
    pub fn on() -> Self {
        Self {
            timing: Some(Box::new(Timing {
                pending_ns: [0; STAGES],
                entered: [false; STAGES],
                histograms: std::array::from_fn(|_| LogHistogram::default()),
            })),
            mark: None,
        }
    }

    /// Timings off: every call is a no-op.
    pub fn off() -> Self {
        Self {
            timing: None,
            mark: None,
        }
    }

    pub fn new(enabled: bool) -> Self {
        if enabled { Self::on() } else { Self::off() }
    }

    pub fn enabled(&self) -> bool {
        self.timing.is_some()
    }

    /// Starts a tick's clock.
    #[inline]
    pub fn begin_tick(&mut self) {
        if self.timing.is_some() {
            self.mark = Some(Instant::now());
        }
    }

    /// The time since the last lap belongs to `stage`.
    #[inline]
    pub fn lap(&mut self, stage: Stage) {
        let (Some(t), Some(mark)) = (self.timing.as_mut(), self.mark) else {
            return;
        };
        let now = Instant::now();
        let ns = now.saturating_duration_since(mark).as_nanos() as u64;
        t.pending_ns[stage as usize] += ns;
        t.entered[stage as usize] = true;
        self.mark = Some(now);
    }

    /// Commits the tick: each stage it entered gets one sample, its total this tick.
    pub fn end_tick(&mut self) {
        let Some(t) = self.timing.as_mut() else {
            return;
        };
        for s in 0..STAGES {
            if std::mem::take(&mut t.entered[s]) {
                t.histograms[s].record(std::mem::take(&mut t.pending_ns[s]));
            }
        }
        self.mark = None;
    }

    /// Drops a tick begun but not committed (the final view, which is not a step).
    pub fn discard_tick(&mut self) {
        if let Some(t) = self.timing.as_mut() {
            t.pending_ns = [0; STAGES];
            t.entered = [false; STAGES];
        }
        self.mark = None;
    }

    /// The histogram of `stage` (`None` with timings off).
    pub fn histogram(&self, stage: Stage) -> Option<&LogHistogram> {
        self.timing.as_ref().map(|t| &t.histograms[stage as usize])
    }

    /// The summary's `stage_us` (`None` with timings off).
    pub fn report(&self) -> Option<StageReport> {
        let t = self.timing.as_ref()?;
        let of = |s: Stage| {
            let h = &t.histograms[s as usize];
            (h.samples() > 0).then(|| h.summary_us())
        };
        Some(StageReport {
            ticks: Stage::ALL
                .iter()
                .map(|&s| t.histograms[s as usize].samples())
                .max()
                .unwrap_or(0),
            sense: of(Stage::Sense),
            deliver: of(Stage::Deliver),
            exchange: of(Stage::Exchange),
            apply: of(Stage::Apply),
            integrate: of(Stage::Integrate),
            observe: of(Stage::Observe),
            record: of(Stage::Record),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_come_from_the_buckets() {
        let mut h = LogHistogram::default();
        for us in 1..=1000u64 {
            h.record(us * 1000);
        }
        let within = |got: f64, want: f64| (got - want).abs() <= want * 0.0625;
        assert!(
            within(h.quantile_ns(0.5), 500_000.0),
            "{}",
            h.quantile_ns(0.5)
        );
        assert!(
            within(h.quantile_ns(0.99), 990_000.0),
            "{}",
            h.quantile_ns(0.99)
        );
        let s = h.summary_us();
        assert_eq!(s.max, 1000.0);
        assert!((s.mean - 500.5).abs() < 1e-9);
        assert_eq!(LogHistogram::default().quantile_ns(0.5), 0.0);
    }

    #[test]
    fn a_tick_gives_each_entered_stage_one_sample_of_its_total() {
        let mut t = StageTimes::on();
        for _ in 0..3 {
            t.begin_tick();
            t.lap(Stage::Sense);
            t.lap(Stage::Observe);
            t.lap(Stage::Observe);
            t.end_tick();
        }
        t.begin_tick();
        t.lap(Stage::Sense);
        t.discard_tick();
        let r = t.report().unwrap();
        assert_eq!(r.ticks, 3);
        assert_eq!(t.histogram(Stage::Sense).unwrap().samples(), 3);
        assert_eq!(t.histogram(Stage::Observe).unwrap().samples(), 3);
        assert!(r.sense.is_some() && r.observe.is_some());
        assert_eq!((r.exchange, r.record), (None, None));
    }

    #[test]
    fn timings_off_measure_nothing() {
        let mut t = StageTimes::off();
        t.begin_tick();
        t.lap(Stage::Sense);
        t.end_tick();
        assert!(!t.enabled());
        assert!(t.report().is_none());
        assert!(t.histogram(Stage::Sense).is_none());
    }
}
