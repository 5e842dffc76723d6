//! Same scenario and seed, same trajectories; a different seed, a different placement.

use rendezvous_engine::scenario::Overrides;
use rendezvous_tests::{load, run_in_process};

#[test]
fn same_scenario_and_seed_give_the_same_digest() {
    for name in ["sec7-comparison", "fig7-modified-swarm"] {
        let sc = load(
            name,
            &Overrides {
                duration: Some(30.0),
                ..Overrides::default()
            },
        );
        let a = run_in_process(&sc);
        let b = run_in_process(&load(
            name,
            &Overrides {
                duration: Some(30.0),
                ..Overrides::default()
            },
        ));
        assert_eq!(a.trajectory_digest, b.trajectory_digest, "{name}");
        assert_eq!(a.per_robot, b.per_robot, "{name}");
    }
}

#[test]
fn the_seed_drives_random_placement() {
    let a = load(
        "fig7-modified-swarm",
        &Overrides {
            seed: Some(1),
            ..Overrides::default()
        },
    );
    let b = load(
        "fig7-modified-swarm",
        &Overrides {
            seed: Some(2),
            ..Overrides::default()
        },
    );
    assert_ne!(a.positions, b.positions);
    assert_eq!(
        a.positions,
        load(
            "fig7-modified-swarm",
            &Overrides {
                seed: Some(1),
                ..Overrides::default()
            }
        )
        .positions
    );
    // Placement never depends on anything but the seed: pin the first robot of seed 1 to
    // the bit (SplitMix64 streams; a change of the placement stream changes this), and check
    // that another controller does not move it.
    assert_eq!(
        (a.positions[0].x, a.positions[0].y),
        (47.864470771201226, 80.16858122967676)
    );
    let other = load(
        "fig7-modified-swarm",
        &Overrides {
            seed: Some(1),
            controller: Some(shared_types::ControllerKind::Nsb),
            ..Overrides::default()
        },
    );
    assert_eq!(other.positions, a.positions);
    assert!(
        a.positions
            .iter()
            .all(|p| (30.0..50.0).contains(&p.x) && (60.0..95.0).contains(&p.y))
    );
}

#[test]
fn digest_changes_with_the_controller() {
    let ov = |c| Overrides {
        controller: Some(c),
        duration: Some(20.0),
        ..Overrides::default()
    };
    let a = run_in_process(&load(
        "sec7-comparison",
        &ov(shared_types::ControllerKind::Nsb),
    ));
    let b = run_in_process(&load(
        "sec7-comparison",
        &ov(shared_types::ControllerKind::ModifiedNsb),
    ));
    assert_ne!(a.trajectory_digest, b.trajectory_digest);
}
