//! Every refusal case of `docs/scenario-format.md`: the scenario is refused with the field
//! (and, where the parser can give them, the line and column) named; nothing panics.

use proptest::prelude::*;
use rendezvous_engine::scenario::{Overrides, Scenario, ScenarioError};
use std::path::Path;

const BASE: &str = r#"name = "base"

[world]
bounds = [[0.0, 0.0], [100.0, 100.0]]
dt = 0.01
duration = 10.0
seed = 1

[robots]
radius = 0.5
safe_distance = 2.0
sensing_range = 4.0
max_speed = 3.0
positions = [[6.0, 34.0], [12.0, 36.0]]

[rendezvous]
point = [90.0, 65.0]

[controller]
kind = "modified-nsb"
circulation = "paper"

[[obstacles]]
kind = "circle"
center = [40.0, 71.0]
radius = 4.0

[[obstacles]]
kind = "polygon"
points = [[58.0, 24.0], [62.0, 24.0], [62.0, 34.0], [72.0, 34.0], [72.0, 24.0], [76.0, 24.0], [76.0, 38.0], [58.0, 38.0]]
"#;

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::parse(text, Path::new("case.toml"), &Overrides::default())
}

/// Replaces `from` (which must occur) and expects a refusal naming `field` at `line`.
fn refused(from: &str, to: &str, field: &str, line: Option<usize>) -> ScenarioError {
    assert!(BASE.contains(from), "test bug: {from:?} not in BASE");
    let text = BASE.replacen(from, to, 1);
    let e = parse(&text).expect_err(&format!("accepted after replacing {from:?} with {to:?}"));
    assert_eq!(e.field, field, "{e}");
    if let Some(l) = line {
        assert_eq!(e.line, Some(l), "{e}");
        assert!(e.column.is_some(), "{e}");
        assert!(e.to_string().starts_with(&format!("case.toml:{l}:")), "{e}");
    }
    e
}

#[test]
fn the_base_scenario_is_valid() {
    let s = parse(BASE).unwrap();
    assert_eq!(s.positions.len(), 2);
    assert!(
        // Packing-based default (docs/reach-radius.md): (d/2)(sqrt(N/eta) + 1), eta = pi/(2 sqrt 3).
        (s.reach_radius - (2.0 / (std::f64::consts::PI / 12f64.sqrt())).sqrt() - 1.0).abs() < 1e-12,
        "default reach radius {}",
        s.reach_radius
    );
}

#[test]
fn unknown_keys_are_refused() {
    let e = refused(
        "safe_distance = 2.0",
        "safe_distanse = 2.0",
        "robots.safe_distanse",
        Some(11),
    );
    assert!(e.message.contains("unknown field"), "{e}");
    refused(
        "seed = 1",
        "seed = 1\ngravity = 9.8",
        "world.gravity",
        Some(8),
    );
    refused(
        "radius = 4.0",
        "radius = 4.0\ncolour = \"red\"",
        "obstacles[0].colour",
        Some(27),
    );
    refused(
        "name = \"base\"",
        "name = \"base\"\nauthor = \"x\"",
        "author",
        Some(2),
    );
}

#[test]
fn missing_required_keys_are_refused() {
    let e = refused("duration = 10.0\n", "", "world.duration", None);
    assert!(e.message.contains("missing field"), "{e}");
    assert!(e.line.is_some(), "points at the [world] table: {e}");
    refused("name = \"base\"\n", "", "name", None);
    refused("kind = \"modified-nsb\"\n", "", "controller.kind", None);
    refused("center = [40.0, 71.0]\n", "", "obstacles[0]", Some(23));
}

#[test]
fn wrong_types_are_refused() {
    refused("dt = 0.01", "dt = \"fast\"", "world.dt", Some(5));
    refused("seed = 1", "seed = -1", "world.seed", Some(7));
    refused(
        "positions = [[6.0, 34.0], [12.0, 36.0]]",
        "positions = [[6.0, 34.0], [12.0]]",
        "robots.positions[1]",
        Some(14),
    );
}

#[test]
fn out_of_range_numbers_are_refused() {
    refused("dt = 0.01", "dt = 0.0", "world.dt", Some(5));
    refused(
        "duration = 10.0",
        "duration = -1.0",
        "world.duration",
        Some(6),
    );
    refused("radius = 0.5", "radius = 0.0", "robots.radius", Some(10));
    refused(
        "safe_distance = 2.0",
        "safe_distance = -2.0",
        "robots.safe_distance",
        Some(11),
    );
    refused(
        "sensing_range = 4.0",
        "sensing_range = 1.5",
        "robots.sensing_range",
        Some(12),
    );
    refused(
        "max_speed = 3.0",
        "max_speed = 0.0",
        "robots.max_speed",
        Some(13),
    );
    refused(
        "radius = 4.0",
        "radius = -4.0",
        "obstacles[0].radius",
        Some(26),
    );
}

#[test]
fn non_finite_numbers_are_refused_anywhere() {
    refused("dt = 0.01", "dt = nan", "world.dt", Some(5));
    refused(
        "[12.0, 36.0]]",
        "[12.0, inf]]",
        "robots.positions[1][1]",
        Some(14),
    );
    refused(
        "point = [90.0, 65.0]",
        "point = [-inf, 65.0]",
        "rendezvous.point[0]",
        Some(17),
    );
    refused(
        "radius = 4.0",
        "radius = inf",
        "obstacles[0].radius",
        Some(26),
    );
    refused(
        "[76.0, 38.0]",
        "[76.0, nan]",
        "obstacles[1].points[6][1]",
        Some(30),
    );
    refused(
        "[100.0, 100.0]]",
        "[inf, 100.0]]",
        "world.bounds[1][0]",
        Some(4),
    );
}

#[test]
fn bounds_must_have_min_below_max() {
    refused(
        "bounds = [[0.0, 0.0], [100.0, 100.0]]",
        "bounds = [[0.0, 100.0], [100.0, 0.0]]",
        "world.bounds",
        Some(4),
    );
}

#[test]
fn robot_counts() {
    refused(
        "positions = [[6.0, 34.0], [12.0, 36.0]]",
        "positions = []",
        "robots.positions",
        Some(14),
    );
    refused(
        "positions = [[6.0, 34.0], [12.0, 36.0]]",
        "[robots.random]\ncount = 0\nregion = [[0.0, 0.0], [10.0, 10.0]]",
        "robots.random.count",
        Some(15),
    );
    refused(
        "positions = [[6.0, 34.0], [12.0, 36.0]]",
        "positions = [[6.0, 34.0], [12.0, 36.0]]\n[robots.random]\ncount = 3\nregion = [[0.0, 0.0], [10.0, 10.0]]",
        "robots.random",
        None,
    );
    let e = refused(
        "positions = [[6.0, 34.0], [12.0, 36.0]]",
        "[robots.random]\ncount = 100001\nregion = [[0.0, 0.0], [10.0, 10.0]]",
        "robots.random.count",
        Some(15),
    );
    assert!(
        e.message.contains("more robots than") || e.message.contains("more than a run allows"),
        "{e}"
    );
    refused(
        "positions = [[6.0, 34.0], [12.0, 36.0]]\n",
        "",
        "robots",
        None,
    );
}

#[test]
fn random_placement_that_cannot_fit_is_refused() {
    let e = refused(
        "positions = [[6.0, 34.0], [12.0, 36.0]]",
        "[robots.random]\ncount = 50\nregion = [[0.0, 0.0], [3.0, 3.0]]",
        "robots.random",
        None,
    );
    assert!(e.message.contains("could not place"), "{e}");
}

#[test]
fn positions_inside_obstacles_or_outside_bounds() {
    refused(
        "[12.0, 36.0]]",
        "[40.0, 72.0]]",
        "robots.positions[1]",
        Some(14),
    );
    refused(
        "[12.0, 36.0]]",
        "[60.0, 30.0]]",
        "robots.positions[1]",
        Some(14),
    );
    refused(
        "[12.0, 36.0]]",
        "[120.0, 36.0]]",
        "robots.positions[1]",
        Some(14),
    );
    refused(
        "point = [90.0, 65.0]",
        "point = [41.0, 70.0]",
        "rendezvous.point",
        Some(17),
    );
    refused(
        "point = [90.0, 65.0]",
        "point = [90.0, 165.0]",
        "rendezvous.point",
        Some(17),
    );
    // Inside the cup's cavity is free space, not inside the obstacle.
    assert!(parse(&BASE.replacen("point = [90.0, 65.0]", "point = [67.0, 30.0]", 1)).is_ok());
}

#[test]
fn overlapping_robots_are_refused() {
    let e = refused(
        "[12.0, 36.0]]",
        "[6.5, 34.5]]",
        "robots.positions[1]",
        Some(14),
    );
    assert!(e.message.contains("overlap"), "{e}");
}

#[test]
fn bad_polygons_are_refused() {
    let poly = "points = [[58.0, 24.0], [62.0, 24.0], [62.0, 34.0], [72.0, 34.0], [72.0, 24.0], [76.0, 24.0], [76.0, 38.0], [58.0, 38.0]]";
    refused(
        poly,
        "points = [[58.0, 24.0], [62.0, 24.0]]",
        "obstacles[1].points",
        Some(30),
    );
    refused(
        poly,
        "points = [[58.0, 24.0], [62.0, 24.0], [62.0, 34.0], [58.0, 24.0]]",
        "obstacles[1].points[3]",
        Some(30),
    );
    let e = refused(
        poly,
        "points = [[50.0, 0.0], [60.0, 10.0], [60.0, 0.0], [50.0, 10.0]]",
        "obstacles[1].points[2]",
        Some(30),
    );
    assert!(e.message.contains("not simple"), "{e}");
    refused(
        "kind = \"polygon\"",
        "kind = \"blob\"",
        "obstacles[1].kind",
        Some(29),
    );
    refused(
        "kind = \"circle\"",
        "kind = \"circle\"\npoints = [[0.0, 0.0]]",
        "obstacles[0].points",
        Some(25),
    );
}

#[test]
fn unknown_controller_or_circulation() {
    let e = refused(
        "kind = \"modified-nsb\"",
        "kind = \"pid\"",
        "controller.kind",
        Some(20),
    );
    assert!(e.message.contains("\"nsb\""), "lists the choices: {e}");
    refused(
        "circulation = \"paper\"",
        "circulation = \"sideways\"",
        "controller.circulation",
        Some(21),
    );
}

#[test]
fn invalid_toml_is_refused_with_a_position() {
    let e = parse(&BASE.replacen("dt = 0.01", "dt = = 0.01", 1)).unwrap_err();
    assert_eq!(e.line, Some(5), "{e}");
    assert!(e.message.contains("not valid TOML"), "{e}");
}

#[test]
fn overrides_are_validated_the_same_way() {
    let ov = Overrides {
        duration: Some(-5.0),
        ..Overrides::default()
    };
    let e = Scenario::parse(BASE, Path::new("case.toml"), &ov).unwrap_err();
    assert_eq!(e.field, "--duration");
    let ov = Overrides {
        duration: Some(3.0),
        seed: Some(9),
        ..Overrides::default()
    };
    let s = Scenario::parse(BASE, Path::new("case.toml"), &ov).unwrap();
    assert_eq!((s.duration, s.seed), (3.0, 9));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]
    /// No input panics: random byte edits of a valid file are either accepted or refused.
    #[test]
    fn no_input_panics(edits in prop::collection::vec((0usize..BASE.len(), any::<u8>()), 1..6)) {
        let mut bytes = BASE.as_bytes().to_vec();
        for (at, b) in edits {
            bytes[at] = b;
        }
        let text = String::from_utf8_lossy(&bytes).into_owned();
        let _ = parse(&text);
    }

    #[test]
    fn no_number_panics(v in prop::num::f64::ANY) {
        for key in ["dt = 0.01", "radius = 0.5", "radius = 4.0", "[58.0, 38.0]"] {
            let repl = if key.starts_with('[') { format!("[58.0, {v:?}]") } else { format!("{} = {v:?}", key.split(' ').next().unwrap()) };
            let _ = parse(&BASE.replacen(key, &repl, 1));
        }
    }
}
