//! The guide's route logic on our hallway (maps/hallway.yaml and its decision points).

use std::path::Path;

use intent::guide::{Guide, GuideConfig, Phase};
use intent::Side;
use ipc_types::{tug, LidarScan, TugEvent};
use occupancy_map::decisions::DecisionMap;
use occupancy_map::Pose;
use occupancy_map::{Cell, OccupancyMap};

fn hallway() -> (OccupancyMap, DecisionMap) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let map = OccupancyMap::load(&root.join("maps/hallway.yaml")).expect("hallway map");
    let path = DecisionMap::path_beside(&root.join("maps/hallway.yaml"));
    let decisions = DecisionMap::load(&path, &map).expect("hallway decision points");
    (map, decisions)
}

fn guide(config: GuideConfig) -> Guide {
    let (map, decisions) = hallway();
    Guide::new(map, decisions, config)
}

fn pose(x: f64, y: f64, yaw_deg: f64) -> Pose {
    Pose {
        x_m: x,
        y_m: y,
        yaw_rad: yaw_deg.to_radians(),
    }
}

fn tug_event() -> TugEvent {
    TugEvent {
        peak_value: 0.6,
        ..Default::default()
    }
}

/// The position of the goal published last.
fn goal_xy(g: &Guide) -> (f64, f64, u8) {
    let n = g.goal().expect("a goal");
    (n.x_m, n.y_m, n.kind)
}

#[test]
fn the_hallway_has_its_intersections_labelled() {
    let (_, d) = hallway();
    let junctions = d.points.iter().filter(|p| p.arrivals.len() >= 3).count();
    assert!(junctions >= 4, "{junctions} junctions");
    assert!(d.points.len() >= 7);
}

/// Walks from the west end of the main corridor toward the west junction (point 1, at
/// (5, 10)), tugs `side` 1 m before it, then reaches it.
fn tug_at_west_junction(side: Option<Side>) -> (Guide, Option<intent::guide::TugOutcome>) {
    let mut g = guide(GuideConfig::default());
    g.on_pose(pose(2.5, 10.0, 0.0));
    assert!(
        matches!(g.phase(), Phase::ToPoint { id: 1, .. }),
        "{:?}",
        g.phase()
    );
    assert_eq!(goal_xy(&g), (5.0, 10.0, 0));
    g.on_pose(pose(4.0, 10.0, 0.0));
    let outcome = side.map(|s| g.on_tug(s, tug_event()));
    g.on_pose(pose(4.6, 10.0, 0.0));
    (g, outcome)
}

#[test]
fn left_and_right_at_the_same_point_lead_to_different_correct_goals() {
    let (left, out) = tug_at_west_junction(Some(Side::Left));
    let out = out.unwrap();
    assert_eq!(out.event.disposition, tug::ACTED, "{:?}", out.refusal);
    assert_eq!(out.event.decision_point_id, 1);
    // Heading east, left is north: the north end of the west corridor.
    assert_eq!(goal_xy(&left), (5.0, 17.0, 0));

    let (right, out) = tug_at_west_junction(Some(Side::Right));
    assert_eq!(out.unwrap().event.disposition, tug::ACTED);
    // Right is south: the south-west junction, point 2.
    assert_eq!(goal_xy(&right), (5.0, 3.0, 0));
    assert_eq!(right.goal().unwrap().decision_point_id, 2);

    let (none, _) = tug_at_west_junction(None);
    // No tug: straight on, east, to the meeting-room door (point 8).
    assert_eq!(goal_xy(&none), (10.0, 10.0, 0));
}

#[test]
fn a_tug_toward_a_wall_is_refused_and_the_way_kept() {
    // Arriving at the south-east corner (point 3) heading east: the only way is north (left);
    // to the right is a wall.
    let mut g = guide(GuideConfig {
        start_point: Some(3),
        ..Default::default()
    });
    g.on_pose(pose(13.0, 3.0, 0.0));
    g.on_pose(pose(13.5, 3.0, 0.0));
    let out = g.on_tug(Side::Right, tug_event());
    assert_eq!(out.event.disposition, tug::REFUSED);
    assert!(
        out.refusal.as_deref().unwrap().contains("wall"),
        "{:?}",
        out.refusal
    );
    g.on_pose(pose(14.5, 3.0, 0.0));
    // It took the only way, north to the centre junction.
    assert_eq!(goal_xy(&g), (15.0, 10.0, 0));
}

#[test]
fn tugs_away_from_decision_points_are_logged() {
    let mut g = guide(GuideConfig::default());
    g.on_pose(pose(2.0, 10.0, 0.0));
    let out = g.on_tug(Side::Left, tug_event());
    assert_eq!(out.event.disposition, tug::LOGGED);
    assert_eq!(out.event.decision_point_id, u32::MAX);
    g.on_pose(pose(4.5, 10.0, 0.0));
    assert_eq!(
        goal_xy(&g),
        (10.0, 10.0, 0),
        "the logged tug changed nothing"
    );
}

/// Walks east through the west junction (point 1, at (5, 10), radius 2 m) with no
/// tug, so the guide chooses straight on, then tugs LEFT from `(x, 10)`.
fn late_tug_at_west_junction(config: GuideConfig, x: f64) -> (Guide, intent::guide::TugOutcome) {
    let mut g = guide(config);
    g.on_pose(pose(2.5, 10.0, 0.0));
    g.on_pose(pose(4.6, 10.0, 0.0));
    assert_eq!(goal_xy(&g), (10.0, 10.0, 0), "straight on to point 8");
    g.on_pose(pose(x, 10.0, 0.0));
    let out = g.on_tug(Side::Left, tug_event());
    (g, out)
}

#[test]
fn a_tug_just_after_going_straight_on_still_turns_at_the_point() {
    // Still at the junction (0.2 m past its centre): the tug turns there, north.
    let (g, out) = late_tug_at_west_junction(GuideConfig::default(), 5.2);
    assert_eq!(out.event.disposition, tug::ACTED, "{:?}", out.refusal);
    assert_eq!(out.event.decision_point_id, 1);
    assert_eq!(goal_xy(&g), (5.0, 17.0, 0));

    // Without late tugs it is only logged, and the walk goes on east.
    let (g, out) = late_tug_at_west_junction(
        GuideConfig {
            late_tugs: false,
            ..Default::default()
        },
        5.2,
    );
    assert_eq!(out.event.disposition, tug::LOGGED);
    assert_eq!(goal_xy(&g), (10.0, 10.0, 0));

    // Past the junction's radius (2.5 m on, short of point 8's), a tug is for nothing:
    // logged.
    let (g, out) = late_tug_at_west_junction(GuideConfig::default(), 7.5);
    assert_eq!(out.event.disposition, tug::LOGGED);
    assert_eq!(goal_xy(&g), (10.0, 10.0, 0));
}

#[test]
fn a_late_tug_turns_once() {
    let (mut g, out) = late_tug_at_west_junction(GuideConfig::default(), 5.2);
    assert_eq!(out.event.disposition, tug::ACTED);
    // A second tug, the other way, while still at the junction: the robot is on its way
    // to the north corridor's end now, not past a point it went straight through.
    let again = g.on_tug(Side::Right, tug_event());
    assert_eq!(again.event.disposition, tug::LOGGED, "{again:?}");
    assert_eq!(goal_xy(&g), (5.0, 17.0, 0));
}

#[test]
fn at_a_t_junction_it_waits_for_a_tug() {
    // Coming south down the west corridor to the south-west junction (point 2): east or west,
    // no way straight on.
    let mut g = guide(GuideConfig {
        start_point: Some(2),
        ..Default::default()
    });
    g.on_pose(pose(5.0, 6.0, -90.0));
    g.on_pose(pose(5.0, 3.5, -90.0));
    assert!(
        matches!(g.phase(), Phase::Waiting { id: 2, .. }),
        "{:?}",
        g.phase()
    );
    assert_eq!(goal_xy(&g), (5.0, 3.0, 1), "stop at the point");
    let out = g.on_tug(Side::Left, tug_event());
    assert_eq!(out.event.disposition, tug::ACTED);
    // Heading south, left is east: the south-east corner.
    assert_eq!(goal_xy(&g), (15.0, 3.0, 0));
}

/// A scan ray-cast on `world` from `p` (360 beams, lidar 0.1 m ahead).
fn scan_of(world: &OccupancyMap, p: Pose) -> LidarScan {
    let mut s = LidarScan {
        angle_min_rad: -std::f32::consts::PI,
        angle_increment_rad: std::f32::consts::TAU / 360.0,
        range_min_m: 0.1,
        range_max_m: 12.0,
        count: 360,
        ..Default::default()
    };
    let (ox, oy) = (p.x_m + 0.1 * p.yaw_rad.cos(), p.y_m + 0.1 * p.yaw_rad.sin());
    for i in 0..360 {
        let a = p.yaw_rad + s.angle_min_rad as f64 + i as f64 * s.angle_increment_rad as f64;
        s.ranges_m[i] = world
            .raycast(ox, oy, a, 12.0)
            .map_or(f32::INFINITY, |d| d as f32);
    }
    s
}

/// A guide walking east toward the west junction, 1 m short of it, that has scanned the
/// hallway with something more in it: the cells where `extra(x, y)`.
fn near_west_junction_seeing(extra: impl Fn(f64, f64) -> bool) -> Guide {
    let (map, decisions) = hallway();
    let mut world = map.clone();
    for r in 0..world.height {
        for c in 0..world.width {
            let (x, y) = world.cell_center(c as i64, r as i64);
            if extra(x, y) {
                world.cells[r * world.width + c] = Cell::Occupied;
            }
        }
    }
    let mut g = Guide::new(map, decisions, GuideConfig::default());
    g.on_pose(pose(2.5, 10.0, 0.0));
    let here = pose(4.0, 10.0, 0.0);
    g.on_pose(here);
    g.on_scan(&scan_of(&world, here));
    g
}

#[test]
fn a_tug_toward_a_way_the_scan_shows_blocked_is_refused() {
    // Something closes the west corridor 1.5 m north of the junction.
    let mut g = near_west_junction_seeing(|x, y| (x - 5.0).abs() < 1.2 && (y - 11.6).abs() < 0.1);
    let out = g.on_tug(Side::Left, tug_event());
    assert_eq!(
        out.event.disposition,
        tug::REFUSED,
        "led into a closed corridor"
    );
    assert!(
        out.refusal.as_deref().unwrap().contains("blocked"),
        "{:?}",
        out.refusal
    );
    // The other way is open.
    let out = g.on_tug(Side::Right, tug_event());
    assert_eq!(out.event.disposition, tug::ACTED, "{:?}", out.refusal);
    g.on_pose(pose(4.6, 10.0, 0.0));
    assert_eq!(goal_xy(&g), (5.0, 3.0, 0));
}

#[test]
fn a_box_that_leaves_room_to_pass_does_not_block_a_way() {
    // A 0.6 m box against the west wall of the west corridor, 2 m north of the junction.
    let mut g = near_west_junction_seeing(|x, y| (x - 4.3).abs() < 0.3 && (y - 12.0).abs() < 0.3);
    let out = g.on_tug(Side::Left, tug_event());
    assert_eq!(out.event.disposition, tug::ACTED, "{:?}", out.refusal);
}

/// A guide killed mid-walk and replaced: the successor, given the dead one's snapshot and no
/// history, takes up the same phase and publishes the same goal (a fresh guide would send
/// the robot back to the first point ahead of where it stands), and walks on the same way.
#[test]
fn a_replaced_guide_takes_up_the_walk_where_the_dead_one_was() {
    // A LEFT tug chose the north exit of point 1; the robot walks on toward it.
    let (mut old, _) = tug_at_west_junction(Some(Side::Left));
    old.on_pose(pose(5.0, 12.0, 90.0));
    let phase = old.phase().clone();
    let (x, y, kind) = goal_xy(&old);
    let snapshot = old.snapshot();

    let mut fresh = guide(GuideConfig::default());
    fresh.on_pose(pose(5.0, 12.5, 90.0));
    let mut replaced = guide(GuideConfig::default());
    replaced.resume(&snapshot).expect("resumes");
    assert_eq!(replaced.phase(), &phase);
    assert_eq!(goal_xy(&replaced), (x, y, kind));
    let goals = replaced.take_goals();
    assert_eq!(goals.len(), 1, "the goal goes out again for the planner");
    assert!(
        goals[0].goal_id > old.goal().unwrap().goal_id,
        "as a new goal"
    );
    replaced.on_pose(pose(5.0, 12.5, 90.0));
    assert_eq!(replaced.phase(), &phase, "the same way on");
    assert_ne!(
        fresh.phase(),
        &phase,
        "a fresh guide would not know the route"
    );

    // A snapshot from another floor, or garbage, is refused and leaves the guide fresh.
    let mut other = guide(GuideConfig::default());
    let foreign = "goal_id = 3\n[phase.ToPoint]\nid = 99\nheading_rad = 0.0\n";
    let e = other.resume(foreign).unwrap_err();
    assert!(e.contains("99"), "{e}");
    // The same form with a point this map has is taken.
    let ours = foreign.replace("id = 99", "id = 2");
    guide(GuideConfig::default())
        .resume(&ours)
        .expect("point 2 exists");
    assert!(other.resume("phase = 3").is_err());
    assert_eq!(other.phase(), &Phase::Starting);
    assert!(other.goal().is_none());
}
