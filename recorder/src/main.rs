//! `recorder`: records a running world server into MCAP, salvages killed recordings, plots
//! runs, describes and checks files. Argument parsing and exit codes only; the work is in the
//! library. Exit codes: 0 done, 1 failed, 2 bad input (not MCAP, cut off, corrupt, not a
//! recording, a name that is taken, a format we do not write).

use clap::{Parser, Subcommand};
use recorder::live::{LiveError, record_run};
use recorder::{Existing, RecordOptions, describe, plot, salvage};
use shared_types::services::RunId;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Records a rendezvous run into an MCAP file that Foxglove and Lichtblick open.
///
/// `world-server run` starts a recorder by itself (`--record FILE`, default
/// runs/<scenario>-<controller>-<k>.mcap). Run it by hand to attach to a running server:
/// `recorder --run ID --out FILE`. The file is written as FILE.<pid>.part and renamed when
/// complete. SIGINT or SIGTERM finishes the file properly.
#[derive(Parser, Debug)]
#[command(name = "recorder", version, args_conflicts_with_subcommands = true)]
struct Args {
    #[command(subcommand)]
    command: Option<Cmd>,
    /// Run id of a running world server.
    #[arg(long)]
    run: Option<String>,
    /// Output file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Snapshot rate of /tf, /robots/markers, /robots/state and /metrics, in simulated Hz.
    #[arg(long, default_value_t = 20.0)]
    rate_hz: f64,
    /// Replace --out if it exists.
    #[arg(long)]
    force: bool,
    /// If --out is taken when the recording is complete, take the next free FILE-<k>.mcap.
    #[arg(long, conflicts_with = "force")]
    renumber: bool,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Rebuild a complete, indexed file from a recording that was killed or cut off,
    /// keeping its metadata and attachments.
    Salvage {
        input: PathBuf,
        output: PathBuf,
        /// Replace OUTPUT if it exists.
        #[arg(long)]
        force: bool,
    },
    /// Draw a recorded run top-down (OUTPUT ending in .svg, or .png without text).
    Plot {
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Describe a recording (topics, time range, chunks) and check that every chunk is
    /// indexed, as Lichtblick and Foxglove need; exit 2 if not.
    Info { input: PathBuf },
}

fn fail(code: u8, msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("recorder: {msg}");
    ExitCode::from(code)
}

fn main() -> ExitCode {
    let args = Args::parse();
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    match args.command {
        Some(Cmd::Salvage {
            input,
            output,
            force,
        }) => run_salvage(&input, &output, force),
        Some(Cmd::Plot { input, output }) => run_plot(&input, &output),
        Some(Cmd::Info { input }) => match describe::describe(&input) {
            Ok(d) => {
                print!("{}", d.text);
                if d.problems.is_empty() {
                    ExitCode::SUCCESS
                } else {
                    fail(2, format!("{}: {}", input.display(), d.problems.join("; ")))
                }
            }
            Err(e) => fail(2, e),
        },
        None => run_record(args),
    }
}

fn run_salvage(input: &std::path::Path, output: &std::path::Path, force: bool) -> ExitCode {
    let existing = if force {
        Existing::Replace
    } else {
        Existing::Refuse
    };
    match salvage::salvage(input, output, existing) {
        Ok(s) => {
            println!(
                "{}: {} messages, {} attachments, {} metadata records{}",
                s.output.display(),
                s.messages,
                s.attachments,
                s.metadata,
                match &s.ending {
                    recorder::read::Ending::Complete => String::new(),
                    recorder::read::Ending::Truncated { at } =>
                        format!(" (the input was cut off at byte {at}; the rest was lost)"),
                    recorder::read::Ending::Corrupt { at, what } =>
                        format!(" (the input is broken at byte {at}: {what}; the rest was dropped)"),
                }
            );
            ExitCode::SUCCESS
        }
        Err(e) if e.is_bad_input() => fail(2, format!("cannot salvage: {e}")),
        Err(e) => fail(1, format!("cannot salvage {}: {e}", input.display())),
    }
}

fn run_plot(input: &std::path::Path, output: &std::path::Path) -> ExitCode {
    match plot::plot(input, output) {
        Ok(t) => {
            println!(
                "{}: {} robots, {} reached",
                output.display(),
                t.paths.len(),
                t.reached.iter().filter(|r| **r).count()
            );
            match t.damage {
                None => ExitCode::SUCCESS,
                Some(e) => fail(
                    2,
                    format!("{e}; plotted what it holds (up to {:.2} s)", t.last_time),
                ),
            }
        }
        Err(
            e @ (plot::PlotError::Read(_)
            | plot::PlotError::Format(_)
            | plot::PlotError::NoFolder(_)),
        ) => fail(2, e),
        Err(e) => fail(1, format!("cannot plot {}: {e}", input.display())),
    }
}

fn run_record(args: Args) -> ExitCode {
    let (Some(run), Some(out)) = (args.run, args.out) else {
        return fail(
            2,
            "give --run ID and --out FILE, or a subcommand (see --help)",
        );
    };
    let run = match RunId::parse(&run) {
        Ok(r) => r,
        Err(e) => return fail(2, e),
    };
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0) {
        return fail(
            2,
            format!("--rate-hz must be a positive number, got {}", args.rate_hz),
        );
    }
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, Arc::clone(&stop));
    }
    let opts = RecordOptions {
        rate_hz: args.rate_hz,
        existing: match (args.force, args.renumber) {
            (true, _) => Existing::Replace,
            (_, true) => Existing::Renumber,
            _ => Existing::Refuse,
        },
        ..RecordOptions::default()
    };
    match record_run(&run, &out, opts, &stop) {
        Ok(r) => {
            if r.dropped > 0 {
                eprintln!(
                    "recorder: fell behind and dropped {} of {} frames",
                    r.dropped,
                    r.frames + r.dropped
                );
            }
            ExitCode::SUCCESS
        }
        Err(e @ LiveError::NoSuchRun(_)) => fail(2, e),
        Err(e) => fail(1, e),
    }
}
