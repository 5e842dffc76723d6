//! The commands behind `world-server`'s subcommands, callable without a process.

pub mod args;
mod maps_dir;
mod plan;
mod printable;
pub(crate) mod report;
pub mod soak;
mod study;
pub mod sweep;

use crate::cli::report::{Progress, table};
use args::{Args, Command, CompareArgs, RunArgs};
use printable::printable;
use rendezvous_engine::run::{self as runner, Silent};
use rendezvous_engine::scenario::{Overrides, Scenario, ScenarioError};
use rendezvous_engine::transport::run_dir;
use rendezvous_lab::pool::default_jobs;
use shared_types::services;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

pub use plan::MAX_PROCESS_AGENTS;

/// Runs the parsed command line; the exit code or the failure.
pub fn dispatch(args: Args) -> Result<u8, CliError> {
    match args.command {
        Command::Check { scenario } => check(&scenario),
        Command::Clean => clean(),
        Command::Maps {
            family,
            count,
            seed,
            robots,
            out,
            force,
        } => maps(family, (count, seed, robots), &out, force),
        Command::Bench {
            json,
            quick,
            ns,
            no_veth,
            realtime,
        } => bench(json.as_deref(), quick, ns, no_veth, &realtime),
        Command::FloorAgent {
            floor,
            agents,
            index,
        } => {
            rendezvous_lab::perf::floor_agent::main(&floor, agents, index).map_err(CliError::Failed)
        }
        Command::Sweep(c) => sweep::sweep_command(&c),
        Command::Soak(a) => soak::soak(&a),
        Command::Study(c) => study::study(&c),
        Command::Compare(b) => match &b.dir {
            Some(dir) => benchmark(dir, &b),
            None => benchmark_families(&b),
        },
        Command::Run(a) => run(&a),
    }
}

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

/// `world-server run`: resolves the plan, runs it, writes the summary and shows the table.
pub fn run(args: &RunArgs) -> Result<u8, CliError> {
    let stop = Arc::new(AtomicBool::new(false));
    let signal = install_stop_handler(&stop);
    let plan = plan::resolve(args, stop)?;
    // Agents and the recorder, started after this, are back at normal priority
    // (SCHED_RESET_ON_FORK) unless --agent-rt-priority asks otherwise.
    let rt = shared_types::sched::apply(plan::rt_request(args));
    for w in &rt.warnings {
        eprintln!("warning: {w}");
    }
    let finished = if plan.quiet {
        runner::run_keeping_live(&plan, &mut Silent)
    } else {
        let mut p = Progress::new(plan.scenario.ticks(), plan.scenario.robot_count());
        let s = runner::run_keeping_live(&plan, &mut p);
        p.finish();
        s
    }
    .map_err(|e| CliError::Failed(e.to_string()))?;
    let mut summary = finished.summary;
    if rt.asked_priority.is_some() || rt.mlockall_asked {
        summary.rt_scheduling = Some(rt);
    }
    if let Some(p) = &plan.summary {
        std::fs::write(p, summary.to_json() + "\n").map_err(|e| {
            CliError::Failed(format!("cannot write the summary {}: {e}", p.display()))
        })?;
    }
    if !plan.quiet {
        print!("{}", table(&summary));
    }
    // The exit code is the run's: a Ctrl-C that ends the hold afterwards is no failure.
    let stopped_by = signal.0.load(Ordering::Relaxed);
    if let Some(held) = finished.live {
        // A run stopped early is held too: the next signal ends the hold.
        if let Some(stop) = &plan.stop {
            stop.store(false, Ordering::Relaxed);
        }
        hold_live(held, &plan);
    }
    let recorder_lost = summary
        .recorder
        .as_ref()
        .is_some_and(|r| r.died || r.failed_exit.is_some());
    Ok(match stopped_by {
        0 if summary.agents_failed.is_some() => runner::agent_failure::AGENTS_FAILED_EXIT,
        0 if recorder_lost => 1,
        0 => 0,
        sig => 128 + sig as u8,
    })
}

/// `--live-hold`: serves the finished run's final state until Ctrl-C or the hold's time.
fn hold_live(held: runner::HeldLive, plan: &runner::RunPlan) {
    use std::io::Write as _;
    let _ = std::io::stdout().flush();
    eprintln!(
        "live view: the run is over; still serving its final state at ws://{} (Ctrl-C to end)",
        held.addr()
    );
    let stop = plan.stop.clone();
    let report = held.hold(&|| stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed)));
    if !plan.quiet {
        eprintln!(
            "live view closed ({} client connection(s) in all)",
            report.clients
        );
    }
}

/// An executable next to this one.
pub(crate) fn sibling(name: &str) -> Option<PathBuf> {
    std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(|d| d.join(name)))
}

/// `world-server maps`.
pub fn maps(
    family: rendezvous_lab::maps::families::Family,
    (count, seed, robots): (u64, u64, Option<usize>),
    out: &Path,
    force: bool,
) -> Result<u8, CliError> {
    use rendezvous_lab::maps::families::Family;
    if count == 0 || count > 100_000 {
        return Err(CliError::BadInput(format!(
            "--count must be 1 to 100000, got {count}"
        )));
    }
    if let Some(n) = robots {
        if family != Family::Crowd {
            return Err(CliError::BadInput(format!(
                "--robots goes with --family crowd, not {}",
                family.name()
            )));
        }
        if !(2..=10_000).contains(&n) {
            return Err(CliError::BadInput(format!(
                "--robots must be 2 to 10000, got {n}"
            )));
        }
    }
    maps_dir::prepare(out, force).map_err(CliError::BadInput)?;
    let files = rendezvous_lab::maps::families::write_maps(family, count, seed, robots, out)
        .map_err(|e| CliError::Failed(format!("cannot write maps into {}: {e}", out.display())))?;
    println!(
        "wrote {} {} maps (seed {seed}) into {}",
        files.len(),
        family.name(),
        out.display()
    );
    Ok(0)
}

/// `world-server compare DIR`: every map of the folder with every variant.
pub fn benchmark(dir: &Path, args: &CompareArgs) -> Result<u8, CliError> {
    use rendezvous_lab::benchmark::{load_maps, rows, run_benchmark, table, write_outputs};
    if args.count.is_some() || args.seed.is_some() {
        return Err(CliError::BadInput(format!(
            "--count and --seed choose generated maps and go with --families; {} holds its own maps",
            dir.display()
        )));
    }
    let variants = parse_variants(&args.variants, MAP_VARIANTS)?;
    check_duration(args.duration)?;
    let maps = load_maps(dir).map_err(CliError::BadInput)?;
    let jobs = args.jobs.unwrap_or_else(default_jobs).max(1);
    let results = run_benchmark(&maps, &variants, args.duration, jobs, !args.quiet);
    let rows = rows(&results, &variants);
    let out = args.out.clone().unwrap_or_else(|| dir.join("benchmark"));
    write_outputs(&out, &results, &rows).map_err(CliError::Failed)?;
    print!("{}", table(&rows));
    println!(
        "\nwrote benchmark.csv, .json, .md and .svg into {}",
        out.display()
    );
    Ok(0)
}

/// `world-server compare --families`: seeded maps of each family with every variant, one
/// table per family and one overall, each run judged by [`SummaryJudge`] (its window-based
/// outcome and settling metrics; another [`rendezvous_lab::benchmark::families::Judge`] goes here).
///
/// [`SummaryJudge`]: rendezvous_lab::benchmark::families::SummaryJudge
pub fn benchmark_families(args: &CompareArgs) -> Result<u8, CliError> {
    use rendezvous_lab::benchmark::families::{FamilyRequest, SummaryJudge, markdown, run_all};
    let (count, seed) = (args.count.unwrap_or(50), args.seed.unwrap_or(1));
    if count == 0 || count > 10_000 {
        return Err(CliError::BadInput(format!(
            "--count must be 1 to 10000, got {count}"
        )));
    }
    check_duration(args.duration)?;
    let mut families = Vec::with_capacity(args.families.len());
    for f in &args.families {
        if !families.contains(f) {
            families.push(*f);
        }
    }
    let req = FamilyRequest {
        families,
        count,
        seed,
        variants: parse_variants(&args.variants, FAMILY_VARIANTS)?,
        duration: args.duration,
        jobs: args.jobs.unwrap_or_else(default_jobs).max(1),
        progress: !args.quiet,
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("benchmark-families"));
    let tables = run_all(&req, &SummaryJudge, &out).map_err(CliError::Failed)?;
    for t in &tables {
        println!("{}", markdown(t));
    }
    println!(
        "wrote families.csv, .json, .md and .svg into {}",
        out.display()
    );
    Ok(0)
}

/// The map benchmark's variants when `--variants` is not given (the paper's baselines).
const MAP_VARIANTS: &[&str] = &[
    "nsb",
    "modified-nsb:paper",
    "modified-nsb:clockwise",
    "robust-nsb",
];

/// The family benchmark's: the controllers worth comparing (NSB solves no family map, so
/// with it no map is common to every variant and no median can be compared).
const FAMILY_VARIANTS: &[&str] = &["robust-nsb", "modified-nsb", "orca"];

/// `names`, or `default` when `--variants` was not given.
fn parse_variants(
    names: &[String],
    default: &[&str],
) -> Result<Vec<rendezvous_lab::benchmark::Variant>, CliError> {
    let defaults: Vec<String> = default.iter().map(|s| s.to_string()).collect();
    let names = if names.is_empty() { &defaults } else { names };
    names
        .iter()
        .map(|v| rendezvous_lab::benchmark::Variant::parse(v))
        .collect::<Result<Vec<_>, _>>()
        .map_err(CliError::BadInput)
}

/// `--duration`, when given, is a positive number of simulated seconds.
fn check_duration(duration: Option<f64>) -> Result<(), CliError> {
    match duration {
        Some(d) if !(d.is_finite() && d > 0.0) => Err(CliError::BadInput(format!(
            "--duration must be a positive number, got {d}"
        ))),
        _ => Ok(()),
    }
}

/// `world-server bench`.
pub fn bench(
    json: Option<&Path>,
    quick: bool,
    ns: Option<Vec<usize>>,
    no_veth: bool,
    realtime: &args::BenchRealtimeArgs,
) -> Result<u8, CliError> {
    use rendezvous_lab::perf::{BenchSpec, check_agent_counts, run_bench, table};
    if let Some(ns) = &ns {
        check_agent_counts(ns).map_err(CliError::BadInput)?;
    }
    let agent_bin = sibling("robot-agent")
        .filter(|b| b.is_file())
        .ok_or_else(|| {
            CliError::Failed(
                "robot-agent not found next to world-server; build the workspace".into(),
            )
        })?;
    let floor_bin = std::env::current_exe()
        .map_err(|e| CliError::Failed(format!("cannot find world-server itself: {e}")))?;
    let tmp = std::env::temp_dir();
    let mut spec = if quick {
        BenchSpec::quick(agent_bin, floor_bin, tmp)
    } else {
        BenchSpec::full(agent_bin, floor_bin, tmp)
    };
    if let Some(ns) = ns {
        spec.agents = ns;
    }
    spec.veth = !no_veth;
    realtime_spec(&mut spec, realtime)?;
    run_dir::sweep_stale();
    let report = run_bench(&spec, true).map_err(CliError::Failed)?;
    print!("{}", table(&report));
    if let Some(p) = json {
        std::fs::write(p, serde_json::to_string_pretty(&report).unwrap_or_default())
            .map_err(|e| CliError::Failed(format!("cannot write {}: {e}", p.display())))?;
    }
    Ok(0)
}

/// The realtime row as `bench`'s flags ask; bad values exit 2 before anything runs.
fn realtime_spec(
    spec: &mut rendezvous_lab::perf::BenchSpec,
    a: &args::BenchRealtimeArgs,
) -> Result<(), CliError> {
    let req = shared_types::sched::RtRequest {
        priority: a.rt_priority,
        mlockall: false,
    };
    req.check("--rt-priority").map_err(CliError::BadInput)?;
    if let Some(n) = a.realtime_agents {
        if !(1..=MAX_PROCESS_AGENTS).contains(&n) {
            return Err(CliError::BadInput(format!(
                "--realtime-agents {n} is not within 1 to {MAX_PROCESS_AGENTS}"
            )));
        }
        spec.realtime_agents = n;
    }
    spec.realtime_rt_priority = a.rt_priority;
    spec.realtime_record = a.realtime_record;
    Ok(())
}

/// `world-server clean`: removes what crashed runs left in `/dev/shm` and the runs folder,
/// the floors of a killed bench, and the network namespaces of a killed bench or test.
pub fn clean() -> Result<u8, CliError> {
    let runs = run_dir::sweep_stale();
    if !runs.runs.is_empty() {
        println!(
            "removed {} stale run(s) ({} shared-memory files): {}",
            runs.runs.len(),
            runs.shm_files,
            runs.runs.join(", ")
        );
    }
    let floors = rendezvous_lab::perf::floor::sweep_stale();
    let namespaces = rendezvous_lab::netns::sweep_stale();
    report_swept("bench floor(s) in /dev/shm", &floors);
    report_swept("network namespace(s)", &namespaces);
    let nothing = [&floors, &namespaces]
        .iter()
        .all(|s| s.removed.is_empty() && s.kept.is_empty());
    if runs.runs.is_empty() && nothing {
        println!(
            "nothing to clean (looked in {}, /dev/shm and `ip netns list`)",
            services::runs_dir().display()
        );
    }
    Ok(0)
}

/// What one sweep removed, and a warning for what it could not (not root, not ours).
fn report_swept(what: &str, swept: &rendezvous_lab::Leftovers) {
    if !swept.removed.is_empty() {
        println!(
            "removed {} {what}: {}",
            swept.removed.len(),
            swept.removed.join(", ")
        );
    }
    if !swept.kept.is_empty() {
        eprintln!(
            "warning: could not remove {} stale {what}: {} (run `world-server clean` as root)",
            swept.kept.len(),
            swept.kept.join(", ")
        );
    }
}

/// `world-server check`: validate and describe a scenario.
pub fn check(path: &Path) -> Result<u8, CliError> {
    let s = Scenario::load(path, &Overrides::default())?;
    let limit = ProcessLimit::here();
    let n = s.robot_count();
    if limit.allows(n) {
        println!("{}: ok", printable(&path.display().to_string()));
    } else {
        println!(
            "{}: ok for --agents in-process only",
            printable(&path.display().to_string())
        );
    }
    println!("  name          {}", s.name);
    if let Some(d) = &s.description {
        println!(
            "  description   {}",
            printable(d.lines().next().unwrap_or(""))
        );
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
    println!("  processes     {}", limit.describe(n));
    print_losses(&s);
    Ok(0)
}

/// The long-run loss rate and mean burst length of every distinct loss model in the scenario,
/// so the values given can be checked against the rate and bursts meant.
fn print_losses(s: &Scenario) {
    let mut seen = Vec::new();
    for (i, f) in s.faults.iter().enumerate() {
        for (what, chain) in [("command", f.command_loss()), ("sensing", f.sensing_loss())] {
            let Some(c) = chain else { continue };
            if seen.contains(&(what, c)) {
                continue;
            }
            seen.push((what, c));
            let burst = c
                .mean_burst()
                .map_or("-".to_string(), |b| format!("{b:.3}"));
            println!(
                "  {what:<7} loss  rate {:.4}, mean burst {burst} ticks (robot {i}{})",
                c.loss_rate(),
                if s.faults.len() > 1 {
                    " and any alike"
                } else {
                    ""
                }
            );
        }
    }
}

/// How many agent processes one run may start here: the server's cap and what its
/// open-file limit allows (about 17 descriptors per agent).
struct ProcessLimit {
    fd_limit: usize,
}

impl ProcessLimit {
    fn here() -> Self {
        Self {
            fd_limit: rendezvous_engine::transport::process_agent_limit(),
        }
    }

    fn allows(&self, robots: usize) -> bool {
        robots <= MAX_PROCESS_AGENTS && robots <= self.fd_limit
    }

    /// The `check` line: the limits, and whether `robots` agents fit them.
    fn describe(&self, robots: usize) -> String {
        let limits = format!(
            "at most {MAX_PROCESS_AGENTS} agent processes per run; this machine's open-file \
             limit allows {}",
            self.fd_limit
        );
        if self.allows(robots) {
            format!("ok for --agents process ({robots} agents; {limits})")
        } else {
            format!(
                "{robots} robots exceed the process-mode limits ({limits}): \
                 ok for --agents in-process only"
            )
        }
    }
}

#[cfg(test)]
mod variant_tests {
    use super::*;

    #[test]
    fn the_family_benchmark_compares_robust_modified_and_orca_by_default() {
        let labels = |v: Vec<rendezvous_lab::benchmark::Variant>| {
            v.iter().map(|v| v.label()).collect::<Vec<_>>()
        };
        let families = parse_variants(&[], FAMILY_VARIANTS).unwrap();
        assert_eq!(
            labels(families),
            ["robust-nsb", "modified-nsb:paper", "orca"]
        );
        let maps = parse_variants(&[], MAP_VARIANTS).unwrap();
        assert_eq!(labels(maps)[0], "nsb");
        let given = parse_variants(&["orca".to_string()], FAMILY_VARIANTS).unwrap();
        assert_eq!(labels(given), ["orca"]);
    }
}
