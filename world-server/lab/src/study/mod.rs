//! `world-server study robustness`: how much sensing delay and command loss each controller
//! takes, on seeded maps of several families (in-process lockstep, all cores). Every
//! (family, map, controller, delay, loss) is one run; the cells (controller x delay x loss,
//! per family and over all) give the share of strict successes, of runs with every robot in
//! and of runs with contact, and the median time to consensus. Outputs: `cells.csv`,
//! `study.json`, `runs.csv` and one heatmap SVG per controller (`strict-success-<c>.svg`,
//! delay across, loss down).
//!
//! The output folder is resumable: each finished run is appended to `runs.jsonl` at once,
//! so a killed study started again with the same flags runs only what is missing; the
//! outputs are computed from the log in task order, so they equal an uninterrupted study's.

pub mod cells;
pub mod log;
pub mod request;

use crate::benchmark::run_in_process;
use crate::maps::families;
use log::RunLog;
use rendezvous_engine::scenario::{DelayDistribution, Overrides, Scenario};
pub use request::{LossModel, Manifest, RobustnessArgs, StudyCommand};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// A study failed: bad flags or folder (exit 2), or a run or a file could not be made (exit 1).
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("{0}")]
    BadInput(String),
    #[error("{0}")]
    Failed(String),
}

/// One run of the study, as `runs.jsonl` and `runs.csv` hold it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyRun {
    /// Its place in the study's task order (what makes a resumed study's outputs equal).
    pub index: usize,
    pub family: String,
    pub map: String,
    pub controller: String,
    pub sensing_delay_ms: f64,
    pub loss: f64,
    /// The outcome class (`sim/classify.rs`).
    pub class: String,
    /// Every robot in, settled, no contact (class `success`).
    pub strict_success: bool,
    /// Every robot in at the end, contact or not.
    pub all_in: bool,
    /// Any body touched another or an obstacle.
    pub contact: bool,
    /// Contact events (robot-obstacle + robot-robot).
    pub contacts: u64,
    pub time_to_consensus: Option<f64>,
    /// Commands the loss model dropped, over all robots.
    pub dropped_commands: u64,
    pub sim_time: f64,
}

/// One unit of work: indices into the request's lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Task {
    pub index: usize,
    pub family: usize,
    pub map: u64,
    pub controller: usize,
    pub delay: usize,
    pub loss: usize,
}

/// Every run of the study, in order: family, map, controller, delay, loss (the last fastest).
pub fn tasks(m: &Manifest) -> Vec<Task> {
    let mut v = Vec::new();
    for family in 0..m.families.len() {
        for map in 0..m.count {
            for controller in 0..m.controllers.len() {
                for delay in 0..m.sensing_delay_ms.len() {
                    for loss in 0..m.loss.len() {
                        v.push(Task {
                            index: v.len(),
                            family,
                            map,
                            controller,
                            delay,
                            loss,
                        });
                    }
                }
            }
        }
    }
    v
}

/// The scenario of `task`: the family's map with the controller and the cell's faults.
pub fn scenario(m: &Manifest, t: &Task) -> Result<Scenario, String> {
    let family = m.families[t.family];
    let fm = families::generate(family, m.seed, t.map);
    let variant = m.variant(t.controller)?;
    let mut ov = Overrides {
        controller: Some(variant.kind),
        circulation: Some(variant.circulation),
        duration: m.duration,
        ..Overrides::default()
    };
    let delay = m.sensing_delay_ms[t.delay];
    if delay > 0.0 {
        ov.sensing_delay_ms = Some(delay);
        if m.jitter_ms > 0.0 {
            ov.sensing_jitter_ms = Some(m.jitter_ms);
            ov.sensing_delay_distribution = Some(DelayDistribution::Normal);
        }
    }
    m.loss_model.apply(m.loss[t.loss], m.burst_ticks, &mut ov);
    ov.on_command_loss = Some(m.on_command_loss);
    ov.command_timeout_ms = Some(m.command_timeout_ms);
    let path = PathBuf::from(format!("{}.toml", fm.map.name));
    Scenario::from_raw(families::to_raw(&fm, m.seed), &path, &ov)
        .map_err(|e| format!("{} map {}: {e}", family.name(), fm.map.name))
}

/// Runs `task` and reads what the study keeps of it.
fn run_task(m: &Manifest, t: &Task) -> Result<StudyRun, String> {
    let sc = scenario(m, t)?;
    let s = run_in_process(&sc);
    let contacts = s.collisions.robot_obstacle + s.collisions.robot_robot;
    Ok(StudyRun {
        index: t.index,
        family: m.families[t.family].name().to_string(),
        map: sc.name.clone(),
        controller: m.controllers[t.controller].clone(),
        sensing_delay_ms: m.sensing_delay_ms[t.delay],
        loss: m.loss[t.loss],
        class: s.outcome.name().to_string(),
        strict_success: s.outcome == crate::benchmark::Outcome::Success,
        all_in: s.all_reached,
        contact: contacts > 0,
        contacts,
        time_to_consensus: s.time_to_consensus,
        dropped_commands: s.per_robot.iter().map(|r| r.dropped_commands).sum(),
        sim_time: s.sim_time,
    })
}

/// What a finished study reports.
#[derive(Debug, Clone)]
pub struct StudyReport {
    pub runs: Vec<StudyRun>,
    /// Runs found done in the folder when it started.
    pub resumed: usize,
    /// Runs made by this invocation, and their wall seconds.
    pub ran: usize,
    pub wall_s: f64,
    pub cells: Vec<cells::Cell>,
}

/// Runs what `out` does not hold yet, then writes every output from the whole log.
pub fn run_study(
    m: &Manifest,
    out: &Path,
    jobs: usize,
    progress: bool,
) -> Result<StudyReport, StudyError> {
    m.check().map_err(StudyError::BadInput)?;
    let all = tasks(m);
    // Every map must build before any run starts: a bad flag fails at once.
    for t in all
        .iter()
        .filter(|t| t.controller == 0 && t.delay == 0 && t.loss == 0)
    {
        let last = Task {
            delay: m.sensing_delay_ms.len() - 1,
            loss: m.loss.len() - 1,
            ..*t
        };
        scenario(m, &last).map_err(StudyError::BadInput)?;
    }
    let dt = scenario(m, &all[0]).map_err(StudyError::BadInput)?.dt;
    let (log, done) = RunLog::open(out, m)?;
    let resumed = done.len();
    let finished: std::collections::HashSet<usize> = done.iter().map(|r| r.index).collect();
    let todo: Vec<Task> = all
        .iter()
        .filter(|t| !finished.contains(&t.index))
        .copied()
        .collect();
    if progress {
        eprintln!(
            "study: {} runs, {} done before, {} to run",
            all.len(),
            resumed,
            todo.len()
        );
    }
    let started = Instant::now();
    let results = crate::pool::parallel_map(
        &todo,
        jobs,
        progress,
        |t| {
            format!(
                "{} {}",
                m.controllers[t.controller],
                m.families[t.family].name()
            )
        },
        |t| {
            let r = run_task(m, t)?;
            log.append(&r)?;
            Ok::<_, String>(r)
        },
    );
    let wall_s = started.elapsed().as_secs_f64();
    let mut runs = done;
    for r in results {
        runs.push(r.map_err(StudyError::Failed)?);
    }
    runs.sort_by_key(|r| r.index);
    let cells = cells::cells(m, &runs);
    cells::write_outputs(m, out, &runs, &cells, dt).map_err(StudyError::Failed)?;
    Ok(StudyReport {
        ran: todo.len(),
        runs,
        resumed,
        wall_s,
        cells,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maps::families::Family;
    use rendezvous_engine::scenario::OnCommandLoss;

    fn manifest() -> Manifest {
        Manifest {
            families: vec![Family::Open, Family::Crowd],
            controllers: vec!["robust-nsb".into(), "orca".into()],
            sensing_delay_ms: vec![0.0, 50.0],
            jitter_ms: 10.0,
            loss: vec![0.0, 0.3],
            loss_model: LossModel::Gemodel,
            burst_ticks: 5.0,
            on_command_loss: OnCommandLoss::HoldLast,
            command_timeout_ms: 200.0,
            count: 3,
            seed: 1,
            duration: Some(5.0),
        }
    }

    /// Tasks in order, the last axis fastest; a cell's scenario carries its faults (jitter
    /// only on a non-zero delay, loss as the gemodel chain).
    #[test]
    fn tasks_and_their_faults() {
        let m = manifest();
        let t = tasks(&m);
        assert_eq!(t.len(), 2 * 3 * 2 * 2 * 2);
        assert!(t.iter().enumerate().all(|(k, t)| t.index == k));
        assert_eq!((t[1].loss, t[2].delay, t[4].controller), (1, 1, 1));
        let at = |d, l| t.iter().find(|x| x.delay == d && x.loss == l).unwrap();
        let quiet = scenario(&m, at(0, 0)).unwrap();
        assert!(
            quiet.faults[0].sensing_delay_ticks == 0 && quiet.faults[0].sensing_jitter_ticks == 0.0
        );
        assert_eq!(quiet.faults[0].command_ge_p, 0.0);
        let hard = scenario(&m, at(1, 1)).unwrap();
        let f = hard.faults[0];
        assert_eq!((f.sensing_delay_ticks, f.sensing_jitter_ticks), (5, 1.0));
        assert_eq!(f.sensing_delay_distribution, DelayDistribution::Normal);
        assert!((f.command_ge_p / (f.command_ge_p + f.command_ge_r) - 0.3).abs() < 1e-12);
        assert_eq!(f.on_command_loss, OnCommandLoss::HoldLast);
        assert_eq!(hard.duration, 5.0);
    }
}
