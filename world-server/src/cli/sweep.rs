//! `world-server sweep` and `world-server sweep merge`: their command lines and commands.

use super::CliError;
use rendezvous_engine::run::{AgentsMode, Timing};
use rendezvous_engine::scenario::Overrides;
use rendezvous_lab::benchmark::Variant;
use rendezvous_lab::pool::default_jobs;
use rendezvous_lab::sweep::axes::{AxisDef, FaultAxes, SweepSpec};
use rendezvous_lab::sweep::shard::{Merged, Shard, ShardMeta, SweepDefinition, merge};
use rendezvous_lab::sweep::{
    Execution, Row, SweepError, parse_seeds, run_sweep, table, write_outputs,
};
use std::path::{Path, PathBuf};

/// The most runs one sweep may have.
const MAX_POINTS: usize = 1_000_000;

/// `world-server sweep`: a sweep, or `sweep merge` of shard folders.
#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepCommand {
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    #[command(flatten)]
    pub sweep: SweepRequest,
}

#[derive(clap::Subcommand, Debug)]
pub enum SweepAction {
    /// Merge the output folders of `sweep --shard I/N` runs into one sweep's `runs.csv`,
    /// plots and table, in the unsharded order. Refuses shards of different sweeps, a point
    /// held twice and missing points (unless --allow-missing). Exit 2 on a refusal.
    Merge(MergeArgs),
}

/// `world-server sweep merge`'s flags.
#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// Shard output folders (each with `shard.json` and `runs.csv`).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder [default: `merged` beside the first folder].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Merge even if points are missing (they are listed on stderr, and absent from the
    /// outputs).
    #[arg(long)]
    pub allow_missing: bool,
    /// No table.
    #[arg(long)]
    pub quiet: bool,
}

/// `world-server sweep`'s arguments (also its command line).
#[derive(clap::Args, Debug)]
pub struct SweepRequest {
    /// Scenario file.
    #[arg(required = true)]
    pub scenario: Option<PathBuf>,
    /// Controller variants (`kind` or `kind:circulation`), comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub controllers: Vec<String>,
    /// Seeds: `1..20` (inclusive) or `1,5,9`.
    #[arg(long)]
    pub seeds: Option<String>,
    #[command(flatten)]
    pub faults: FaultAxes,
    /// Sensing ranges.
    #[arg(long, value_delimiter = ',')]
    pub sensing_range: Vec<f64>,
    /// Simulated seconds per run, replacing `[world].duration`.
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// lockstep: every tick waits for every agent (deterministic); realtime: ticks follow the
    /// wall clock at 1/dt (what --extra-delay-ms needs; the results are not reproducible, and
    /// the table says so).
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Timing,
    /// Where agents run: inside the server, or one robot-agent process per robot over
    /// iceoryx2, as `run --agents process`.
    #[arg(long, value_enum, default_value = "in-process")]
    pub agents: AgentsMode,
    /// Process agents: the robot-agent executable [default: next to world-server].
    #[arg(long)]
    pub agent_bin: Option<PathBuf>,
    /// Run only shard I of N (I from 1 to N): the points whose index k in the full sweep has
    /// k mod N = I - 1. Writes `shard.json` beside the outputs for `sweep merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Runs at once [default: the number of cores; 1 with --mode realtime, so that runs paced
    /// by the wall clock do not share cores].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output folder.
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
    /// No progress bar and no table.
    #[arg(long)]
    pub quiet: bool,
}

/// `world-server sweep ...` or `world-server sweep merge ...`.
pub fn sweep_command(c: &SweepCommand) -> Result<u8, CliError> {
    // Both are required unless `merge` is given (clap checks).
    match (&c.action, &c.sweep.scenario, &c.sweep.out) {
        (Some(SweepAction::Merge(m)), _, _) => merge_command(m),
        (None, Some(scenario), Some(out)) => sweep(&c.sweep, scenario, out),
        _ => Err(CliError::BadInput(
            "sweep needs a scenario and --out (or `sweep merge DIR...`)".into(),
        )),
    }
}

impl From<SweepError> for CliError {
    fn from(e: SweepError) -> Self {
        match e {
            SweepError::Scenario(e) => CliError::Scenario(e),
            SweepError::Refused(s) => CliError::BadInput(s),
            SweepError::Run(s) => CliError::Failed(s),
        }
    }
}

fn spec(r: &SweepRequest) -> Result<SweepSpec, CliError> {
    Ok(SweepSpec {
        controllers: r
            .controllers
            .iter()
            .map(|v| Variant::parse(v))
            .collect::<Result<_, _>>()
            .map_err(CliError::BadInput)?,
        seeds: r
            .seeds
            .as_deref()
            .map(parse_seeds)
            .transpose()
            .map_err(CliError::BadInput)?
            .unwrap_or_default(),
        faults: r.faults.clone(),
        sensing_range: r.sensing_range.clone(),
        base: Overrides {
            duration: r.duration,
            ..Overrides::default()
        },
    })
}

/// How the runs are made, from `--mode`, `--agents` and `--agent-bin`; refuses what a sweep
/// cannot do (external agents, a realtime-only axis in lockstep).
fn execution(r: &SweepRequest) -> Result<Execution, CliError> {
    let realtime = r.mode == Timing::Realtime;
    if !realtime && !r.faults.extra_delay_ms.is_empty() {
        return Err(CliError::BadInput(
            "--extra-delay-ms is a wall-clock delay: it needs --mode realtime (lockstep ignores it)"
                .into(),
        ));
    }
    let agent_bin = match r.agents {
        AgentsMode::InProcess => {
            if r.agent_bin.is_some() {
                return Err(CliError::BadInput(
                    "--agent-bin starts agent processes; it needs --agents process".into(),
                ));
            }
            None
        }
        AgentsMode::Process => Some(match &r.agent_bin {
            Some(b) if b.is_file() => b.clone(),
            Some(b) => {
                return Err(CliError::BadInput(format!(
                    "--agent-bin {}: no such file",
                    b.display()
                )));
            }
            None => super::plan::agent_bin(None)?,
        }),
        AgentsMode::External => {
            return Err(CliError::BadInput(
                "a sweep starts its own agents: --agents in-process or process, not external"
                    .into(),
            ));
        }
    };
    Ok(Execution {
        realtime,
        agent_bin,
    })
}

/// `world-server sweep`: every point, or one shard's.
pub fn sweep(r: &SweepRequest, scenario: &Path, out: &Path) -> Result<u8, CliError> {
    let spec = spec(r)?;
    let exec = execution(r)?;
    let total = spec
        .point_count()
        .filter(|&n| n <= MAX_POINTS)
        .ok_or_else(|| {
            CliError::BadInput(format!(
                "the sweep has more than {MAX_POINTS} runs: too many for one sweep"
            ))
        })?;
    let points = r.shard.map_or((0..total).collect(), |s| s.points(total));
    if let (Some(s), true) = (r.shard, points.is_empty()) {
        eprintln!("warning: shard {s} holds no points (the sweep has {total})");
    }
    let jobs = r
        .jobs
        .unwrap_or_else(|| if exec.realtime { 1 } else { default_jobs() })
        .max(1);
    let rows = run_sweep(scenario, &spec, &exec, &points, jobs, !r.quiet)?;
    let axes = spec.axes();
    let files = write_outputs(out, &rows, &axes).map_err(CliError::Failed)?;
    if let Some(shard) = r.shard {
        let bytes = std::fs::read(scenario)
            .map_err(|e| CliError::Failed(format!("cannot read {}: {e}", scenario.display())))?;
        let definition = SweepDefinition::new(&spec, &exec, &bytes);
        ShardMeta::new(scenario, definition, shard, total)
            .write(out)
            .map_err(CliError::Failed)?;
    }
    report(r.quiet, &rows, &axes, &files, out);
    Ok(0)
}

/// `world-server sweep merge`.
fn merge_command(m: &MergeArgs) -> Result<u8, CliError> {
    let out = m
        .out
        .clone()
        .unwrap_or_else(|| default_merge_out(&m.dirs[0]));
    if m.dirs.iter().any(|d| same_dir(d, &out)) {
        return Err(CliError::BadInput(format!(
            "--out {} is one of the shard folders; merge into another folder",
            out.display()
        )));
    }
    let Merged {
        definition,
        rows,
        total_points,
        missing,
    } = merge(&m.dirs, m.allow_missing)?;
    if !missing.is_empty() {
        eprintln!(
            "warning: merged {} of {total_points} points; missing: {missing:?}",
            rows.len()
        );
    }
    let axes: &[AxisDef] = &definition.axes;
    let files = write_outputs(&out, &rows, axes).map_err(CliError::Failed)?;
    report(m.quiet, &rows, axes, &files, &out);
    Ok(0)
}

/// `merged` beside the first shard folder.
fn default_merge_out(first: &Path) -> PathBuf {
    first
        .parent()
        .map_or_else(|| PathBuf::from("merged"), |p| p.join("merged"))
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

fn report(quiet: bool, rows: &[Row], axes: &[AxisDef], files: &[String], out: &Path) {
    if !quiet {
        print!("{}", table(rows, axes));
        println!(
            "\none line per point over its seeds; every run is a row of runs.csv\nwrote {} into {}",
            files.join(", "),
            out.display()
        );
    }
}
