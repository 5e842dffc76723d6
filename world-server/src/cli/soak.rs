//! `world-server soak`: its flags, and the exit code of its checks.

use super::CliError;
use rendezvous_lab::soak::{Burst, SoakError, SoakSpec, run_soak};
use std::path::PathBuf;

/// `world-server soak`'s flags; the defaults are the 20-minute soak of issue 25.
#[derive(clap::Args, Debug, Clone)]
pub struct SoakArgs {
    /// Simulated (and, realtime, wall-clock) seconds of the run.
    #[arg(long, default_value_t = 1200.0)]
    pub duration: f64,
    /// Agent processes (robots), over iceoryx2.
    #[arg(long, value_name = "N", default_value_t = 256)]
    pub agents: usize,
    /// Kill a random agent (seeded) every this many seconds; the run restarts it.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    pub kill_every: f64,
    /// Kill the recorder once, this many seconds into the run [default: 3/4 of --duration].
    #[arg(long, value_name = "S")]
    pub kill_recorder_at: Option<f64>,
    /// The burst of command drop: its probability...
    #[arg(long, value_name = "P", default_value_t = 0.5)]
    pub burst_drop: f64,
    /// ... for this many seconds...
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    pub burst_for: f64,
    /// ... every this many seconds...
    #[arg(long, value_name = "S", default_value_t = 60.0)]
    pub burst_every: f64,
    /// ... the first starting this many seconds into the run.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    pub burst_from: f64,
    /// The server's tick loop in SCHED_FIFO at this priority (1-99); where the system
    /// refuses it the soak runs at normal priority and says so. 0: do not ask.
    #[arg(long, value_name = "1-99", default_value_t = 10)]
    pub rt_priority: u8,
    /// Seed of the scenario and of which agent is killed when.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seconds between two samples of memory, open files and shared memory [default: 1,
    /// or 1% of --duration when that is less].
    #[arg(long, value_name = "S")]
    pub sample_every: Option<f64>,
    /// Folder for the scenario, the server's log and end table, the summary, the recording
    /// and its salvage, `samples.csv`, `soak.json` and `soak.txt` (files of an earlier soak
    /// there are replaced).
    #[arg(long, value_name = "DIR", default_value = "soak")]
    pub out: PathBuf,
    /// No progress lines on stderr.
    #[arg(long)]
    pub quiet: bool,
}

impl From<SoakError> for CliError {
    fn from(e: SoakError) -> Self {
        match e {
            SoakError::BadInput(s) => CliError::BadInput(s),
            SoakError::Failed(s) => CliError::Failed(s),
        }
    }
}

/// The soak's plan from the flags.
pub fn spec(a: &SoakArgs) -> Result<SoakSpec, CliError> {
    // The soak's server is this program; the recorder beside it salvages.
    let me = std::env::current_exe()
        .map_err(|e| CliError::Failed(format!("cannot find world-server itself: {e}")))?;
    let recorder = super::sibling("recorder")
        .filter(|b| b.is_file())
        .ok_or_else(|| {
            CliError::Failed("recorder not found next to world-server; build the workspace".into())
        })?;
    let mut s = SoakSpec::full(a.out.clone(), me, recorder);
    s.duration_s = a.duration;
    s.agents = a.agents;
    s.kill_every_s = a.kill_every;
    s.kill_recorder_at_s = a.kill_recorder_at.unwrap_or(0.75 * a.duration);
    s.burst = Burst {
        from_s: a.burst_from,
        for_s: a.burst_for,
        every_s: a.burst_every,
        drop: a.burst_drop,
    };
    s.rt_priority = (a.rt_priority > 0).then_some(a.rt_priority);
    s.seed = a.seed;
    s.sample_every_s = a.sample_every.unwrap_or((0.01 * a.duration).min(1.0));
    Ok(s)
}

/// Runs the soak, prints its table; exit 1 naming the checks that failed.
pub fn soak(a: &SoakArgs) -> Result<u8, CliError> {
    let spec = spec(a)?;
    if a.rt_priority > 99 {
        return Err(CliError::BadInput(format!(
            "--rt-priority {} is out of range: SCHED_FIFO priorities are 1 to 99",
            a.rt_priority
        )));
    }
    let r = run_soak(&spec, !a.quiet)?;
    print!("{}", r.table);
    println!(
        "wrote soak.json, soak.txt, samples.csv, summary.json and the server's log into {}",
        spec.out.display()
    );
    if r.passed() {
        Ok(0)
    } else {
        eprintln!("error: soak checks failed: {}", r.failed().join("; "));
        Ok(1)
    }
}
