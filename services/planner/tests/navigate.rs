//! The planner against drawn worlds: a base that follows its commands within the acceleration
//! limits, scans ray-cast on the true world (which may hold obstacles the planner's map does
//! not), and the true clearance checked every step.

use ipc_types::LidarScan;
use occupancy_map::{DistanceField, OccupancyMap};
use planner::config::PlannerConfig;
use planner::{Goal, Planner, Pose, Status, Velocity};

const RES: f64 = 0.05;

/// A world drawn by a predicate over cell centres: true where occupied.
fn draw(w_m: f64, h_m: f64, occupied: impl Fn(f64, f64) -> bool) -> OccupancyMap {
    let (w, h) = ((w_m / RES) as usize, (h_m / RES) as usize);
    let rows: Vec<String> = (0..h)
        .rev()
        .map(|r| {
            (0..w)
                .map(|c| {
                    let (x, y) = ((c as f64 + 0.5) * RES, (r as f64 + 0.5) * RES);
                    let edge = c == 0 || r == 0 || c == w - 1 || r == h - 1;
                    if edge || occupied(x, y) {
                        '#'
                    } else {
                        '.'
                    }
                })
                .collect()
        })
        .collect();
    let refs: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
    OccupancyMap::from_rows(&refs, RES, [0.0, 0.0, 0.0])
}

fn scan(truth: &OccupancyMap, pose: Pose, laser: [f64; 3]) -> LidarScan {
    let beams = 360;
    let mut s = LidarScan {
        angle_min_rad: -std::f32::consts::PI,
        angle_increment_rad: std::f32::consts::TAU / beams as f32,
        range_min_m: 0.1,
        range_max_m: 12.0,
        count: beams as u32,
        ..Default::default()
    };
    let (sn, cs) = pose.yaw_rad.sin_cos();
    let (ox, oy) = (
        pose.x_m + cs * laser[0] - sn * laser[1],
        pose.y_m + sn * laser[0] + cs * laser[1],
    );
    for i in 0..beams {
        let a = pose.yaw_rad
            + laser[2]
            + s.angle_min_rad as f64
            + i as f64 * s.angle_increment_rad as f64;
        s.ranges_m[i] = truth
            .raycast(ox, oy, a, 12.0)
            .map_or(f32::INFINITY, |d| d as f32);
    }
    s
}

struct Run {
    end: Pose,
    statuses: Vec<Status>,
    min_clearance_m: f64,
    arrived_s: Option<f64>,
    last_command: Velocity,
}

/// Drives the planner for up to `seconds` at 20 Hz, scans at 10 Hz.
fn drive(
    map: OccupancyMap,
    truth: &OccupancyMap,
    start: Pose,
    goal: (f64, f64),
    seconds: f64,
) -> Run {
    let cfg = PlannerConfig::with_map("(drawn)");
    let truth_field = DistanceField::new(truth, 2.0);
    let footprint = cfg.footprint.clone();
    let limits = cfg.limits;
    let laser = cfg.laser_pose;
    let mut planner = Planner::new(map, cfg);
    planner.set_goal(Goal {
        x_m: goal.0,
        y_m: goal.1,
        tolerance_m: 0.3,
        stop: false,
        id: 1,
    });
    let dt = 0.05;
    let (mut pose, mut v) = (start, Velocity::default());
    let mut run = Run {
        end: start,
        statuses: Vec::new(),
        min_clearance_m: f64::INFINITY,
        arrived_s: None,
        last_command: Velocity::default(),
    };
    for k in 0..(seconds / dt) as usize {
        let t = k as f64 * dt;
        if k % 2 == 0 {
            planner.on_scan(&scan(truth, pose, laser), pose, t);
        }
        let d = planner.step(pose, t);
        run.statuses.push(d.status);
        run.last_command = d.command;
        if d.status == Status::Arrived {
            run.arrived_s = Some(t);
            break;
        }
        // The base follows within the acceleration limits.
        let step = |cur: f64, tgt: f64, a: f64| cur + (tgt - cur).clamp(-a * dt, a * dt);
        v.vx_m_s = step(v.vx_m_s, d.command.vx_m_s, limits.accel_x_m_s2);
        v.vy_m_s = step(v.vy_m_s, d.command.vy_m_s, limits.accel_y_m_s2);
        v.wz_rad_s = step(v.wz_rad_s, d.command.wz_rad_s, limits.accel_wz_rad_s2);
        let (s, c) = pose.yaw_rad.sin_cos();
        pose.x_m += (c * v.vx_m_s - s * v.vy_m_s) * dt;
        pose.y_m += (s * v.vx_m_s + c * v.vy_m_s) * dt;
        pose.yaw_rad += v.wz_rad_s * dt;
        // True clearance of the footprint (cell-centre distance less half a cell).
        let (s, c) = pose.yaw_rad.sin_cos();
        for k in &footprint.circles {
            let (x, y) = (
                pose.x_m + c * k[0] - s * k[1],
                pose.y_m + s * k[0] + c * k[1],
            );
            let clear = truth_field.at(truth, x, y) - 0.5 * RES - k[2];
            run.min_clearance_m = run.min_clearance_m.min(clear);
        }
    }
    run.end = pose;
    run
}

#[test]
fn goes_through_a_one_metre_doorway() {
    // Two 5 x 5 m rooms side by side, a 1 m doorway in the wall between them, off-centre.
    let world = draw(10.2, 5.0, |x, y| {
        (x - 5.1).abs() < 0.1 && !(y > 1.0 && y < 2.0)
    });
    let start = Pose {
        x_m: 1.5,
        y_m: 3.8,
        yaw_rad: 0.0,
    };
    let run = drive(world.clone(), &world, start, (8.5, 4.0), 60.0);
    assert!(
        run.arrived_s.is_some(),
        "did not arrive: ended at ({:.2}, {:.2}), last status {:?}",
        run.end.x_m,
        run.end.y_m,
        run.statuses.last()
    );
    assert!(
        run.min_clearance_m > 0.0,
        "touched a wall: {:.3}",
        run.min_clearance_m
    );
    eprintln!(
        "doorway: arrived in {:.1} s, least clearance {:.3} m",
        run.arrived_s.unwrap(),
        run.min_clearance_m
    );
}

#[test]
fn passes_a_box_in_a_corridor_that_only_the_scan_shows() {
    // A 2 m corridor, 12 m long; a 0.6 x 0.7 m box off its centre line, not on the map.
    let corridor = |_x: f64, y: f64| !(y > 1.0 && y < 3.0);
    let map = draw(12.0, 4.0, corridor);
    let truth = draw(12.0, 4.0, |x, y| {
        corridor(x, y) || ((x - 6.0).abs() < 0.3 && (y - 2.05).abs() < 0.35)
    });
    let start = Pose {
        x_m: 1.0,
        y_m: 2.0,
        yaw_rad: 0.0,
    };
    let run = drive(map, &truth, start, (11.0, 2.0), 60.0);
    assert!(
        run.arrived_s.is_some(),
        "did not get past the box: ended at ({:.2}, {:.2}), statuses {:?}",
        run.end.x_m,
        run.end.y_m,
        run.statuses.last()
    );
    assert!(
        run.min_clearance_m > 0.0,
        "touched the box or a wall: {:.3}",
        run.min_clearance_m
    );
    assert!(
        !run.statuses.contains(&Status::Stalled),
        "stalled at the box"
    );
    eprintln!(
        "box: arrived in {:.1} s, least clearance {:.3} m",
        run.arrived_s.unwrap(),
        run.min_clearance_m
    );
}

#[test]
fn stops_at_a_dead_end_without_touching_it() {
    // The corridor is closed by something the map does not show (a shut door, a crate):
    // the goal lies behind it. The robot must stop short, command zero and stay there.
    let corridor = |_x: f64, y: f64| !(y > 1.0 && y < 3.0);
    let map = draw(12.0, 4.0, corridor);
    let truth = draw(12.0, 4.0, |x, y| corridor(x, y) || (x - 7.0).abs() < 0.15);
    let start = Pose {
        x_m: 1.0,
        y_m: 2.0,
        yaw_rad: 0.0,
    };
    let run = drive(map, &truth, start, (11.0, 2.0), 40.0);
    assert!(run.arrived_s.is_none());
    assert!(
        run.min_clearance_m > 0.0,
        "touched the dead end: {:.3}",
        run.min_clearance_m
    );
    let last = *run.statuses.last().unwrap();
    assert!(
        matches!(last, Status::NoPath | Status::Blocked),
        "ended {last:?}"
    );
    assert_eq!(
        run.last_command,
        Velocity::default(),
        "still commanding motion"
    );
    // Stopped short of it: once the scan (4 m of it is used) shows the corridor closed there is
    // no route, so it may stop well before.
    assert!(
        run.end.x_m < 6.85 - 0.3,
        "stopped at x = {:.2}",
        run.end.x_m
    );
    assert!(run.end.x_m > 1.5, "never set off: x = {:.2}", run.end.x_m);
}

#[test]
fn a_goal_inside_a_wall_has_no_path_and_a_stale_scan_stops() {
    let world = draw(6.0, 4.0, |x, _| (x - 3.0).abs() < 0.5);
    let mut p = Planner::new(world.clone(), PlannerConfig::with_map("(drawn)"));
    let pose = Pose {
        x_m: 1.0,
        y_m: 2.0,
        yaw_rad: 0.0,
    };
    p.set_goal(Goal {
        x_m: 5.0,
        y_m: 2.0,
        tolerance_m: 0.3,
        stop: false,
        id: 1,
    });
    assert_eq!(p.step(pose, 0.0).status, Status::NoScan);
    p.on_scan(&scan(&world, pose, [0.1, 0.0, 0.0]), pose, 0.0);
    let d = p.step(pose, 0.05);
    assert_eq!(d.status, Status::NoPath, "the wall splits the map");
    assert_eq!(d.command, Velocity::default());
    assert_eq!(
        p.step(pose, 5.0).status,
        Status::NoScan,
        "5 s without a scan"
    );
}

#[test]
fn a_robot_told_to_hold_walks_back_when_it_has_drifted_off() {
    let world = draw(6.0, 4.0, |_, _| false);
    let mut p = Planner::new(world.clone(), PlannerConfig::with_map("(drawn)"));
    let hold = Goal {
        x_m: 2.0,
        y_m: 2.0,
        tolerance_m: 0.5,
        stop: true,
        id: 1,
    };
    p.set_goal(hold);
    let near = Pose {
        x_m: 2.3,
        y_m: 2.0,
        yaw_rad: 0.0,
    };
    p.on_scan(&scan(&world, near, [0.1, 0.0, 0.0]), near, 0.0);
    let d = p.step(near, 0.0);
    assert_eq!(d.status, Status::Holding);
    assert_eq!(d.command, Velocity::default());
    let off = Pose {
        x_m: 3.0,
        y_m: 2.0,
        yaw_rad: std::f64::consts::PI,
    };
    p.on_scan(&scan(&world, off, [0.1, 0.0, 0.0]), off, 0.05);
    let d = p.step(off, 0.05);
    assert_eq!(d.status, Status::Moving, "1 m off its place");
    assert!(
        d.command.vx_m_s > 0.0,
        "walks back (it faces its place): {:?}",
        d.command
    );
}
