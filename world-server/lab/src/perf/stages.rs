//! The bench's stage table: where the ticks of its lockstep and in-process runs went, from
//! each run's `stage_us` (see `rendezvous_engine::sim::stages`).

use super::BenchReport;
use rendezvous_engine::sim::stages::{StageLatency, StageReport};
use std::fmt::Write as _;

/// The stages of a report in tick order, with their names.
fn stages(r: &StageReport) -> [(&'static str, Option<StageLatency>); 7] {
    [
        ("sense", r.sense),
        ("deliver", r.deliver),
        ("exchange", r.exchange),
        ("apply", r.apply),
        ("integrate", r.integrate),
        ("observe", r.observe),
        ("record", r.record),
    ]
}

/// Each stage's share of the stages' summed mean time (the tick, less the loop's own work).
pub fn shares(r: &StageReport) -> [(&'static str, f64); 7] {
    let all = stages(r);
    let total: f64 = all.iter().filter_map(|(_, l)| l.map(|l| l.mean)).sum();
    all.map(|(name, l)| (name, l.map_or(0.0, |l| l.mean / total.max(1e-12))))
}

fn row(s: &mut String, what: &str, r: &StageReport) {
    let shares = shares(r);
    let cells: Vec<String> = stages(r)
        .iter()
        .zip(shares)
        .map(|((_, l), (_, share))| match l {
            Some(l) => format!("{:.1} / {:.1} ({:.0}%)", l.p50, l.p99, 100.0 * share),
            None => "-".into(),
        })
        .collect();
    let _ = writeln!(s, "| {what} | {} | {} |", r.ticks, cells.join(" | "));
}

/// Stage p50 / p99 in microseconds and each stage's share of the mean tick, for every
/// lockstep and in-process run of the report.
pub fn table(r: &BenchReport) -> String {
    let mut s = String::from(
        "\n| stages, us p50 / p99 (share of time) | ticks | sense | deliver | exchange | apply | integrate | observe | record |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for l in &r.lockstep {
        if let Some(st) = &l.stage_us {
            row(
                &mut s,
                &format!("{} agent processes, lockstep", l.agents),
                st,
            );
        }
    }
    for t in &r.inprocess {
        if let Some(st) = &t.stage_us {
            row(
                &mut s,
                &format!("{} robots in-process, 1 thread", t.robots),
                st,
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_add_up_over_the_stages_run() {
        let l = |mean| {
            Some(StageLatency {
                p50: mean,
                p99: mean,
                max: mean,
                mean,
            })
        };
        let r = StageReport {
            ticks: 3,
            sense: l(3.0),
            deliver: l(1.0),
            exchange: l(4.0),
            apply: l(1.0),
            integrate: l(1.0),
            observe: None,
            record: None,
        };
        let sh = shares(&r);
        assert!((sh.iter().map(|s| s.1).sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(sh[2], ("exchange", 0.4));
        assert_eq!(sh[6], ("record", 0.0));
    }
}
