//! A controller of one's own, run as a rendezvous agent process.
//!
//! `world-server run` starts one process per robot with `--run ID --id K` appended to its
//! `--agent-cmd`; this program joins that run over iceoryx2 with
//! `robot_agent::runtime::run_agent_with` and answers every sensing with its own law: go to
//! the goal at a gain, and slow down near any sensed robot or obstacle. It sees only its own
//! robot's sensing, like every controller.
//!
//! ```sh
//! cargo build --release --manifest-path examples/custom-controller/Cargo.toml
//! target/release/world-server run scenarios/fig5-nsb-swarm.toml --no-record \
//!     --agent-cmd examples/custom-controller/target/release/custom-controller
//! ```

use robot_agent::runtime::{AgentExit, run_agent_with};
use shared_types::services::RunId;
use shared_types::{AgentConfig, Command, Mode, Point2, Sensing};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Go-to-goal, `v = k (c - x)`, scaled down by `min(1, clearance / d)` so that a robot that
/// comes closer than its safe distance `d` to anything it senses slows in proportion.
fn cautious(config: &AgentConfig, s: &Sensing) -> Command {
    let k = config.params.k_gtg;
    let (x, c) = (s.position, config.goal);
    let mut clearance = f64::INFINITY;
    if let Some(o) = s.obstacle() {
        clearance = clearance.min(o.distance);
    }
    for p in s.neighbours() {
        clearance = clearance.min(((p.x - x.x).powi(2) + (p.y - x.y).powi(2)).sqrt());
    }
    let d = config.params.safe_distance;
    let scale = (clearance / d).clamp(0.0, 1.0);
    let v = Point2::new(k * (c.x - x.x) * scale, k * (c.y - x.y) * scale);
    Command::new(config.robot_id, s.tick, v, Mode::GoToGoal)
}

fn main() -> ExitCode {
    // The two arguments the server appends: `--run ID --id K`.
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let (Some(run), Some(id)) = (value("--run"), value("--id")) else {
        eprintln!("usage: custom-controller --run ID --id K (world-server run passes them)");
        return ExitCode::from(2);
    };
    let (Ok(run), Ok(id)) = (RunId::parse(&run), id.parse::<u32>()) else {
        eprintln!("custom-controller: bad --run or --id");
        return ExitCode::from(2);
    };
    let stop = AtomicBool::new(false);
    let joined = run_agent_with(&run, id, Duration::from_secs(30), &stop, |config| {
        move |s: &Sensing| cautious(&config, s)
    });
    match joined {
        Ok(AgentExit::Stopped | AgentExit::Interrupted) => ExitCode::SUCCESS,
        Ok(AgentExit::ServerGone) => ExitCode::from(1),
        Err(e) => {
            eprintln!("custom-controller {id}: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
