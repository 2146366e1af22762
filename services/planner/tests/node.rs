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

fn operator_velocity(vx: f32, wz: f32) -> ipc_types::OperatorCommand {
    ipc_types::OperatorCommand {
        kind: ipc_types::operator::VELOCITY,
        vx_m_s: vx,
        wz_rad_s: wz,
        ..Default::default()
    }
}

#[test]
fn the_operator_velocity_takes_over_while_it_keeps_coming_and_never_into_a_wall() {
    use planner::node::MANUAL_TIMEOUT_S;
    let config = PlannerConfig::with_map("(drawn)");
    let (vx_max, accel) = (config.limits.vx_max_m_s, config.limits.accel_x_m_s2);
    let window_s = config.dwa.window_s;
    let mut node = PlannerNode::new(Planner::new(room(), config));
    node.on_goal(&goal(1)).unwrap();
    node.on_pose(&pose(pose_status::TRACKING), 0.0).unwrap();
    node.on_scan(&ipc_types::LidarScan::default(), 0.0).unwrap();

    // Planned first: the route goes out once, then not again until it is planned anew.
    let (_, status) = node.step(0.0);
    assert_eq!(status, Some(Status::Moving));
    let route = node.new_route().expect("a route after the first plan");
    let (x, y) = route.points().last().unwrap();
    assert!((x as f64 - 2.4).abs() < 0.2 && (y as f64 - 1.0).abs() < 0.2);
    assert_eq!(route.goal_id, 1);
    assert!(node.new_route().is_none());

    // Manual: more than the limit is asked; it ramps at the acceleration limit to the limit.
    let mut t = 0.0;
    let mut last_vx = node.step(0.0).0.vx_m_s as f64;
    for _ in 0..40 {
        t += 0.05;
        node.on_operator(&operator_velocity(5.0, 0.0), t).unwrap();
        node.on_pose(&pose(pose_status::TRACKING), t).unwrap();
        node.on_scan(&ipc_types::LidarScan::default(), t).unwrap();
        let (cmd, status) = node.step(t);
        assert_eq!(status, Some(Status::Manual));
        let vx = cmd.vx_m_s as f64;
        assert!(vx - last_vx <= accel * window_s + 1e-6, "{last_vx} -> {vx}");
        assert!(vx <= vx_max + 1e-6);
        last_vx = vx;
    }
    assert!((last_vx - vx_max).abs() < 1e-6, "vx {last_vx}");
    // Its trajectory starts at the robot and runs ahead of it.
    let traj: Vec<(f32, f32)> = node.trajectory().points().collect();
    assert!((traj[0].0 - 0.6).abs() < 1e-4);
    assert!(traj.last().unwrap().0 > 1.0);

    // The operator stops sending: back to the route.
    t += MANUAL_TIMEOUT_S + 0.05;
    node.on_pose(&pose(pose_status::TRACKING), t).unwrap();
    node.on_scan(&ipc_types::LidarScan::default(), t).unwrap();
    assert_ne!(node.step(t).1, Some(Status::Manual));

    // Into a wall at speed: refused, zero, nothing drawn.
    let mut at_wall = PlannerNode::new(Planner::new(room(), PlannerConfig::with_map("(drawn)")));
    let mut p = pose(pose_status::TRACKING);
    p.x_m = 2.5;
    at_wall.on_pose(&p, 0.0).unwrap();
    at_wall
        .on_scan(&ipc_types::LidarScan::default(), 0.0)
        .unwrap();
    let mut blocked = false;
    for k in 0..20 {
        let t = k as f64 * 0.05;
        at_wall.on_pose(&p, t).unwrap();
        at_wall
            .on_scan(&ipc_types::LidarScan::default(), t)
            .unwrap();
        at_wall
            .on_operator(&operator_velocity(vx_max as f32, 0.0), t)
            .unwrap();
        let (cmd, status) = at_wall.step(t);
        if status == Some(Status::Blocked) {
            assert_eq!(cmd.vx_m_s, 0.0);
            assert_eq!(at_wall.trajectory().count, 0);
            blocked = true;
            break;
        }
    }
    assert!(
        blocked,
        "driving into the wall 0.45 m ahead was never refused"
    );

    let mut bad = operator_velocity(f32::NAN, 0.0);
    assert!(at_wall.on_operator(&bad, 0.0).is_err());
    bad.kind = ipc_types::operator::TUG_LEFT;
    assert!(
        at_wall.on_operator(&bad, 0.0).is_ok(),
        "a tug is not the planner's"
    );
}

fn cue(c: u8, scale: f32, disposition: u8) -> ipc_types::CueEvent {
    ipc_types::CueEvent {
        cue: c,
        speed_scale: scale,
        disposition,
        ..Default::default()
    }
}

/// The handler's speed cues: a slow one caps the planned speed at its share of the limits,
/// a stop stands the robot at once with the goal kept, a resume gives the limits back. A
/// cue intent only logged (no guide) changes nothing; a non-finite one is refused.
#[test]
fn the_handlers_cues_scale_the_speed_stop_and_resume() {
    use ipc_types::{cue as c, tug};
    let config = PlannerConfig::with_map("(drawn)");
    let vx_max = config.limits.vx_max_m_s;
    let mut node = PlannerNode::new(Planner::new(room(), config));
    node.on_goal(&goal(1)).unwrap();
    let mut t = 0.0;
    let mut drive = |node: &mut PlannerNode, steps: usize| {
        let mut top = 0.0f64;
        let mut last = None;
        for _ in 0..steps {
            t += 0.05;
            node.on_pose(&pose(pose_status::TRACKING), t).unwrap();
            node.on_scan(&ipc_types::LidarScan::default(), t).unwrap();
            let (cmd, status) = node.step(t);
            top = top.max(cmd.vx_m_s as f64);
            last = Some((cmd, status));
        }
        (top, last.unwrap())
    };
    let (top, _) = drive(&mut node, 30);
    assert!(top > 0.9 * vx_max, "full speed first: {top}");

    node.on_cue(&cue(c::SLOW, 0.5, tug::ACTED)).unwrap();
    drive(&mut node, 10);
    let (top, _) = drive(&mut node, 10);
    assert!(
        top <= 0.5 * vx_max + 1e-6 && top > 0.3 * vx_max,
        "slowed: {top}"
    );

    node.on_cue(&cue(c::STOP, 0.0, tug::ACTED)).unwrap();
    let (_, (cmd, status)) = drive(&mut node, 1);
    assert_eq!(status, Some(Status::StoppedByHandler));
    assert_eq!((cmd.vx_m_s, cmd.vy_m_s, cmd.wz_rad_s), (0.0, 0.0, 0.0));
    assert_eq!(node.planner.goal().map(|g| g.id), Some(1), "the goal stays");

    // Logged (no guide acted on it) or broken: still stopped.
    node.on_cue(&cue(c::RESUME, 1.0, tug::LOGGED)).unwrap();
    assert!(node.on_cue(&cue(c::RESUME, f32::NAN, tug::ACTED)).is_err());
    assert_eq!(drive(&mut node, 1).1 .1, Some(Status::StoppedByHandler));

    node.on_cue(&cue(c::RESUME, 1.0, tug::ACTED)).unwrap();
    let (top, (_, status)) = drive(&mut node, 20);
    assert_eq!(status, Some(Status::Moving));
    assert!(top > 0.9 * vx_max, "full speed again: {top}");
}
