//! Realtime: how old each applied command was, per robot, in fixed histograms.
//!
//! The ages go into per-robot histograms of fixed size (about 2.4 KB a robot), not a list
//! of every sample: a list grew by 8 bytes per robot and tick, 200 KB/s at 256 robots and
//! 100 Hz, which the soak (`world-server soak`) measured as the server's memory growing
//! without end. Buckets: those of `sim/log_buckets.rs` (exact below 16, then 8 per power
//! of two, a quantile within 6.25%); max and mean exact.

use super::RunError;
use super::observe::{Observer, WallClock};
use super::summary::{Latency, RunSummary, StalenessSummary};
use crate::sim::TickView;

use crate::sim::log_buckets::{bucket, buckets_below_bit, quantile};

/// Values up to 2^40 (ticks, or nanoseconds up to 18 minutes); larger ones land in the last
/// bucket (their max is still exact).
const BUCKETS: usize = buckets_below_bit(40);

/// One figure's histogram: counts per bucket, with the exact sum and max.
#[derive(Clone)]
struct Histogram {
    counts: Box<[u32; BUCKETS]>,
    samples: u64,
    sum: f64,
    max: u64,
}

impl Histogram {
    fn new() -> Self {
        Self {
            counts: Box::new([0; BUCKETS]),
            samples: 0,
            sum: 0.0,
            max: 0,
        }
    }

    fn record(&mut self, v: u64) {
        let c = &mut self.counts[bucket(v, BUCKETS)];
        *c = c.saturating_add(1);
        self.samples += 1;
        self.sum += v as f64;
        self.max = self.max.max(v);
    }
}

/// Several histograms read as one (a robot's, or every robot's for the run).
struct Merged<'a>(Vec<&'a Histogram>);

impl Merged<'_> {
    fn samples(&self) -> u64 {
        self.0.iter().map(|h| h.samples).sum()
    }

    fn max(&self) -> u64 {
        self.0.iter().map(|h| h.max).max().unwrap_or(0)
    }

    /// The `q` quantile: the value of the bucket holding the sample of rank `ceil(q n)`, at
    /// most the maximum.
    fn quantile(&self, q: f64) -> f64 {
        quantile(self.samples(), self.max(), q, BUCKETS, |b| {
            self.0.iter().map(|h| u64::from(h.counts[b])).sum()
        })
    }

    /// p50, p99 and max, each divided by `unit`.
    fn latency(&self, unit: f64) -> Latency {
        Latency {
            p50: self.quantile(0.5) / unit,
            p99: self.quantile(0.99) / unit,
            max: self.max() as f64 / unit,
        }
    }
}

/// Realtime: how old each applied command was, per robot: in ticks, and the wall time from
/// its sensing to its application (kept in nanoseconds, reported in microseconds).
pub struct Staleness {
    ticks: Vec<Histogram>,
    ns: Vec<Histogram>,
}

impl Staleness {
    pub fn new(n: usize) -> Self {
        Self {
            ticks: vec![Histogram::new(); n],
            ns: vec![Histogram::new(); n],
        }
    }

    fn summary(ticks: Merged<'_>, ns: Merged<'_>) -> StalenessSummary {
        let samples = ticks.samples();
        let sum: f64 = ticks.0.iter().map(|h| h.sum).sum();
        StalenessSummary {
            samples,
            mean_ticks: if samples == 0 {
                0.0
            } else {
                sum / samples as f64
            },
            ticks: ticks.latency(1.0),
            us: ns.latency(1e3),
        }
    }
}

impl Observer for Staleness {
    fn observe(&mut self, view: &TickView<'_>, _: &WallClock) -> Result<(), RunError> {
        for (i, step) in view.robots.iter().enumerate() {
            if let Some((ticks, us)) = step.staleness {
                self.ticks[i].record(ticks);
                self.ns[i].record((us.max(0.0) * 1e3) as u64);
            }
        }
        Ok(())
    }

    fn summarise(&self, s: &mut RunSummary) {
        for (i, r) in s.per_robot.iter_mut().enumerate() {
            r.staleness = Some(Self::summary(
                Merged(vec![&self.ticks[i]]),
                Merged(vec![&self.ns[i]]),
            ));
        }
        s.staleness = Some(Self::summary(
            Merged(self.ticks.iter().collect()),
            Merged(self.ns.iter().collect()),
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quantiles of a known set: 98 ages of 1 tick, one of 2 and one of 40; merged
    /// histograms read as one; no sample reads as zeros.
    #[test]
    fn quantiles_max_and_mean_from_the_histograms() {
        let mut a = Histogram::new();
        let mut b = Histogram::new();
        for _ in 0..49 {
            a.record(1);
            b.record(1);
        }
        a.record(2);
        b.record(40);
        let both = Merged(vec![&a, &b]);
        assert_eq!(both.samples(), 100);
        let l = both.latency(1.0);
        assert_eq!((l.p50, l.p99, l.max), (1.0, 2.0, 40.0));
        let s = Staleness::summary(Merged(vec![&a, &b]), Merged(vec![&a]));
        assert!((s.mean_ticks - 140.0 / 100.0).abs() < 1e-12);
        let empty = Histogram::new();
        let e = Staleness::summary(Merged(vec![&empty]), Merged(vec![&empty]));
        assert_eq!((e.samples, e.mean_ticks, e.ticks.p99), (0, 0.0, 0.0));
    }
}
