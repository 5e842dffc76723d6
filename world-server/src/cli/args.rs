//! The command line as typed: clap's raw view of every subcommand. `run`'s flags are
//! resolved into a [`rendezvous_engine::run::RunPlan`] by [`super::plan`]; scenario overrides (and the
//! fault flags, declared once in `scenario/fault_fields.rs`) are flattened in from
//! [`Overrides`].

use super::sweep::SweepCommand;
use clap::{Parser, Subcommand};
use rendezvous_engine::run::{AgentsMode, Timing};
use rendezvous_engine::scenario::Overrides;
use rendezvous_engine::sim::settling::StopWhen;
use rendezvous_engine::transport::{Transport, table};
use rendezvous_lab::maps::families::Family;
use std::path::PathBuf;

/// Simulates a swarm of robots agreeing on a rendezvous point while avoiding obstacles and
/// each other, with the control strategies of the modified-NSB paper.
#[derive(Parser, Debug)]
#[command(name = "world-server", version, propagate_version = true)]
pub struct Args {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a scenario and report how the robots did.
    ///
    /// Exit codes: 0 the run finished (whatever the robots did), 2 bad input, 1 the run could
    /// not be carried out, 130/143 stopped by SIGINT/SIGTERM (summary still written).
    Run(RunArgs),
    /// Write seeded random benchmark maps (scenario files with explicit robot positions).
    Maps {
        /// Map family: open (the original maps), narrow (a wall with one gap), slalom (a row
        /// of obstacles), clutter (8-12 obstacles), crowd (30+ robots from several sides),
        /// crowd-64 and crowd-128 (crowds of that size in scaled worlds).
        #[arg(long, value_enum, default_value = "open")]
        family: Family,
        /// How many maps.
        #[arg(long, default_value_t = 50)]
        count: u64,
        /// Seed of the map set: the same seed writes the same files, byte for byte.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// With --family crowd: robots per map (2 to 10000) instead of the drawn 30-36; the
        /// map is scaled by sqrt(N / 33) (at least 1) and so is its duration.
        #[arg(long)]
        robots: Option<usize>,
        /// Folder to write `map-NNN.toml` into: new or empty, unless --force.
        #[arg(long)]
        out: PathBuf,
        /// Replace the map files and benchmark results of an earlier set in --out.
        #[arg(long)]
        force: bool,
    },
    /// Compare controllers: run every map of a folder with every controller variant
    /// (in-process) and report how often each brings every robot in without contact, and how
    /// the others fail (`benchmark` is its old name, still accepted).
    ///
    /// With `--families`, runs seeded maps of those families instead (generated in memory,
    /// the same as `maps --family`): one table per family and one overall.
    #[command(visible_alias = "benchmark")]
    Compare(CompareArgs),
    /// Run one scenario over every combination of controllers, seeds, faults (delays, drop
    /// rates, noise levels, ...) and sensing ranges (in-process, lockstep), write `runs.csv`
    /// and plots. A flag left out keeps the scenario's value. `--shard I/N` runs one slice
    /// of the points; `sweep merge DIR...` merges the slices.
    Sweep(SweepCommand),
    /// Studies over map families, controllers and faults (in-process, resumable folders).
    #[command(subcommand)]
    Study(rendezvous_lab::study::StudyCommand),
    /// Measure the performance goals against baselines measured in the same run, and print a
    /// table (ratios, not absolute times, are what survives a noisy machine).
    Bench {
        /// Write the report as JSON too.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Tiny sizes (a smoke test of every measurement).
        #[arg(long)]
        quick: bool,
        /// Agent counts of the lockstep and start-up rows [default: 16,64,256,1024, capped
        /// at what the open-file limit allows; with --quick 1,4].
        #[arg(long, value_delimiter = ',')]
        ns: Option<Vec<usize>>,
        /// Skip the Zenoh column across a veth pair (server and agents in two network
        /// namespaces; it needs root and `ip`, else it is skipped with a note).
        #[arg(long)]
        no_veth: bool,
        /// How the realtime row runs (agents, real-time scheduling, recording).
        #[command(flatten)]
        realtime: BenchRealtimeArgs,
    },
    /// A long realtime run under repeated faults, checked for leaks and losses: agent
    /// processes killed and restarted, the recorder killed once, bursts of command drop;
    /// the server's and recorder's memory and open files and the run's shared memory
    /// sampled from /proc and /dev/shm. Prints a table; exit 1 when a check fails.
    ///
    /// The defaults are the 20-minute soak (256 agents); `--duration 60 --agents 32` is
    /// the short one CI runs.
    Soak(super::soak::SoakArgs),
    /// The agent of the bench's bare iceoryx2 floor (started by `bench`, not by hand).
    #[command(hide = true)]
    FloorAgent {
        #[arg(long)]
        floor: String,
        #[arg(long)]
        agents: usize,
        #[arg(long)]
        index: usize,
    },
    /// Remove what crashed runs left behind: their shared memory and run folders, a killed
    /// `bench`'s floor (`/dev/shm/rdvfl*`), the network namespaces (`rdvn-*`) of a killed
    /// bench or test (removing those needs root). What a live process holds is left alone.
    Clean,
    /// Validate a scenario and print what it contains, without running it.
    Check {
        /// Scenario file (TOML, format v1).
        scenario: PathBuf,
    },
}

/// `world-server compare`'s flags: a folder of maps, or `--families` generated in memory.
#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// Folder of scenario files (see `maps`); not with `--families`.
    #[arg(required_unless_present = "families", conflicts_with = "families")]
    pub dir: Option<PathBuf>,
    /// Map families, comma-separated: open, narrow, slalom, clutter, crowd, crowd-64,
    /// crowd-128.
    #[arg(long, value_delimiter = ',', value_enum)]
    pub families: Vec<Family>,
    /// With `--families`: maps per family [default: 50].
    #[arg(long, requires = "families")]
    pub count: Option<u64>,
    /// With `--families`: seed of the map sets [default: 1].
    #[arg(long, requires = "families")]
    pub seed: Option<u64>,
    /// Variants as `kind` or `kind:circulation`, comma-separated [default for a folder:
    /// nsb,modified-nsb:paper,modified-nsb:clockwise,robust-nsb; with --families:
    /// robust-nsb,modified-nsb,orca].
    #[arg(long, value_delimiter = ',')]
    pub variants: Vec<String>,
    /// Simulated seconds per run [default: each map's duration].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Runs at once [default: the number of cores].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Folder for benchmark.csv, .json, .md and .svg [default: DIR/benchmark]; with
    /// `--families`, for families.csv, .json, .md and .svg [default: benchmark-families].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `world-server run`'s flags, as parsed.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scenario file (TOML, format v1).
    pub scenario: PathBuf,
    #[command(flatten)]
    pub overrides: Overrides,
    /// Run the tick loop in SCHED_FIFO at this priority (1-99), with reset-on-fork so agents
    /// and the recorder stay at normal priority. A refusal by the OS is a warning.
    #[arg(long)]
    pub rt_priority: Option<u8>,
    /// Lock the server's memory (mlockall), so the tick loop never waits for a page fault.
    #[arg(long)]
    pub mlockall: bool,
    /// Where agents run: one robot-agent process per robot, or inside the server; with
    /// `--transport zenoh` also `external` (started elsewhere with `robot-agent --connect`)
    /// [default: the transport's first: process for iceoryx2 and zenoh].
    #[arg(long, value_enum)]
    pub agents: Option<AgentsMode>,
    /// What carries the agents' messages [default: iceoryx2; with --agents in-process,
    /// in-process].
    #[arg(long, value_parser = table::value_parser())]
    pub transport: Option<&'static dyn Transport>,
    /// Zenoh: the endpoint to listen on, tcp/HOST:PORT or tls/HOST:PORT [default: a free
    /// port on 127.0.0.1 for spawned agents; required with --agents external].
    #[arg(long, value_name = "tcp|tls/HOST:PORT")]
    pub listen: Option<String>,
    /// Zenoh: allow a plain tcp/ --listen without authentication on an address other than
    /// loopback: anyone who reaches the port can join as any robot, read every robot's
    /// sensing and send commands (docs/zenoh.md, "Threat model"). Not needed for tls/ or
    /// with --zenoh-users.
    #[arg(long)]
    pub insecure: bool,
    #[command(flatten)]
    pub zenoh: ZenohSecurityArgs,
    /// lockstep: every tick waits for every agent (deterministic); realtime: ticks follow the
    /// wall clock at 1/dt.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Timing,
    /// Record the run to this MCAP file [default: runs/<scenario>-<controller>-<k>.mcap, the
    /// first free k]. An existing file is refused unless --force.
    #[arg(long, conflicts_with = "no_record")]
    pub record: Option<PathBuf>,
    /// Replace the --record file if it exists.
    #[arg(long)]
    pub force: bool,
    /// Do not record the run.
    #[arg(long)]
    pub no_record: bool,
    /// Recording: snapshot rate of /tf, /robots/markers, /robots/state and /metrics, in
    /// simulated Hz (events are recorded every tick).
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    pub record_rate_hz: f64,
    /// Serve the run live over the Foxglove WebSocket protocol on ADDR [default:
    /// 127.0.0.1:8765; port 0: any free port]: in Foxglove or Lichtblick, Open connection ->
    /// Foxglove WebSocket. A viewer never slows the run: frames it cannot take are dropped.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = recorder::ws::DEFAULT_ADDR)]
    pub live: Option<std::net::SocketAddr>,
    /// After the run, keep the live view serving its final state (every snapshot topic's
    /// last message, also to viewers that connect late; not `/events`) until Ctrl-C, or for
    /// SECONDS at most. The summary and table come first; the exit code stays the run's. A
    /// run stopped early by Ctrl-C is held too, until the next Ctrl-C.
    #[arg(long, value_name = "SECONDS", num_args = 0..=1, default_missing_value = "inf", requires = "live", allow_negative_numbers = true)]
    pub live_hold: Option<f64>,
    /// Write the run summary as JSON to this file.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// No progress bar and no table (errors, and with `--live` the address it serves on,
    /// are still printed: that line is how a viewer finds a free port's run).
    #[arg(long)]
    pub quiet: bool,
    /// End the run early: once every robot is in (consensus), or once the swarm has been at
    /// rest inside the reach radius for the settle window (settled). Deterministic.
    #[arg(long, value_enum, default_value = "never")]
    pub stop_when: StopWhen,
    /// Threads the in-process work is spread over: sensing, in-process agents and the world
    /// step, in chunks of robots (the trajectory is the same with any count; runs of fewer
    /// than 1,024 robots stay on one thread) [default: every core]
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub process: ProcessArgs,
}

/// `run`'s flags that guard a Zenoh listener (docs/zenoh.md, "TLS and authentication").
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ZenohSecurityArgs {
    /// Zenoh TLS (--listen tls/...): the server's certificate chain, PEM. It must name the
    /// host agents connect to (a DNS name or IP address in its subjectAltName).
    #[arg(long, value_name = "FILE")]
    pub tls_cert: Option<PathBuf>,
    /// Zenoh TLS: the private key of --tls-cert, PEM.
    #[arg(long, value_name = "FILE")]
    pub tls_key: Option<PathBuf>,
    /// Zenoh mutual TLS: the CA certificate, PEM, that agents' certificates must chain to;
    /// an agent without such a certificate is refused in the TLS handshake.
    #[arg(long, value_name = "FILE")]
    pub tls_client_ca: Option<PathBuf>,
    /// Zenoh user/password authentication: a file of user:password lines (Zenoh's
    /// dictionary file); an agent must give one of them (robot-agent --zenoh-user).
    #[arg(long, value_name = "FILE")]
    pub zenoh_users: Option<PathBuf>,
    /// Zenoh's own JSON5 configuration for the server's router, merged under the keys the
    /// server sets itself (mode, endpoints, scouting, and those of the flags above); a file
    /// that sets one of them otherwise is refused.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Zenoh, spawned agents: each gets --zenoh-config FILE (Zenoh JSON5 with what they
    /// need to join a tls/ or --zenoh-users server: the CA, their certificate and key,
    /// user and password).
    #[arg(long, value_name = "FILE")]
    pub agent_zenoh_config: Option<PathBuf>,
}

/// `run`'s flags for agent processes.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ProcessArgs {
    /// Process agents: the robot-agent executable [default: next to world-server].
    #[arg(long, conflicts_with = "agent_cmd")]
    pub agent_bin: Option<PathBuf>,
    /// Process agents: start this command per robot instead of robot-agent, e.g. "python3
    /// examples/python/go_to_goal.py" (split on whitespace, no shell quoting). Each agent gets
    /// `--run ID --id N --join-timeout S` appended and RENDEZVOUS_RUN_ID and
    /// RENDEZVOUS_ROBOT_ID in its environment; any program that speaks the agent contract works.
    #[arg(long, value_name = "CMD ARGS")]
    pub agent_cmd: Option<String>,
    /// Process agents, lockstep: how long a tick waits for commands before the missing ones
    /// count as missed (the robot holds still) and dead agents are looked for.
    #[arg(long, default_value_t = 1000)]
    pub tick_timeout_ms: u64,
    /// Process agents: how long all agents may take to start and join [default: 10 s + 50 ms
    /// per agent].
    #[arg(long)]
    pub join_timeout_s: Option<f64>,
    /// Process agents: start a new agent for a robot whose agent process died.
    #[arg(long)]
    pub restart_agents: bool,
    /// Process agents: the iceoryx2 run id [default: a fresh one]. Agents started by hand
    /// join with `robot-agent --run ID --id N`.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Process agents: robots whose agents the server does not start; it waits (up to the
    /// join timeout) for agents started by hand.
    #[arg(long, value_delimiter = ',')]
    pub spawn_skip: Vec<u32>,
    /// Process agents: run every agent in SCHED_FIFO at this priority (1-99).
    #[arg(long)]
    pub agent_rt_priority: Option<u8>,
}

/// `bench`'s realtime row: 100 Hz for 30 s (0.5 s with --quick).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct BenchRealtimeArgs {
    /// Agent processes of the realtime row [default: 256; with --quick 4].
    #[arg(long, value_name = "N")]
    pub realtime_agents: Option<usize>,
    /// The realtime row's tick loop in SCHED_FIFO at this priority (1-99; agents and the
    /// recorder stay at normal priority); a refusal is a warning and the row says so.
    #[arg(long, value_name = "1-99")]
    pub rt_priority: Option<u8>,
    /// Record the realtime row's run (as `run` does by default), into the temp folder.
    #[arg(long)]
    pub realtime_record: bool,
}
