//! `robot-agent`: one robot's controller as its own process.

use clap::Parser;
use robot_agent::runtime::{AgentExit, Brain};
use robot_agent::transports::{self, Joining};
use robot_agent::zenoh_config::ClientSecurity;
use shared_types::sched::{self, RtRequest};
use shared_types::services::RunId;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Runs one robot's controller as a separate process. It connects to a running world server
/// over iceoryx2 shared memory, receives its configuration (goal, controller, gains) and,
/// every tick, its own local sensing, and answers with a commanded velocity.
///
/// `world-server run` starts one agent per robot by itself. To start one by hand (under a
/// debugger, say), run the server with `--run-id ID --agents process` and a `--spawn-skip`
/// list naming that robot, then start `robot-agent --run ID --id N` while the server waits
/// for it to join. An agent exits 0 when the server stops it, 1 when the server goes away,
/// and 2 when there is no such run or robot. SIGINT or SIGTERM sent to the agent itself stop it
/// (exit 0); the server starts its agents in a process group of their own, so a Ctrl-C meant
/// for the server never reaches them.
#[derive(Parser, Debug)]
#[command(name = "robot-agent", version)]
struct Args {
    /// Run id of the world server to join (printed by `world-server run`, or set with its
    /// `--run-id`).
    #[arg(long)]
    run: String,
    /// Robot id within that run (0-based).
    #[arg(long)]
    id: u32,
    /// How long to wait for the configuration from the server, in seconds (the server passes
    /// its own join timeout, which grows with the number of agents).
    #[arg(long, default_value_t = 10.0)]
    join_timeout: f64,
    /// Run the agent in SCHED_FIFO at this priority (1-99); a refusal is a warning.
    #[arg(long)]
    rt_priority: Option<u8>,
    /// Join over Zenoh from any host: the server's endpoint, tcp/HOST:PORT or tls/HOST:PORT
    /// (its `world-server run --transport zenoh --listen`). Without it the agent joins over
    /// iceoryx2 on this host. Needs a build with the cargo feature `zenoh`.
    #[arg(long, value_name = "tcp|tls/HOST:PORT")]
    connect: Option<String>,
    /// Zenoh TLS: the CA certificate (PEM) that signed the server's certificate; the server's
    /// certificate must name the HOST of --connect.
    #[arg(long, value_name = "FILE")]
    tls_ca: Option<PathBuf>,
    /// Zenoh mutual TLS: this agent's certificate (PEM), signed by the CA the server trusts
    /// (its --tls-client-ca). Needs --tls-key.
    #[arg(long, value_name = "FILE")]
    tls_cert: Option<PathBuf>,
    /// Zenoh mutual TLS: the private key (PEM) of --tls-cert.
    #[arg(long, value_name = "FILE")]
    tls_key: Option<PathBuf>,
    /// Zenoh user/password authentication: the user name (the server's --zenoh-users lists
    /// it). The password comes from --zenoh-password-file, else the environment variable
    /// RENDEZVOUS_ZENOH_PASSWORD; never from the command line.
    #[arg(long, value_name = "NAME")]
    zenoh_user: Option<String>,
    /// The password of --zenoh-user: this file's first line.
    #[arg(long, value_name = "FILE")]
    zenoh_password_file: Option<PathBuf>,
    /// Zenoh's own JSON5 configuration, merged under the keys the agent sets itself (mode,
    /// endpoints, scouting, and those of the flags above); a file that sets one of them
    /// otherwise is refused (docs/zenoh.md).
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// The transport to join over, as the server's `--transport` names it [default: zenoh
    /// with --connect, else iceoryx2].
    #[arg(long, value_parser = transports::value_parser())]
    transport: Option<String>,
    /// Benchmarks only: answer every sensing at once with a zero command, no controller.
    #[arg(long, hide = true)]
    echo: bool,
}

/// The Zenoh flags, checked against `--connect` and each other, their files read: a bad
/// one is refused before the agent tries to join.
fn zenoh_security(args: &Args) -> Result<ClientSecurity, String> {
    if args.zenoh_password_file.is_some() && args.zenoh_user.is_none() {
        return Err("--zenoh-password-file needs --zenoh-user".into());
    }
    let password = match args.zenoh_user {
        Some(_) => ClientSecurity::password_from(args.zenoh_password_file.as_deref())?,
        None => None,
    };
    let security = ClientSecurity {
        tls_ca: args.tls_ca.clone(),
        tls_cert: args.tls_cert.clone(),
        tls_key: args.tls_key.clone(),
        user: args.zenoh_user.clone(),
        password,
        config: args.zenoh_config.clone(),
    };
    let zenoh_flag = [
        ("--tls-ca", args.tls_ca.is_some()),
        ("--tls-cert", args.tls_cert.is_some()),
        ("--tls-key", args.tls_key.is_some()),
        ("--zenoh-user", args.zenoh_user.is_some()),
        ("--zenoh-password-file", args.zenoh_password_file.is_some()),
        ("--zenoh-config", args.zenoh_config.is_some()),
    ]
    .into_iter()
    .find(|(_, on)| *on);
    match (&args.connect, zenoh_flag) {
        (Some(c), _) => security.check(c)?,
        (None, Some((flag, _))) => {
            return Err(format!("{flag} is a Zenoh flag: it needs --connect"));
        }
        (None, None) => {}
    }
    Ok(security)
}

fn main() -> ExitCode {
    let args = Args::parse();
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let run = match RunId::parse(&args.run) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("robot-agent: {e}");
            return ExitCode::from(2);
        }
    };
    let rt = RtRequest {
        priority: args.rt_priority,
        mlockall: false,
    };
    if let Err(e) = rt.check("--rt-priority") {
        eprintln!("robot-agent: {e}");
        return ExitCode::from(2);
    }
    for w in sched::apply(rt).warnings {
        eprintln!("robot-agent {}: warning: {w}", args.id);
    }
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, Arc::clone(&stop));
    }
    let timeout = Duration::from_secs_f64(args.join_timeout.clamp(0.0, 3600.0));
    let brain = if args.echo {
        Brain::Echo
    } else {
        Brain::Controller
    };
    let security = match zenoh_security(&args) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("robot-agent: {e}");
            return ExitCode::from(2);
        }
    };
    let exit = transports::pick(args.transport.as_deref(), args.connect.is_some()).and_then(|t| {
        t.join(&Joining {
            run: &run,
            id: args.id,
            connect: args.connect.as_deref(),
            join_timeout: timeout,
            stop,
            brain,
            zenoh: &security,
        })
    });
    match exit {
        Ok(AgentExit::Stopped) | Ok(AgentExit::Interrupted) => ExitCode::SUCCESS,
        Ok(AgentExit::ServerGone) => {
            eprintln!(
                "robot-agent {}: the world server of run {run} is gone; exiting",
                args.id
            );
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("robot-agent {}: {e}", args.id);
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
