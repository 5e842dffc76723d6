//! Map families (`world-server maps --family`) and the family benchmark: each family is
//! deterministic per seed, its obstacles meet the parameters the issue states, `open` is
//! byte for byte the original generator, and `compare --families` writes its tables.

use rendezvous_engine::geometry::{ObstacleMap, ObstacleSpec};
use rendezvous_engine::scenario::{Overrides, Scenario};
use rendezvous_lab::maps::families::{self, D, Family};
use rendezvous_tests::{Scratch, output, succeed, tool};
use shared_types::Point2;
use std::path::Path;

/// FNV-1a 64 over every file name and its bytes, in name order.
fn folder_digest(dir: &Path) -> u64 {
    let mut names: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().into_string().unwrap())
        .collect();
    names.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for n in names {
        let bytes = std::fs::read(dir.join(&n)).unwrap();
        for b in n.as_bytes().iter().chain(&bytes) {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x100_0000_01b3);
        }
    }
    h
}

fn maps_cli(args: &[&str]) {
    succeed(tool("world-server").arg("maps").args(args));
}

#[test]
fn open_is_the_original_generator_byte_for_byte() {
    // Digests of `world-server maps --count 10 --seed S` before families existed.
    let before = [
        (1, 0x0cd6_7142_9723_0818u64),
        (2, 0xad1d_bd55_162d_3e4e),
        (3, 0xf3f5_c17b_e68d_8963),
    ];
    let tmp = Scratch::new("families-open");
    for (seed, digest) in before {
        let (a, b) = (tmp.path(&format!("a{seed}")), tmp.path(&format!("b{seed}")));
        let s = seed.to_string();
        maps_cli(&[
            "--family",
            "open",
            "--count",
            "10",
            "--seed",
            &s,
            "--out",
            a.to_str().unwrap(),
        ]);
        maps_cli(&["--count", "10", "--seed", &s, "--out", b.to_str().unwrap()]);
        assert_eq!(folder_digest(&a), digest, "seed {seed}: open maps changed");
        assert_eq!(
            folder_digest(&b),
            digest,
            "seed {seed}: default maps changed"
        );
    }
}

fn scenario(m: &families::FamilyMap, seed: u64) -> Scenario {
    let text = families::to_toml(m, seed);
    Scenario::parse(&text, Path::new("m.toml"), &Overrides::default())
        .unwrap_or_else(|e| panic!("{e}\n{text}"))
}

#[test]
fn every_family_is_deterministic_per_seed_and_parses() {
    for family in Family::ALL {
        for i in 0..8 {
            let a = families::generate(family, 1, i);
            assert_eq!(a, families::generate(family, 1, i), "{family:?} {i}");
            assert_ne!(
                a.map,
                families::generate(family, 2, i).map,
                "{family:?} {i}"
            );
            let s = scenario(&a, 1);
            assert_eq!(s.positions.len(), a.map.robots.len());
            assert_eq!(s.duration, family.duration());
            if family != Family::Open {
                let d = s.description.as_deref().unwrap_or_default();
                assert!(d.starts_with(&format!("family {}:", family.name())), "{d}");
            }
        }
    }
}

/// Boundary samples of an obstacle (every 0.01 along edges, 0.1 degree on circles).
fn boundary(o: &ObstacleSpec) -> Vec<Point2> {
    let corners: Vec<Point2> = match o {
        ObstacleSpec::Circle { center, radius } => {
            return (0..3600)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 3600.0;
                    Point2::new(center.x + radius * a.cos(), center.y + radius * a.sin())
                })
                .collect();
        }
        ObstacleSpec::Rectangle { min, max, angle } => {
            let c = Point2::new((min.x + max.x) / 2.0, (min.y + max.y) / 2.0);
            let (hx, hy) = ((max.x - min.x) / 2.0, (max.y - min.y) / 2.0);
            let (s, co) = angle.sin_cos();
            [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
                .iter()
                .map(|&(x, y)| Point2::new(c.x + co * x - s * y, c.y + s * x + co * y))
                .collect()
        }
        ObstacleSpec::Polygon { points } => points.clone(),
    };
    let mut out = Vec::new();
    for k in 0..corners.len() {
        let (a, b) = (corners[k], corners[(k + 1) % corners.len()]);
        let n = (a.distance(b) / 0.01).ceil() as usize + 1;
        out.extend((0..=n).map(|j| {
            let t = j as f64 / n as f64;
            Point2::new(a.x + t * (b.x - a.x), a.y + t * (b.y - a.y))
        }));
    }
    out
}

/// Distance between two obstacles, from boundary samples (within about 0.01).
fn gap(a: &ObstacleSpec, b: &ObstacleSpec) -> f64 {
    let other = ObstacleMap::new(std::slice::from_ref(b));
    boundary(a)
        .iter()
        .map(|p| other.signed_distance(*p))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn narrow_has_one_gap_of_1_5_to_3_d() {
    for i in 0..20 {
        let m = families::generate(Family::Narrow, 1, i);
        assert_eq!(m.map.obstacles.len(), 2, "two wall pieces");
        let g = gap(&m.map.obstacles[0], &m.map.obstacles[1]);
        assert!(
            (1.5 * D - 0.02..=3.0 * D + 0.02).contains(&g),
            "map {i}: gap {g}"
        );
        let stated: f64 = m
            .description
            .split("gap width ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(
            (g - stated).abs() < 0.02,
            "map {i}: gap {g}, description {stated}"
        );
    }
}

#[test]
fn slalom_gaps_are_1_5_to_2_5_d() {
    for i in 0..20 {
        let m = families::generate(Family::Slalom, 1, i);
        let o = &m.map.obstacles;
        assert!(o.len() >= 4, "map {i}: a row, not {} obstacles", o.len());
        for w in o.windows(2) {
            let g = gap(&w[0], &w[1]);
            assert!(
                (1.5 * D - 0.02..=2.5 * D + 0.02).contains(&g),
                "map {i}: gap {g}"
            );
        }
    }
}

#[test]
fn clutter_has_8_to_12_obstacles_of_every_kind_1_5_d_apart() {
    let mut kinds = std::collections::BTreeSet::new();
    for i in 0..12 {
        let m = families::generate(Family::Clutter, 1, i);
        let o = &m.map.obstacles;
        assert!(
            (8..=12).contains(&o.len()),
            "map {i}: {} obstacles",
            o.len()
        );
        kinds.extend(o.iter().map(ObstacleSpec::kind));
        for a in 0..o.len() {
            for b in a + 1..o.len() {
                let g = gap(&o[a], &o[b]);
                assert!(
                    g >= 1.5 * D - 0.02,
                    "map {i}: obstacles {a} and {b} {g} apart"
                );
            }
        }
    }
    assert_eq!(kinds.len(), 3, "circles, rectangles and cups: {kinds:?}");
}

#[test]
fn crowd_has_30_robots_or_more_from_2_to_4_sides() {
    for i in 0..12 {
        let m = families::generate(Family::Crowd, 1, i);
        assert!(
            m.map.robots.len() >= 30,
            "map {i}: {} robots",
            m.map.robots.len()
        );
        assert!((1..=2).contains(&m.map.obstacles.len()));
        // Robots come from distinct directions: count bearings 60 degrees or more apart.
        let g = m.map.rendezvous;
        let mut bearings: Vec<f64> = m
            .map
            .robots
            .iter()
            .map(|p| (p.y - g.y).atan2(p.x - g.x))
            .collect();
        bearings.sort_by(f64::total_cmp);
        let tau = std::f64::consts::TAU;
        let wrap = bearings[0] + tau - bearings[bearings.len() - 1];
        let gaps = bearings.windows(2).map(|w| w[1] - w[0]).chain([wrap]);
        let sides = gaps.filter(|&d| d > tau / 6.0).count();
        assert!((2..=4).contains(&sides), "map {i}: {sides} sides");
    }
}

#[test]
fn bigger_crowds_scale_their_world_and_duration() {
    for (family, n) in [(Family::Crowd64, 64), (Family::Crowd128, 128)] {
        let k = families::crowd_scale(Some(n));
        let m = families::generate(family, 1, 0);
        assert_eq!(m.map.robots.len(), n);
        assert_eq!(m.world, 100.0 * k);
        assert_eq!(m.duration, (100.0 * k).round());
        let s = scenario(&m, 1);
        assert_eq!(s.bounds[1].x, 100.0 * k);
        assert!(k > 1.3, "{family:?}: scale {k}");
        // `maps --family crowd --robots N` draws the same maps.
        assert_eq!(
            families::generate_with(Family::Crowd, 1, 0, Some(n))
                .map
                .robots,
            m.map.robots
        );
    }
    // The drawn crowds keep their 100 x 100 world.
    assert_eq!(families::generate(Family::Crowd, 1, 0).world, 100.0);
    let tmp = Scratch::new("families-robots");
    let out = tmp.path("maps");
    maps_cli(&[
        "--family",
        "crowd",
        "--robots",
        "40",
        "--count",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    let s = Scenario::load(&out.join("crowd-000.toml"), &Overrides::default()).unwrap();
    assert_eq!(s.positions.len(), 40);
    let refused = output(
        tool("world-server")
            .args(["maps", "--family", "narrow", "--robots", "40", "--out"])
            .arg(tmp.path("no")),
    );
    assert_eq!(refused.status.code(), Some(2));
}

#[test]
fn family_benchmark_writes_a_table_per_family_and_overall() {
    let tmp = Scratch::new("families-bench");
    let out = tmp.path("out");
    succeed(
        tool("world-server")
            .args(["compare", "--families", "narrow,crowd", "--count", "2"])
            .args([
                "--variants",
                "robust-nsb,orca",
                "--duration",
                "4",
                "--quiet",
                "--out",
            ])
            .arg(&out),
    );
    let md = std::fs::read_to_string(out.join("families.md")).unwrap();
    for title in ["### narrow", "### crowd", "### all families"] {
        assert!(md.contains(title), "{title} missing:\n{md}");
    }
    let csv = std::fs::read_to_string(out.join("families.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 2 * 2, "{csv}");
    assert!(csv.lines().skip(1).any(|l| l.contains(",orca,")));
    assert!(
        std::fs::read_to_string(out.join("families.svg"))
            .unwrap()
            .contains("<svg")
    );
    // 4 s is too short for anyone to arrive: no success can be claimed.
    assert!(
        csv.lines().skip(1).all(|l| !l.contains(",success,")),
        "{csv}"
    );
    let bad = output(
        tool("world-server")
            .args(["compare", "--families", "narrow", "--count", "0", "--out"])
            .arg(&out),
    );
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--count"));
}

#[test]
fn folder_benchmark_refuses_the_generated_map_flags() {
    let tmp = Scratch::new("families-folder-flags");
    let maps = tmp.path("maps");
    let made = output(
        tool("world-server")
            .args(["maps", "--count", "1", "--out"])
            .arg(&maps),
    );
    assert!(made.status.success());
    for flag in ["--count", "--seed"] {
        let o = output(
            tool("world-server")
                .args(["compare", flag, "3", "--quiet", "--out"])
                .arg(tmp.path("out"))
                .arg(&maps),
        );
        assert_eq!(o.status.code(), Some(2), "{flag}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("--families"), "{flag}: {err}");
        assert!(!tmp.path("out").exists(), "{flag}: nothing is run");
    }
}
