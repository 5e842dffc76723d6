//! Proposition 1 of the paper: with conventional NSB, a single robot whose straight path to
//! the goal crosses two parallel edges of a rectangle ends at the point of complete conflict
//! (Eq. 34) and never reaches the goal; modified NSB from the same start reaches it.

use rendezvous_engine::scenario::{Overrides, Scenario};
use rendezvous_tests::run_in_process;
use std::path::Path;

struct Case {
    name: &'static str,
    center: [f64; 2],
    half: [f64; 2],
    angle: f64,
    /// Lateral offsets (along the face) of start and goal.
    start_offset: f64,
    goal_offset: f64,
}

const D: f64 = 2.0;

fn rot(a: f64, v: [f64; 2]) -> [f64; 2] {
    [
        a.cos() * v[0] - a.sin() * v[1],
        a.sin() * v[0] + a.cos() * v[1],
    ]
}

impl Case {
    /// Outward normal `n` of the face the robot meets (the rectangle's local +y face) and the
    /// face direction `t`.
    fn frame(&self) -> ([f64; 2], [f64; 2]) {
        (rot(self.angle, [0.0, 1.0]), rot(self.angle, [1.0, 0.0]))
    }

    fn at(&self, along_n: f64, along_t: f64) -> [f64; 2] {
        let (n, t) = self.frame();
        [
            self.center[0] + along_n * n[0] + along_t * t[0],
            self.center[1] + along_n * n[1] + along_t * t[1],
        ]
    }

    fn start(&self) -> [f64; 2] {
        self.at(30.0, self.start_offset)
    }

    fn goal(&self) -> [f64; 2] {
        self.at(-30.0, self.goal_offset)
    }

    /// Eq. 34 generalised to any face: the foot of the perpendicular from the goal onto the
    /// face's offset line at distance `d` (for a face `x = x_ob1`: `[x_ob1 - d, y_g]`).
    fn pcc(&self) -> [f64; 2] {
        self.at(self.half[1] + D, self.goal_offset)
    }

    fn scenario(&self, controller: &str) -> Scenario {
        let (s, g) = (self.start(), self.goal());
        let (lo, hi) = (
            [self.center[0] - self.half[0], self.center[1] - self.half[1]],
            [self.center[0] + self.half[0], self.center[1] + self.half[1]],
        );
        let text = format!(
            r#"
name = "prop1-{name}"
[world]
bounds = [[-100.0, -100.0], [200.0, 200.0]]
duration = 60.0
[robots]
radius = 0.5
safe_distance = {D:?}
sensing_range = 4.0
max_speed = 3.0
positions = [[{s0:?}, {s1:?}]]
[rendezvous]
point = [{g0:?}, {g1:?}]
reach_radius = 2.0
[controller]
kind = "{controller}"
[[obstacles]]
kind = "rectangle"
min = [{l0:?}, {l1:?}]
max = [{h0:?}, {h1:?}]
angle = {a:?}
"#,
            name = self.name,
            s0 = s[0],
            s1 = s[1],
            g0 = g[0],
            g1 = g[1],
            l0 = lo[0],
            l1 = lo[1],
            h0 = hi[0],
            h1 = hi[1],
            a = self.angle,
        );
        Scenario::parse(&text, Path::new("prop1.toml"), &Overrides::default())
            .unwrap_or_else(|e| panic!("{e}"))
    }
}

fn cases() -> Vec<Case> {
    vec![
        // The prototype's case: start [50 80], goal [40 20], square [30,40]-[50,60] -> [40, 62].
        Case {
            name: "top-face",
            center: [40.0, 50.0],
            half: [10.0, 10.0],
            angle: 0.0,
            start_offset: 10.0,
            goal_offset: 0.0,
        },
        // A face x = const (the paper's own notation): the local +y face turned to -x.
        Case {
            name: "side-face",
            center: [50.0, 40.0],
            half: [10.0, 10.0],
            angle: std::f64::consts::FRAC_PI_2,
            start_offset: 4.0,
            goal_offset: -3.0,
        },
        // A rotated, non-square rectangle.
        Case {
            name: "rotated",
            center: [50.0, 50.0],
            half: [12.0, 6.0],
            angle: 0.5,
            start_offset: 3.0,
            goal_offset: -2.0,
        },
        Case {
            name: "rotated-steep",
            center: [60.0, 40.0],
            half: [8.0, 5.0],
            angle: -2.2,
            start_offset: -2.0,
            goal_offset: 1.5,
        },
    ]
}

#[test]
fn nsb_ends_at_the_point_of_complete_conflict() {
    for case in cases() {
        let s = run_in_process(&case.scenario("nsb"));
        let r = &s.per_robot[0];
        let pcc = case.pcc();
        let miss = ((r.final_position[0] - pcc[0]).powi(2)
            + (r.final_position[1] - pcc[1]).powi(2))
        .sqrt();
        assert!(
            miss < 0.5,
            "{}: ended at {:?}, {miss:.3} from the PCC {pcc:?}",
            case.name,
            r.final_position
        );
        assert!(!r.reached, "{}: NSB must not reach the goal", case.name);
        assert!(r.distance_to_goal > 20.0, "{}", case.name);
        assert_eq!(s.collisions.robot_obstacle, 0, "{}", case.name);
    }
}

#[test]
fn the_reference_case_matches_the_prototype() {
    // The prototype's numbers, not this file's geometry helper: NSB from [50, 80] towards
    // [40, 20] over the reference rectangle stops at the PCC [40, 62] (Eq. 34), in the
    // product's run and in the shipped Fig. 4 scenario.
    let c = &cases()[0];
    assert_eq!(c.pcc(), [40.0, 62.0]);
    for s in [
        run_in_process(&c.scenario("nsb")),
        run_in_process(&rendezvous_tests::load(
            "fig4-nsb-single",
            &Default::default(),
        )),
    ] {
        let r = &s.per_robot[0];
        assert_eq!(r.start, [50.0, 80.0], "{}", s.scenario);
        assert_eq!(s.rendezvous, [40.0, 20.0], "{}", s.scenario);
        let f = r.final_position;
        assert!(
            (f[0] - 40.0).abs() < 0.05 && (f[1] - 62.0).abs() < 0.05,
            "{}: ended at {f:?}",
            s.scenario
        );
        assert!(
            r.settling.mean_speed_window < 1e-3,
            "{}: at rest",
            s.scenario
        );
    }
}

#[test]
fn modified_nsb_reaches_the_goal_from_the_same_start() {
    for case in cases() {
        let s = run_in_process(&case.scenario("modified-nsb"));
        let r = &s.per_robot[0];
        assert!(
            r.reached,
            "{}: modified NSB ended {:.2} from the goal at {:?}",
            case.name, r.distance_to_goal, r.final_position
        );
        assert!(
            r.mode_ticks["follow-wall"] > 0,
            "{}: it got there by following the wall",
            case.name
        );
        assert_eq!(s.collisions.robot_obstacle, 0, "{}", case.name);
    }
}
