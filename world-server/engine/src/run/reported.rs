//! What moved the robots, as the agents said it when they joined (`shared_types::hello`):
//! the summary's `reported_controllers` and `unreported_robots`, and the recording's
//! `rendezvous_agents` metadata. In-process runs report the library's own controllers.

use super::plan::RunPlan;
use serde::Serialize;
use shared_types::hello::{ControllerGroup, group, unreported};
use shared_types::services::RunId;
use shared_types::wire::AgentHello;

/// The version in-process agents report: this build's agent library, run in the server.
pub const IN_PROCESS_VERSION: &str =
    concat!("robot-agent ", env!("CARGO_PKG_VERSION"), " (in-process)");

/// The summary's block: the robots grouped by the controller their agent named, and the
/// robots whose agent named none.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Reported {
    /// One entry per distinct (controller, version), with its robots, in order of the first
    /// robot: a mixed run lists each.
    pub reported_controllers: Vec<ControllerGroup>,
    /// Robots whose agent said nothing (an agent that does not say hello, or none joined).
    pub unreported_robots: Vec<u32>,
}

impl Reported {
    pub fn from_hellos(hellos: &[Option<AgentHello>]) -> Self {
        Self {
            reported_controllers: group(hellos),
            unreported_robots: unreported(hellos),
        }
    }
}

/// In-process: every robot runs the configured controller of this build.
pub fn in_process_hellos(plan: &RunPlan) -> Vec<Option<AgentHello>> {
    plan.scenario
        .agent_configs()
        .iter()
        .map(|c| Some(AgentHello::new(c.params.kind.name(), IN_PROCESS_VERSION)))
        .collect()
}

/// Process agents: the hellos they left in the run's directory.
pub fn process_hellos(run: &RunId, robots: usize) -> Vec<Option<AgentHello>> {
    shared_types::hello::read_all(run, robots)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{Overrides, Scenario};

    #[test]
    fn in_process_runs_report_the_configured_controller_of_every_robot() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../scenarios/fig8-modified-concave.toml"
        );
        let sc = Scenario::load(std::path::Path::new(path), &Overrides::default()).unwrap();
        let plan = RunPlan::in_process(sc);
        let r = Reported::from_hellos(&in_process_hellos(&plan));
        assert_eq!(r.reported_controllers.len(), 1);
        let g = &r.reported_controllers[0];
        assert_eq!(g.controller, "modified-nsb");
        assert_eq!(g.version, IN_PROCESS_VERSION);
        assert_eq!(g.robots, vec![0, 1, 2, 3]);
        assert!(r.unreported_robots.is_empty());
    }
}
