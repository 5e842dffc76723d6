//! Dispatch from an agent's configuration to its control law, and the agent's own state.

use crate::cbf::cbf;
use crate::follow_wall::FollowWall;
use crate::orca::orca;
use crate::vector::{saturate, to_point};
use crate::{go_to_goal::go_to_goal, modified_nsb::modified_nsb, nsb::nsb, robust_nsb::robust_nsb};
use shared_types::{AgentConfig, Command, ControllerKind, Mode, Point2, Sensing};

pub use crate::perception::Perception;

/// The only memory a controller keeps between ticks.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControllerState {
    /// Set while `modified-nsb` follows a wall.
    pub follow: Option<FollowWall>,
    /// The velocity commanded last tick (`orca` needs its own velocity for reciprocity).
    pub velocity: Point2,
}

/// A controller's output for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Commanded velocity: always finite and within `max_speed`.
    pub velocity: Point2,
    pub mode: Mode,
}

/// One control step: a pure function of the agent's configuration, its state and its
/// sensing. Returns the decision and the state for the next tick.
pub fn decide(
    config: &AgentConfig,
    state: &ControllerState,
    sensing: &Sensing,
) -> (Decision, ControllerState) {
    let params = &config.params;
    let p = Perception::new(config, sensing);
    let (v, mode, next) = match params.kind {
        ControllerKind::GoToGoal => {
            let (v, m) = go_to_goal(params, &p);
            (v, m, ControllerState::default())
        }
        ControllerKind::Nsb => {
            let (v, m) = nsb(params, &p);
            (v, m, ControllerState::default())
        }
        ControllerKind::ModifiedNsb => {
            let (v, m, follow) = modified_nsb(params, &p, state.follow);
            (v, m, ControllerState { follow, ..*state })
        }
        ControllerKind::RobustNsb => {
            let (v, m, follow) = robust_nsb(params, &p, state.follow);
            (v, m, ControllerState { follow, ..*state })
        }
        ControllerKind::Orca => {
            let (v, m) = orca(params, sensing, config.goal, state.velocity);
            (v, m, ControllerState::default())
        }
        ControllerKind::Cbf => {
            let (v, m) = cbf(params, &p);
            (v, m, ControllerState::default())
        }
    };
    let decision = Decision {
        velocity: to_point(saturate(v, params.max_speed)),
        mode,
    };
    let next = ControllerState {
        velocity: decision.velocity,
        ..next
    };
    (decision, next)
}

/// An agent: its configuration and state, answering one sensing with one command.
#[derive(Debug, Clone)]
pub struct Agent {
    pub config: AgentConfig,
    pub state: ControllerState,
}

impl Agent {
    pub fn new(config: AgentConfig) -> Self {
        Self {
            config,
            state: ControllerState::default(),
        }
    }

    pub fn step(&mut self, sensing: &Sensing) -> Command {
        let (d, next) = decide(&self.config, &self.state, sensing);
        self.state = next;
        Command::new(self.config.robot_id, sensing.tick, d.velocity, d.mode)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use shared_types::{Circulation, ControllerParams, MAX_NEIGHBOURS, SensedObstacle};

    fn config(kind: ControllerKind, circulation: Circulation) -> AgentConfig {
        AgentConfig {
            robot_id: 0,
            _reserved: 0,
            goal: Point2::new(40.0, 20.0),
            params: ControllerParams {
                kind,
                circulation,
                ..ControllerParams::default()
            },
        }
    }

    fn sensing_at(x: Point2) -> Sensing {
        Sensing {
            position: x,
            ..Sensing::default()
        }
    }

    /// On the top face's offset line of Fig. 4's obstacle, level with the goal (Eq. 34).
    fn at_the_pcc() -> Sensing {
        let mut s = sensing_at(Point2::new(40.0, 61.9));
        s.has_obstacle = 1;
        s.obstacle = SensedObstacle {
            point: Point2::new(40.0, 60.0),
            normal: Point2::new(0.0, 1.0),
            distance: 1.9,
        };
        s
    }

    /// What a fresh `kind` controller (the paper's circulation) decides on `s`.
    fn first_decision(kind: ControllerKind, s: &Sensing) -> (Decision, ControllerState) {
        let cfg = config(kind, Circulation::Paper);
        decide(&cfg, &ControllerState::default(), s)
    }

    #[test]
    fn nsb_at_the_pcc_is_stuck() {
        // On the top face's offset line, level with the goal: u_GTG is parallel to the
        // normal, so N(p_ob) u_GTG = 0 and only the (zero at d) avoidance term remains.
        let (d, _) = first_decision(ControllerKind::Nsb, &at_the_pcc());
        assert_eq!(d.mode, Mode::AvoidObstacle);
        assert!(d.velocity.x.abs() < 1e-12);
        assert!(d.velocity.y > 0.0, "pushed back out, never along the wall");
    }

    #[test]
    fn modified_nsb_at_the_pcc_follows_the_wall() {
        let (d, next) = first_decision(ControllerKind::ModifiedNsb, &at_the_pcc());
        assert_eq!(d.mode, Mode::FollowWall);
        assert!(
            d.velocity.x > 1.0,
            "tie at the PCC turns clockwise (+x on a top face)"
        );
        assert!(next.follow.is_some());
    }

    #[test]
    fn go_to_goal_saturates() {
        let (d, _) = first_decision(
            ControllerKind::GoToGoal,
            &sensing_at(Point2::new(50.0, 80.0)),
        );
        assert!((d.velocity.norm() - 3.0).abs() < 1e-12);
        assert_eq!(d.mode, Mode::GoToGoal);
    }

    fn arb_point() -> impl Strategy<Value = Point2> {
        (-1e3..1e3f64, -1e3..1e3f64).prop_map(|(x, y)| Point2::new(x, y))
    }

    fn arb_kind() -> impl Strategy<Value = ControllerKind> {
        prop::sample::select(ControllerKind::ALL.to_vec())
    }

    fn arb_circulation() -> impl Strategy<Value = Circulation> {
        prop::sample::select(Circulation::ALL.to_vec())
    }

    proptest! {
        /// Whatever it senses, a controller's output is finite and within max_speed.
        #[test]
        fn output_is_finite_and_saturated(
            kind in arb_kind(),
            circulation in arb_circulation(),
            x in arb_point(),
            goal in arb_point(),
            obstacle in prop::option::of((arb_point(), -PI..PI, -3.0..4.0f64)),
            neighbours in prop::collection::vec(arb_point(), 0..MAX_NEIGHBOURS),
            following in any::<bool>(),
            max_speed in 0.1..10.0f64,
        ) {
            let mut cfg = config(kind, circulation);
            cfg.goal = goal;
            cfg.params.max_speed = max_speed;
            let mut s = sensing_at(x);
            if let Some((p, a, dist)) = obstacle {
                s.has_obstacle = 1;
                s.obstacle = SensedObstacle { point: p, normal: Point2::new(a.cos(), a.sin()), distance: dist };
            }
            for (i, n) in neighbours.iter().enumerate() {
                s.neighbours[i] = *n;
            }
            s.neighbour_count = neighbours.len() as u32;
            let state = ControllerState {
                follow: following.then_some(FollowWall { turn: crate::Turn::CounterClockwise, chi: 1.0 }),
                ..ControllerState::default()
            };
            let (d, _) = decide(&cfg, &state, &s);
            prop_assert!(d.velocity.is_finite());
            prop_assert!(d.velocity.norm() <= max_speed * (1.0 + 1e-12));
        }
    }

    use std::f64::consts::PI;
}
