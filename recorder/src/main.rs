//! `recorder`: records a running world server into MCAP, salvages killed recordings, plots
//! runs. Argument parsing only; the work is in the library.

use clap::{Parser, Subcommand};
use recorder::live::{LiveError, record_run};
use recorder::{RecordOptions, plot, salvage};
use shared_types::services::RunId;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Records a rendezvous run into an MCAP file that Foxglove and Lichtblick open.
///
/// `world-server run` starts a recorder by itself (`--record FILE`, default
/// runs/<scenario>.mcap). Run it by hand to attach to a running server:
/// `recorder --run ID --out FILE`. SIGINT or SIGTERM finishes the file properly.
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
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Rebuild a complete, indexed file from a recording that was killed.
    Salvage { input: PathBuf, output: PathBuf },
    /// Draw a recorded run top-down (SVG; PNG when the name ends in .png).
    Plot {
        input: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
}

fn main() -> ExitCode {
    let args = Args::parse();
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let fail = |code: u8, msg: String| {
        eprintln!("recorder: {msg}");
        ExitCode::from(code)
    };
    match args.command {
        Some(Cmd::Salvage { input, output }) => match salvage::salvage(&input, &output) {
            Ok(s) => {
                println!(
                    "{}: {} messages{}",
                    output.display(),
                    s.messages,
                    if s.complete {
                        ""
                    } else {
                        " (the input ended in a broken chunk, which was dropped)"
                    }
                );
                ExitCode::SUCCESS
            }
            Err(e) => fail(1, format!("cannot salvage {}: {e}", input.display())),
        },
        Some(Cmd::Plot { input, output }) => match plot::plot(&input, &output) {
            Ok(t) => {
                println!(
                    "{}: {} robots, {} reached",
                    output.display(),
                    t.paths.len(),
                    t.reached.iter().filter(|r| **r).count()
                );
                ExitCode::SUCCESS
            }
            Err(e) => fail(1, format!("cannot plot {}: {e}", input.display())),
        },
        None => {
            let (Some(run), Some(out)) = (args.run, args.out) else {
                return fail(
                    2,
                    "give --run ID and --out FILE, or a subcommand (see --help)".into(),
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
                Err(e @ LiveError::NoSuchRun(_)) => fail(2, e.to_string()),
                Err(e) => fail(1, e.to_string()),
            }
        }
    }
}
