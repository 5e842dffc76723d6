//! `robot-agent`: one robot's controller as its own process.

use clap::Parser;

/// Runs one robot's controller as a separate process, talking to a world server over
/// iceoryx2 shared memory.
///
/// The multi-process runtime is not built yet: use `world-server run --agents in-process`,
/// which runs the same controllers (this crate's library) inside the server.
#[derive(Parser, Debug)]
#[command(name = "robot-agent", version)]
struct Args {
    /// Run id printed by the world server.
    #[arg(long)]
    run: Option<String>,
    /// Robot id within that run.
    #[arg(long)]
    id: Option<u32>,
}

fn main() {
    let _args = Args::parse();
    eprintln!(
        "robot-agent: the multi-process runtime is not built yet; run `world-server run --agents in-process`"
    );
    std::process::exit(1);
}
