//! The recorder goal of issue 24: a realtime in-process run of 1,024 robots at 100 Hz,
//! recorded at 100 Hz and at 20 Hz, against the same run with `--no-record` in the same
//! invocation. Goals: under 1% of the ticks late and no frame dropped at 100 Hz, under
//! 0.5% late at 20 Hz. Each row also gives the record stage's p50 / p99 (`stage_us.record`,
//! what the tick pays for the hand-off), which depends less on the machine's load than the
//! overrun share does.

use super::swarm;
use rendezvous_engine::run::summary::RunSummary;
use rendezvous_engine::run::{RecordRequest, RunPlan, Silent, Timing, run};
use rendezvous_engine::workers::Workers;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// The sizes of the recorder goal's runs.
#[derive(Debug, Clone)]
pub struct RecordingSpec {
    pub robots: usize,
    pub seconds: f64,
    /// Sizes below the goal's: measure, judge nothing.
    pub quick: bool,
}

impl RecordingSpec {
    /// The goal's own sizes: 1,024 robots, 60 s.
    pub fn full() -> Self {
        Self {
            robots: 1024,
            seconds: 60.0,
            quick: false,
        }
    }

    pub fn quick() -> Self {
        Self {
            robots: 100,
            seconds: 0.5,
            quick: true,
        }
    }
}

/// One recorded run and its baseline.
#[derive(Debug, Clone, Serialize)]
pub struct RecordingRow {
    pub robots: usize,
    pub seconds: f64,
    /// The recording's snapshot rate (`--record-rate-hz`).
    pub record_hz: f64,
    pub overrun_share: f64,
    /// The same run with `--no-record`, in this invocation.
    pub baseline_overrun_share: f64,
    /// Frames the recording took and dropped (its thread was behind).
    pub frames: u64,
    pub dropped: u64,
    pub bytes: u64,
    /// `stage_us.record`: the tick's hand-off, microseconds.
    pub record_p50_us: f64,
    pub record_p99_us: f64,
    pub target: &'static str,
    /// `null` with `--quick`.
    pub met: Option<bool>,
}

/// Whether a row meets its goal: < 1% late and nothing dropped at 100 Hz, < 0.5% late at
/// 20 Hz (any other rate: the 100-Hz goal).
fn judge(record_hz: f64, overrun_share: f64, dropped: u64) -> bool {
    if record_hz <= 20.0 {
        overrun_share < 0.005
    } else {
        overrun_share < 0.01 && dropped == 0
    }
}

fn target(record_hz: f64) -> &'static str {
    if record_hz <= 20.0 {
        "< 0.5% late"
    } else {
        "< 1% late, 0 dropped"
    }
}

/// A realtime in-process run of the bench's swarm on every core, recorded at `hz` into
/// `dir` (the file removed afterwards), or not recorded.
fn realtime_run(spec: &RecordingSpec, hz: Option<f64>, dir: &Path) -> Result<RunSummary, String> {
    let sc = swarm(spec.robots, spec.seconds, 1)?;
    let path = dir.join(format!(
        "bench-recording-{}-{}.mcap",
        std::process::id(),
        hz.unwrap_or(0.0)
    ));
    let record = hz.map(|rate_hz| RecordRequest {
        path: path.clone(),
        recorder_bin: Default::default(),
        options: recorder::RecordOptions {
            rate_hz,
            existing: recorder::Existing::Replace,
            ..recorder::RecordOptions::default()
        },
    });
    let plan = RunPlan {
        timing: Timing::Realtime,
        record,
        workers: Workers::new(Workers::all_cores())?,
        ..RunPlan::in_process(sc)
    };
    let summary = run(&plan, &mut Silent).map_err(|e| e.to_string());
    let _ = std::fs::remove_file(&path);
    let _ = std::fs::remove_file(recorder::layout::path_beside(&path));
    summary
}

/// The rows at 100 Hz and 20 Hz, each recorded run right after its own `--no-record` run.
pub fn rows(
    spec: &RecordingSpec,
    dir: &Path,
    say: &dyn Fn(String),
) -> Result<Vec<RecordingRow>, String> {
    let mut rows = Vec::new();
    for hz in [100.0, 20.0] {
        say(format!(
            "recorder goal: {} robots in-process, realtime, {} s, not recorded",
            spec.robots, spec.seconds
        ));
        let base = realtime_run(spec, None, dir)?;
        say(format!("recorder goal: the same, recorded at {hz} Hz"));
        let s = realtime_run(spec, Some(hz), dir)?;
        let rec = s
            .recorder
            .as_ref()
            .ok_or("a recorded run reports its recording")?;
        let stage = s.stage_us.as_ref().and_then(|st| st.record);
        rows.push(RecordingRow {
            robots: spec.robots,
            seconds: spec.seconds,
            record_hz: hz,
            overrun_share: s.overrun_share,
            baseline_overrun_share: base.overrun_share,
            frames: rec.frames,
            dropped: rec.dropped,
            bytes: rec.bytes,
            record_p50_us: stage.as_ref().map_or(0.0, |l| l.p50),
            record_p99_us: stage.as_ref().map_or(0.0, |l| l.p99),
            target: target(hz),
            met: (!spec.quick).then(|| judge(hz, s.overrun_share, rec.dropped)),
        });
    }
    Ok(rows)
}

/// The recorder goal's table.
pub fn table(rows: &[RecordingRow]) -> String {
    let mut s = String::from(
        "\n| recorder goal (in-process, realtime 100 Hz) | late ticks | not recorded | frames / dropped | record stage p50 / p99 | goal | verdict |\n|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let verdict = match r.met {
            Some(true) => "met",
            Some(false) => "not met",
            None => "- (quick)",
        };
        let _ = writeln!(
            s,
            "| {} robots, {} s, recorded at {} Hz | {:.2}% | {:.2}% | {} / {} | {:.0} / {:.0} us | {} | {verdict} |",
            r.robots,
            r.seconds,
            r.record_hz,
            100.0 * r.overrun_share,
            100.0 * r.baseline_overrun_share,
            r.frames,
            r.dropped,
            r.record_p50_us,
            r.record_p99_us,
            r.target,
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_rate_is_judged_against_its_goal() {
        assert!(judge(100.0, 0.009, 0));
        assert!(!judge(100.0, 0.009, 1), "a dropped frame fails 100 Hz");
        assert!(!judge(100.0, 0.011, 0));
        assert!(judge(20.0, 0.004, 3), "20 Hz asks only for time");
        assert!(!judge(20.0, 0.006, 0));
    }
}
