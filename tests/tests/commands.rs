//! The world refuses bad commands, counts them and holds the robot still; the others go on.

use rendezvous_engine::run::{RunPlan, Silent, run_with_link};
use rendezvous_engine::scenario::Overrides;
use rendezvous_engine::transport::{AgentLink, InProcess, LinkError};
use rendezvous_tests::load;
use shared_types::{Command, Point2, Sensing};

/// Wraps the in-process agents and corrupts robot 0's commands.
struct Corrupt {
    inner: InProcess,
    bad: Point2,
    skip_robot_1: bool,
}

impl AgentLink for Corrupt {
    fn exchange(
        &mut self,
        sensing: &[Sensing],
        commands: &mut [Option<Command>],
    ) -> Result<(), LinkError> {
        self.inner.exchange(sensing, commands)?;
        if let Some(c) = commands[0].as_mut() {
            c.velocity = self.bad;
        }
        if self.skip_robot_1 {
            commands[1] = None;
        }
        Ok(())
    }
}

#[test]
fn nan_and_infinite_commands_are_refused_and_counted() {
    let sc = load(
        "sec7-comparison",
        &Overrides {
            duration: Some(5.0),
            ..Overrides::default()
        },
    );
    let plan = RunPlan::in_process(sc);
    for bad in [Point2::new(f64::NAN, 0.0), Point2::new(0.0, f64::INFINITY)] {
        let mut link = Corrupt {
            inner: InProcess::new(&plan.scenario.agent_configs()),
            bad,
            skip_robot_1: true,
        };
        let s = run_with_link(&plan, &mut link, None, &mut Silent).unwrap();
        let r0 = &s.per_robot[0];
        assert_eq!(r0.refused_commands, 500);
        assert_eq!(r0.missed_commands, 500);
        assert_eq!(
            r0.final_position, r0.start,
            "a refused command holds the robot still"
        );
        assert_eq!(r0.mode_ticks["missed"], 500);
        let r1 = &s.per_robot[1];
        assert_eq!(
            (r1.missed_commands, r1.refused_commands),
            (500, 0),
            "no command is missed, not refused"
        );
        assert_eq!(r1.final_position, r1.start);
        assert!(
            s.per_robot[2..]
                .iter()
                .all(|r| r.missed_commands == 0 && r.path_length > 1.0)
        );
        assert_eq!(s.refused_commands, 500);
        assert_eq!(s.missed_commands, 1000);
    }
}
