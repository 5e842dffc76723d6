//! The commands behind `world-server`'s subcommands, callable without a process.

use crate::report::{Progress, table};
use crate::run::{self as runner, AgentsMode, Observer, RunOptions, Silent, Timing};
use crate::scenario::{Overrides, Scenario, ScenarioError};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// A failure with the exit code it maps to.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input: exit 2.
    #[error("{0}")]
    Scenario(#[from] ScenarioError),
    #[error("{0}")]
    BadInput(String),
    /// The run could not be carried out: exit 1.
    #[error("{0}")]
    Failed(String),
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Scenario(_) | CliError::BadInput(_) => 2,
            CliError::Failed(_) => 1,
        }
    }
}

pub enum Record {
    Off,
    /// `None`: the default path `runs/<scenario>.mcap`.
    To(Option<PathBuf>),
}

pub struct RunRequest {
    pub scenario: PathBuf,
    pub overrides: Overrides,
    pub agents: AgentsMode,
    pub timing: Timing,
    pub record: Record,
    pub summary: Option<PathBuf>,
    pub quiet: bool,
}

/// Which signal stopped the run (0 = none), set by the handler.
pub struct StopSignal(Arc<AtomicUsize>);

/// SIGINT and SIGTERM set `stop`; the run ends after the current tick and is summarised.
pub fn install_stop_handler(stop: &Arc<AtomicBool>) -> StopSignal {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let which = Arc::new(AtomicUsize::new(0));
    for sig in [SIGINT, SIGTERM] {
        let _ = signal_hook::flag::register(sig, Arc::clone(stop));
        let _ = signal_hook::flag::register_usize(sig, Arc::clone(&which), sig as usize);
    }
    StopSignal(which)
}

pub fn run(req: &RunRequest, stop: &AtomicBool, signal: &StopSignal) -> Result<u8, CliError> {
    let scenario = Scenario::load(&req.scenario, &req.overrides)?;
    if let Some(p) = &req.summary {
        check_writable(p)?;
    }
    match &req.record {
        Record::Off => {}
        Record::To(path) if !recorder::AVAILABLE => {
            let path = path
                .clone()
                .unwrap_or_else(|| PathBuf::from(format!("runs/{}.mcap", scenario.name)));
            eprintln!(
                "note: recording is not built yet; {} is not written (pass --no-record to silence this)",
                path.display()
            );
        }
        Record::To(_) => {}
    }
    let opts = RunOptions {
        agents: req.agents,
        timing: req.timing,
        stop: Some(stop),
    };
    let summary = if req.quiet {
        runner::run(&scenario, &opts, &mut Silent)
    } else {
        let mut p = Progress::new(scenario.ticks(), scenario.robot_count());
        let s = runner::run(&scenario, &opts, &mut p as &mut dyn Observer);
        p.finish();
        s
    }
    .map_err(|e| CliError::Failed(e.0))?;

    if let Some(p) = &req.summary {
        std::fs::write(p, summary.to_json() + "\n").map_err(|e| {
            CliError::Failed(format!("cannot write the summary {}: {e}", p.display()))
        })?;
    }
    if !req.quiet {
        print!("{}", table(&summary));
    }
    Ok(match signal.0.load(Ordering::Relaxed) {
        0 => 0,
        sig => 128 + sig as u8,
    })
}

/// Fails early, before a long run, when the summary could not be written.
fn check_writable(p: &Path) -> Result<(), CliError> {
    let dir = p
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if dir.is_dir() {
        Ok(())
    } else {
        Err(CliError::BadInput(format!(
            "cannot write the summary {}: folder {} does not exist",
            p.display(),
            dir.display()
        )))
    }
}

/// `world-server check`: validate and describe a scenario.
pub fn check(path: &Path) -> Result<u8, CliError> {
    let s = Scenario::load(path, &Overrides::default())?;
    println!("{}: ok", path.display());
    println!("  name          {}", s.name);
    if let Some(d) = &s.description {
        println!("  description   {}", d.lines().next().unwrap_or(""));
    }
    println!("  robots        {}", s.robot_count());
    println!(
        "  obstacles     {}",
        s.obstacles
            .iter()
            .map(|o| o.kind())
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "  rendezvous    [{}, {}] within {:.3}",
        s.rendezvous.x, s.rendezvous.y, s.reach_radius
    );
    println!(
        "  controller    {} (circulation {})",
        s.controller.kind.name(),
        s.controller.circulation.name()
    );
    println!(
        "  time          {} s at dt {} ({} ticks), seed {}",
        s.duration,
        s.dt,
        s.ticks(),
        s.seed
    );
    Ok(0)
}
