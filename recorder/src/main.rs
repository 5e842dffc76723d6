//! `recorder`: writes a run into MCAP (not built yet).

use clap::Parser;

/// Records a run into an MCAP file for Foxglove. Not built yet: runs are not recorded.
#[derive(Parser, Debug)]
#[command(name = "recorder", version)]
struct Args {
    /// Run id of a running world server.
    #[arg(long)]
    run: Option<String>,
    /// Output file.
    #[arg(long)]
    out: Option<std::path::PathBuf>,
}

fn main() {
    let _args = Args::parse();
    eprintln!("recorder: recording is not built yet");
    std::process::exit(1);
}
