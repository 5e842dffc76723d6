//! Each shipped paper scenario: which controller brings every robot in, which leaves some
//! stuck. Where our measurement disagrees with the paper (the circulation rule of Eq. 38
//! deadlocks), the test pins what we measure and README says so.

use rendezvous_engine::run::summary::RunSummary;
use rendezvous_engine::scenario::Overrides;
use rendezvous_tests::{load, run_in_process};
use shared_types::{Circulation, ControllerKind};

fn run(name: &str, controller: ControllerKind, circulation: Circulation) -> RunSummary {
    run_for(name, controller, circulation, None)
}

fn run_for(
    name: &str,
    controller: ControllerKind,
    circulation: Circulation,
    duration: Option<f64>,
) -> RunSummary {
    let ov = Overrides {
        controller: Some(controller),
        circulation: Some(circulation),
        duration,
        ..Overrides::default()
    };
    run_in_process(&load(name, &ov))
}

/// A permanent failure, checked at 900 s whatever the scenario's duration: nobody in, no net
/// progress over the last quarter (225 s), and no robot faster than `max_speed_share` of
/// max_speed on average over it.
fn assert_permanently_stuck(s: &RunSummary, max_speed_share: f64) {
    assert_eq!(s.sim_time, 900.0);
    assert_eq!(s.reached, 0, "{}: {} reached", s.scenario, s.reached);
    for r in &s.per_robot {
        let t = &r.settling;
        assert!(
            t.tail_progress.abs() < 0.05,
            "{}: robot {} {t:?}",
            s.scenario,
            r.id
        );
        assert!(
            t.tail_mean_speed < max_speed_share * 3.0,
            "{}: robot {} {t:?}",
            s.scenario,
            r.id
        );
    }
}

fn assert_all_in_without_contact(s: &RunSummary) {
    assert!(
        s.all_reached,
        "{} {} {}: only {} of {} reached",
        s.scenario, s.controller, s.circulation, s.reached, s.robots
    );
    assert!(s.time_to_consensus.is_some());
    assert_eq!(
        s.collisions.robot_obstacle, 0,
        "{} {}: obstacle contacts",
        s.scenario, s.circulation
    );
    assert_eq!(
        s.collisions.robot_robot, 0,
        "{} {}: robot contacts",
        s.scenario, s.circulation
    );
}

use ControllerKind::{ModifiedNsb, Nsb};

#[test]
fn fig4_nsb_single_robot_is_stuck_at_the_pcc() {
    let s = run("fig4-nsb-single", Nsb, Circulation::Paper);
    let f = s.per_robot[0].final_position;
    assert!(!s.all_reached);
    assert!(
        (f[0] - 40.0).abs() < 0.5 && (f[1] - 62.0).abs() < 0.5,
        "{f:?}"
    );
}

#[test]
fn fig6_modified_single_robot_reaches_the_goal() {
    let s = run("fig6-modified-single", ModifiedNsb, Circulation::Paper);
    assert_all_in_without_contact(&s);
    assert!(s.per_robot[0].mode_ticks["follow-wall"] > 0);
}

#[test]
fn fig5_nsb_swarm_leaves_robots_stuck_and_collides() {
    let s = run("fig5-nsb-swarm", Nsb, Circulation::Paper);
    assert!(
        s.reached < s.robots,
        "NSB must leave some robots behind the square"
    );
    // The paper reports no collisions for NSB; we measure bodies overlapping (as the
    // prototype did): pinned so a change in this finding is noticed.
    assert!(s.collisions.robot_robot > 0);
}

#[test]
fn fig7_paper_rule_is_a_slow_jam_not_a_deadlock() {
    // The paper's rule jams on the wall: robots on both sides of the goal line turn towards
    // each other and creep past. Not in after 250 s, in after 600 s (consensus at 311 s with
    // dt 0.01): slow, not stuck. The 200-s "1 of 10" is an artefact of the run length.
    let short = run_for(
        "fig7-modified-swarm",
        ModifiedNsb,
        Circulation::Paper,
        Some(250.0),
    );
    assert!(short.time_to_consensus.is_none() && short.reached < 10);
    assert_eq!(
        short.outcome,
        rendezvous_engine::sim::classify::Outcome::Slow
    );
    let long = run_for(
        "fig7-modified-swarm",
        ModifiedNsb,
        Circulation::Paper,
        Some(600.0),
    );
    let t = long.time_to_consensus.expect("the jam clears");
    assert!(t > 250.0, "paper rule in at {t} s");
    // One shared circulation: in well under a minute.
    for rule in [Circulation::Clockwise, Circulation::CounterClockwise] {
        let s = run("fig7-modified-swarm", ModifiedNsb, rule);
        assert_all_in_without_contact(&s);
        assert!(s.time_to_consensus.unwrap() < 60.0, "{rule:?}");
    }
}

#[test]
fn fig8_concave_obstacle() {
    assert_eq!(
        run("fig8-modified-concave", Nsb, Circulation::Paper).reached,
        0,
        "NSB stays in the cup"
    );
    // The paper rule's failure in the cup is permanent: after 900 s nobody is in and nobody
    // has moved for 225 s. Two robots are stopped; two dither in place at about 0.27 units/s
    // (9% of max_speed, net displacement zero), so it is a livelock by the classifier's
    // definition, not a zero-speed deadlock.
    let paper = run_for(
        "fig8-modified-concave",
        ModifiedNsb,
        Circulation::Paper,
        Some(900.0),
    );
    assert_permanently_stuck(&paper, 0.1);
    assert_all_in_without_contact(&run(
        "fig8-modified-concave",
        ModifiedNsb,
        Circulation::Clockwise,
    ));
}

#[test]
fn sec7_comparison() {
    let nsb = run("sec7-comparison", Nsb, Circulation::Paper);
    assert!(
        nsb.reached <= 6,
        "NSB: {} reached; the paper reports 6 stuck",
        nsb.reached
    );
    for rule in [Circulation::Paper, Circulation::Clockwise] {
        assert_all_in_without_contact(&run("sec7-comparison", ModifiedNsb, rule));
    }
}

#[test]
fn the_paper_rule_deadlock_in_its_smallest_form() {
    let paper = run(
        "deadlock-paper-circulation",
        ModifiedNsb,
        Circulation::Paper,
    );
    assert_eq!(paper.reached, 0);
    // Permanent, and at zero speed: the same after 900 s.
    let long = run_for(
        "deadlock-paper-circulation",
        ModifiedNsb,
        Circulation::Paper,
        Some(900.0),
    );
    assert_permanently_stuck(&long, 1e-4);
    assert_eq!(
        long.outcome,
        rendezvous_engine::sim::classify::Outcome::Deadlock
    );
    assert!(long.per_robot.iter().all(|r| r.final_speed < 1e-6));
    // Both are stuck on the top face, following the wall towards each other.
    for r in &paper.per_robot {
        assert!(
            r.final_position[1] > 45.0 && r.final_position[1] < 48.0,
            "{:?}",
            r.final_position
        );
        assert!(r.mode_ticks["follow-wall-avoid-robot"] > 5_000);
    }
    assert_all_in_without_contact(&run(
        "deadlock-paper-circulation",
        ModifiedNsb,
        Circulation::Clockwise,
    ));
}

#[test]
fn go_to_goal_collides_with_obstacles() {
    let s = run(
        "sec7-comparison",
        ControllerKind::GoToGoal,
        Circulation::Paper,
    );
    assert!(s.collisions.robot_obstacle > 0);
    assert!(
        s.min_obstacle_distance.unwrap() < 0.0,
        "it drives straight through"
    );
}
