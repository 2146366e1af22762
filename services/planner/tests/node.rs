//! The planner process's node: what it drives on and what it refuses.

use ipc_types::{pose_status, NavGoal, Pose2D};
use occupancy_map::OccupancyMap;
use planner::config::PlannerConfig;
use planner::node::{PlannerNode, POSE_TIMEOUT_S};
use planner::{Planner, Status};

fn room() -> OccupancyMap {
    let mut rows = vec!["#".repeat(60)];
    rows.extend((0..38).map(|_| format!("#{}#", ".".repeat(58))));
    rows.push("#".repeat(60));
    let refs: Vec<&str> = rows.iter().map(String::as_str).collect();
    OccupancyMap::from_rows(&refs, 0.05, [0.0, 0.0, 0.0])
}

fn pose(status: u8) -> Pose2D {
    Pose2D {
        x_m: 0.6,
        y_m: 1.0,
        status,
        ..Default::default()
    }
}

fn goal(id: u32) -> NavGoal {
    NavGoal {
        x_m: 2.4,
        y_m: 1.0,
        tolerance_m: 0.2,
        goal_id: id,
        ..Default::default()
    }
}

#[test]
fn it_drives_on_a_fresh_tracked_pose_only() {
    let mut node = PlannerNode::new(Planner::new(room(), PlannerConfig::with_map("(drawn)")));
    assert_eq!(node.on_goal(&goal(1)).unwrap().map(|g| g.id), Some(1));
    assert_eq!(
        node.on_goal(&goal(1)).unwrap(),
        None,
        "a repeated goal is not news"
    );

    node.on_pose(&pose(pose_status::INITIALISING), 0.0).unwrap();
    let (cmd, status) = node.step(0.0);
    assert_eq!(status, None, "an initialising pose is not driven on");
    assert_eq!(cmd.vx_m_s, 0.0);

    node.on_pose(&pose(pose_status::TRACKING), 0.0).unwrap();
    let (_, status) = node.step(0.0);
    assert!(status.is_some(), "a tracked pose is driven on");
    assert_ne!(status, Some(Status::Idle), "it has a goal");

    let (cmd, status) = node.step(POSE_TIMEOUT_S + 0.1);
    assert_eq!(status, None, "a stale pose is not driven on");
    assert_eq!((cmd.vx_m_s, cmd.vy_m_s, cmd.wz_rad_s), (0.0, 0.0, 0.0));
}

#[test]
fn non_finite_inputs_are_refused_and_change_nothing() {
    let mut node = PlannerNode::new(Planner::new(room(), PlannerConfig::with_map("(drawn)")));
    let mut bad = pose(pose_status::TRACKING);
    bad.x_m = f64::NAN;
    assert!(node.on_pose(&bad, 0.0).is_err());
    assert_eq!(node.fresh_pose(0.0), None);
    let mut g = goal(3);
    g.y_m = f64::INFINITY;
    assert!(node.on_goal(&g).is_err());
    assert_eq!(node.planner.goal(), None);
    let scan = ipc_types::LidarScan {
        count: u32::MAX,
        ..Default::default()
    };
    assert!(node.on_scan(&scan, 0.0).is_err());
}
