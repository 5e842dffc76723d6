//! The soak's samples over the run and what it reads from them: a figure's level near the
//! start and near the end, each the median of a window of samples, so one sample taken while
//! an agent was restarting moves neither.

use serde::Serialize;

/// One look at the run, `t` seconds after its first tick (wall clock).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Sample {
    pub t: f64,
    pub server_rss: Option<u64>,
    pub server_files: Option<u64>,
    pub recorder_rss: Option<u64>,
    pub recorder_files: Option<u64>,
    /// Bytes of memory the run's shared-memory objects hold, and how many there are.
    pub shm_bytes: u64,
    pub shm_files: u64,
    /// Agent processes of the run alive at this moment.
    pub agents: u64,
}

/// A time window `[from, to)` in seconds since the run's first tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Window {
    pub from: f64,
    pub to: f64,
}

impl Window {
    fn holds(&self, t: f64) -> bool {
        t >= self.from && t < self.to
    }
}

/// A figure near the start (`base`) and near the end (`end`) of its windows, with the least
/// and the most it was in between.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Level {
    pub base: u64,
    pub end: u64,
    pub min: u64,
    pub max: u64,
    /// Samples in the base and end windows.
    pub samples: (usize, usize),
}

impl Level {
    /// `(end - base) / base`; 0 for a zero base that stayed zero.
    pub fn growth(&self) -> f64 {
        if self.base == 0 {
            return if self.end == 0 { 0.0 } else { f64::INFINITY };
        }
        (self.end as f64 - self.base as f64) / self.base as f64
    }

    /// `end - base`, negative when it fell.
    pub fn change(&self) -> i64 {
        self.end as i64 - self.base as i64
    }
}

/// The level of `figure` over `samples`: medians of the samples in `base` and in `end`, the
/// range over the samples from the start of `base` to the end of `end`. `None` when a
/// window holds no sample with the figure.
pub fn level(
    samples: &[Sample],
    figure: impl Fn(&Sample) -> Option<u64>,
    base: Window,
    end: Window,
) -> Option<Level> {
    let within = |w: Window| -> Vec<u64> {
        samples
            .iter()
            .filter(|s| w.holds(s.t))
            .filter_map(&figure)
            .collect()
    };
    let (b, e) = (within(base), within(end));
    let span = within(Window {
        from: base.from,
        to: end.to,
    });
    Some(Level {
        base: median(b.clone())?,
        end: median(e.clone())?,
        min: *span.iter().min()?,
        max: *span.iter().max()?,
        samples: (b.len(), e.len()),
    })
}

fn median(mut v: Vec<u64>) -> Option<u64> {
    v.sort_unstable();
    v.get(v.len() / 2).copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t: f64, rss: u64) -> Sample {
        Sample {
            t,
            server_rss: Some(rss),
            ..Sample::default()
        }
    }

    #[test]
    fn levels_are_window_medians_that_one_spike_does_not_move() {
        let s = [
            at(0.0, 1),
            at(1.0, 100),
            at(2.0, 900),
            at(3.0, 100),
            at(8.0, 110),
            at(9.0, 5),
            at(9.5, 110),
        ];
        let w = |from, to| Window { from, to };
        let l = level(&s, |s| s.server_rss, w(1.0, 4.0), w(8.0, 10.0)).unwrap();
        assert_eq!((l.base, l.end, l.min, l.max), (100, 110, 5, 900));
        assert_eq!(l.samples, (3, 3));
        assert!((l.growth() - 0.1).abs() < 1e-12);
        assert_eq!(l.change(), 10);
        assert!(level(&s, |s| s.server_rss, w(4.0, 5.0), w(8.0, 10.0)).is_none());
        assert!(level(&s, |s| s.recorder_rss, w(1.0, 4.0), w(8.0, 10.0)).is_none());
    }
}
