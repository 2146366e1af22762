//! The referee counts a guided arrival only: standing at the destination is not enough.

use std::path::{Path, PathBuf};

use demo::Referee;
use ipc_types::{NavGoal, SimTruth};
use occupancy_map::decisions::{DecisionMap, Target};
use occupancy_map::OccupancyMap;
use planner::config::PlannerConfig;
use sim::scenario::Scenario;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn referee() -> (Referee, (f64, f64)) {
    let scenario = Scenario::load(&root().join("config/scenarios/hallway-short.toml")).unwrap();
    let map_path = scenario.map_path().unwrap();
    let map = OccupancyMap::load(&map_path).unwrap();
    let decisions = DecisionMap::load(&DecisionMap::path_beside(&map_path), &map).unwrap();
    let planner: PlannerConfig =
        ipc_runtime::config::load(&root().join("config/planner.toml")).unwrap();
    let d = scenario.destination.as_ref().expect("a destination");
    let at = (d.x, d.y);
    (
        Referee::new(&scenario, &map, &decisions, planner.footprint).unwrap(),
        at,
    )
}

/// The robot standing still at (x, y) from t0 for `seconds`, at 50 Hz.
fn stand(r: &mut Referee, (x, y): (f64, f64), t0_s: f64, seconds: f64) {
    for i in 0..(seconds * 50.0) as u64 {
        let mut m = SimTruth {
            position_m: [x, y, 0.28],
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            ..Default::default()
        };
        m.header.sim_time_ns = ((t0_s + i as f64 / 50.0) * 1e9) as i64;
        r.on_truth(&m);
    }
}

#[test]
fn standing_at_the_destination_without_being_sent_there_is_not_arriving() {
    let (mut r, at) = referee();
    stand(&mut r, at, 0.0, 5.0);
    assert!(!r.arrived(), "counted as arrived with no goal sent");

    // The guide sends the person's route, the destination last: now standing there counts.
    let route: Vec<Target> = r.expected().to_vec();
    for (id, t) in route.iter().enumerate() {
        let mut g = NavGoal {
            goal_id: id as u32 + 1,
            decision_point_id: u32::MAX,
            ..Default::default()
        };
        match *t {
            Target::Point(p) => g.decision_point_id = p,
            Target::Goal { x_m, y_m } => (g.x_m, g.y_m) = (x_m, y_m),
        }
        r.on_goal(&g);
    }
    stand(&mut r, at, 5.0, 2.0);
    assert!(r.arrived(), "the guide sent it there and it stood there");
    assert_eq!(r.summary().wrong_turns, 0);
}

fn goal_to(id: u32, t: Target) -> NavGoal {
    let mut g = NavGoal {
        goal_id: id,
        decision_point_id: u32::MAX,
        ..Default::default()
    };
    match t {
        Target::Point(p) => g.decision_point_id = p,
        Target::Goal { x_m, y_m } => (g.x_m, g.y_m) = (x_m, y_m),
    }
    g
}

/// The first decision point of the route, where it is, and a way from it the route does
/// not take.
fn first_point_and_a_wrong_way(r: &Referee) -> (Target, (f64, f64), Target) {
    let scenario = Scenario::load(&root().join("config/scenarios/hallway-short.toml")).unwrap();
    let map_path = scenario.map_path().unwrap();
    let map = OccupancyMap::load(&map_path).unwrap();
    let decisions = DecisionMap::load(&DecisionMap::path_beside(&map_path), &map).unwrap();
    let route = r.expected().to_vec();
    let first = route[0];
    let Target::Point(id) = first else {
        panic!("the route starts at a decision point: {route:?}")
    };
    let q = decisions.point(id).unwrap();
    let wrong = decisions
        .points
        .iter()
        .map(|p| Target::Point(p.id))
        .find(|t| *t != first && *t != route[1])
        .unwrap();
    (first, (q.x_m, q.y_m), wrong)
}

#[test]
fn a_way_replaced_while_still_at_the_point_is_a_late_turn_not_a_wrong_one() {
    let (mut r, _) = referee();
    let (first, at, wrong) = first_point_and_a_wrong_way(&r);
    let right = r.expected()[1];
    r.on_goal(&goal_to(1, first));
    stand(&mut r, at, 0.0, 1.0);
    r.on_goal(&goal_to(2, wrong));
    assert_eq!(r.summary().wrong_turns, 1, "sent the wrong way");
    // Half a metre on, still inside the point's radius: the guide changes its mind.
    stand(&mut r, (at.0 + 0.5, at.1), 1.0, 0.5);
    r.on_goal(&goal_to(3, right));
    let s = r.summary();
    assert_eq!((s.wrong_turns, s.late_turns), (0, 1), "{s:?}");

    // The same correction from 10 m away is too late: the robot left the way the person
    // meant.
    let (mut r, _) = referee();
    r.on_goal(&goal_to(1, first));
    stand(&mut r, at, 0.0, 1.0);
    r.on_goal(&goal_to(2, wrong));
    stand(&mut r, (at.0 + 10.0, at.1), 1.0, 0.5);
    r.on_goal(&goal_to(3, right));
    let s = r.summary();
    assert_eq!((s.wrong_turns, s.late_turns), (1, 0), "{s:?}");
}

/// A robot lying on the floor reads fallen and not as it settles: one fall, not one a flicker;
/// up again for over a second and down again is a second fall.
#[test]
fn a_fallen_robot_settling_is_one_fall() {
    let (mut r, _) = referee();
    let sample = |t: f64, fallen: bool| {
        let mut m = SimTruth {
            position_m: [3.0, 10.0, 0.1],
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            fallen: u8::from(fallen),
            ..Default::default()
        };
        m.header.sim_time_ns = (t * 1e9) as i64;
        m
    };
    for i in 0..200 {
        let t = i as f64 / 50.0;
        // Down from 1 s, flickering every 0.1 s.
        let fallen = t >= 1.0 && (i / 5) % 2 == 0;
        r.on_truth(&sample(t, fallen));
    }
    assert_eq!(r.summary().falls, 1);
    for i in 200..400 {
        r.on_truth(&sample(i as f64 / 50.0, i >= 350));
    }
    assert_eq!(r.summary().falls, 2, "up for 3 s, then down again");
}
