//! The bench's ORCA row: the `orca` controller's whole in-process tick at 10,000 robots
//! against the RVO2 C++ library's own `RVOSimulator::do_step` (PyPI `pyrvo`) on the same
//! agents: the same start positions (the bench's seed-1 swarm, 16 m² per robot), radius,
//! maximum speed, neighbour distance (the sensing range, 4) and 8 neighbours, each agent's
//! preferred velocity towards the rendezvous point at full speed. Only `do_step` is timed
//! (Python sets nothing per step), so the baseline is RVO2's C++ alone.
//!
//! The Python with `pyrvo` is `RDV_PYRVO_PYTHON`, else `target/pyrvo/venv/bin/python`
//! beside the running binary's `target/` (`python3 -m venv target/pyrvo/venv &&
//! target/pyrvo/venv/bin/pip install pyrvo`); without it the row is a stated skip.

use super::swarm;
use rendezvous_engine::run::{RunPlan, Silent, run};
use rendezvous_engine::workers::Workers;
use serde::Serialize;
use shared_types::ControllerKind;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The environment variable naming a Python that has `pyrvo`.
pub const PYTHON_ENV: &str = "RDV_PYRVO_PYTHON";

/// RVO2's step, timed in Python around the C++ call; prints one JSON object.
const SCRIPT: &str = r#"
import json, sys, time
from pyrvo import RVOSimulator
path, steps, gx, gy, nd, mn, radius, vmax, dt, th, tho = sys.argv[1:12]
steps, mn = int(steps), int(mn)
gx, gy, nd, radius, vmax, dt, th, tho = map(float, (gx, gy, nd, radius, vmax, dt, th, tho))
sim = RVOSimulator(dt, nd, mn, th, tho, radius, vmax)
for line in open(path):
    x, y = map(float, line.split())
    i = sim.add_agent((x, y))
    dx, dy = gx - x, gy - y
    n = max((dx * dx + dy * dy) ** 0.5, 1e-9)
    s = min(vmax, n) / n
    sim.set_agent_pref_velocity(i, (dx * s, dy * s))
times = []
for _ in range(steps):
    t = time.perf_counter()
    sim.do_step()
    times.append(time.perf_counter() - t)
times.sort()
print(json.dumps({"agents": sim.get_num_agents(), "steps": steps,
                  "median_s": times[len(times) // 2], "mean_s": sum(times) / len(times)}))
"#;

/// `orca` against RVO2: both rates, their ratio, or why RVO2 was not measured.
#[derive(Debug, Clone, Serialize)]
pub struct OrcaRow {
    pub robots: usize,
    pub ticks: u64,
    pub threads: usize,
    /// Our whole in-process tick (sensing, `orca` for every robot, the world step), ticks/s
    /// of the median tick.
    pub orca_ticks_per_s: f64,
    /// RVO2's `do_step`, steps/s of the median step (`null` when skipped).
    pub rvo2_steps_per_s: Option<f64>,
    /// orca / RVO2 (goal >= 1.5).
    pub ratio: Option<f64>,
    /// `null` with `--quick` or when RVO2 was skipped.
    pub met: Option<bool>,
    /// Why RVO2 is missing, when it is.
    pub skipped: Option<String>,
}

/// The Python that has `pyrvo`: the environment's, or the venv under `target/`.
fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(PYTHON_ENV) {
        return Some(PathBuf::from(p));
    }
    let exe = std::env::current_exe().ok()?;
    // target/<profile>/world-server (or target/<profile>/deps/<test>) -> target/
    exe.ancestors()
        .skip(1)
        .map(|d| d.join("pyrvo/venv/bin/python"))
        .take(3)
        .find(|p| p.is_file())
}

/// RVO2's median step rate on `positions`, or why it could not be measured.
fn rvo2_rate(
    positions: &[shared_types::Point2],
    goal: shared_types::Point2,
    steps: u64,
    scratch: &Path,
) -> Result<f64, String> {
    let py = python().ok_or_else(|| {
        format!(
            "RVO2 not measured: no Python with pyrvo ({PYTHON_ENV}, or python3 -m venv target/pyrvo/venv && target/pyrvo/venv/bin/pip install pyrvo)"
        )
    })?;
    let pos = scratch.join(format!("bench-rvo2-{}.txt", std::process::id()));
    let text: String = positions
        .iter()
        .map(|p| format!("{} {}\n", p.x, p.y))
        .collect();
    std::fs::write(&pos, text).map_err(|e| format!("RVO2: cannot write {}: {e}", pos.display()))?;
    let args = [
        steps.to_string(),
        goal.x.to_string(),
        goal.y.to_string(),
        "4.0".into(),
        shared_types::MAX_NEIGHBOURS.to_string(),
        "0.5".into(),
        "3.0".into(),
        "0.01".into(),
        "1.0".into(),
        "0.5".into(),
    ];
    let out = Command::new(&py)
        .args(["-c", SCRIPT])
        .arg(&pos)
        .args(&args)
        .output();
    let _ = std::fs::remove_file(&pos);
    let out = out.map_err(|e| format!("RVO2 not measured: cannot start {}: {e}", py.display()))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or("").to_string();
        return Err(format!(
            "RVO2 not measured: {} failed: {last}",
            py.display()
        ));
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .map_err(|e| format!("RVO2: unreadable output ({e})"))?;
    let median = v["median_s"].as_f64().ok_or("RVO2: no median_s")?;
    Ok(1.0 / median.max(1e-12))
}

/// The row at `n` robots over `ticks` ticks, on every core.
pub fn row(n: usize, ticks: u64, quick: bool, scratch: &Path) -> Result<OrcaRow, String> {
    let mut sc = swarm(n, ticks as f64 * 0.01, 1)?;
    sc.controller.kind = ControllerKind::Orca;
    let workers = Workers::new(Workers::all_cores())?;
    let threads = workers.threads();
    let plan = RunPlan {
        workers,
        ..RunPlan::in_process(sc.clone())
    };
    let s = run(&plan, &mut Silent).map_err(|e| e.to_string())?;
    let orca = super::goals::median_rate(&s);
    let (rvo2, skipped) = match rvo2_rate(&sc.positions, sc.rendezvous, ticks, scratch) {
        Ok(r) => (Some(r), None),
        Err(e) => (None, Some(e)),
    };
    let ratio = rvo2.map(|r| orca / r);
    Ok(OrcaRow {
        robots: n,
        ticks,
        threads,
        orca_ticks_per_s: orca,
        rvo2_steps_per_s: rvo2,
        ratio,
        met: ratio.filter(|_| !quick).map(|r| r >= 1.5),
        skipped,
    })
}

/// The row as a table line.
pub fn table(r: &OrcaRow) -> String {
    let verdict = match (r.met, &r.skipped) {
        (_, Some(why)) => format!("skipped: {why}"),
        (Some(true), _) => "met".into(),
        (Some(false), _) => "not met".into(),
        (None, _) => "- (quick)".into(),
    };
    format!(
        "\n| orca vs RVO2 do_step | robots | threads | orca ticks/s | RVO2 steps/s | ratio (goal >= 1.5) | verdict |\n|---|---|---|---|---|---|---|\n| median tick / step | {} | {} | {:.1} | {} | {} | {verdict} |\n",
        r.robots,
        r.threads,
        r.orca_ticks_per_s,
        r.rvo2_steps_per_s.map_or("-".into(), |v| format!("{v:.1}")),
        r.ratio.map_or("-".into(), |v| format!("{v:.2}")),
    )
}
