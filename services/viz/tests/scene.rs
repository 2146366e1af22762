//! What the view draws, checked against the geometry it stands for.

use occupancy_map::OccupancyMap;
use robot_model::RobotModel;
use viz::scene::{self, Odometry, WallClock};

fn a1() -> RobotModel {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    RobotModel::from_urdf_file(&root.join("config/robots/a1.urdf")).expect("the A1's URDF")
}

#[test]
fn the_grid_is_the_map_bottom_row_first_in_percent_with_unknown_as_minus_one() {
    // Drawn top row first: the bottom row is "#.?".
    let map = OccupancyMap::from_rows(&["...", "#.?"], 0.05, [1.0, 2.0, 0.0]);
    let grid = scene::occupancy_grid(&map, 0);
    assert_eq!(grid.column_count, 3);
    assert_eq!(grid.row_stride, 3);
    let cells: Vec<i8> = grid.data.iter().map(|b| *b as i8).collect();
    assert_eq!(cells, vec![100, 0, -1, 0, 0, 0]);
    let p = grid.pose.unwrap().position.unwrap();
    assert_eq!((p.x, p.y), (1.0, 2.0));
    assert_eq!(grid.cell_size.unwrap().x, 0.05);
}

/// map -> odom composed with odom -> base is the localisation's pose, wherever odometry
/// has drifted to.
#[test]
fn map_to_odom_puts_the_base_at_the_pose() {
    for (pose, (ox, oy, oyaw)) in [
        ([3.0, 4.0, 0.5], (0.0, 0.0, 0.0)),
        ([3.0, 4.0, 0.5], (1.2, -0.7, 2.0)),
        ([-2.0, 10.0, -3.0], (5.0, 5.0, -1.0)),
    ] {
        let mut odom = Odometry::new();
        let (s, c) = (oyaw / 2.0f64).sin_cos();
        odom.on_orientation([c as f32, 0.0, 0.0, s as f32]);
        odom.x_m = ox;
        odom.y_m = oy;
        let [mx, my, myaw] = scene::map_to_odom(pose, &odom);
        let (s, c) = myaw.sin_cos();
        let base = (mx + c * ox - s * oy, my + s * ox + c * oy);
        let yaw = myaw + odom.yaw_rad;
        assert!(
            (base.0 - pose[0]).abs() < 1e-5 && (base.1 - pose[1]).abs() < 1e-5,
            "{base:?} for {pose:?}"
        );
        assert!(occupancy_map::wrap_angle(yaw - pose[2]).abs() < 1e-5);
    }
}

#[test]
fn odometry_integrates_the_body_velocity_along_the_heading_and_skips_gaps() {
    let mut odom = Odometry::new();
    // Facing +y (yaw 90 degrees): forward is +y.
    let h = std::f64::consts::FRAC_PI_4;
    odom.on_orientation([h.cos() as f32, 0.0, 0.0, h.sin() as f32]);
    for i in 0..=100u64 {
        odom.on_velocity(0.5, 0.0, i * 10_000_000); // 1 s at 0.5 m/s
    }
    assert!(
        odom.x_m.abs() < 1e-3 && (odom.y_m - 0.5).abs() < 1e-3,
        "{odom:?}"
    );
    // A second's gap is not integrated.
    odom.on_velocity(0.5, 0.0, 2_000_000_000);
    assert!((odom.y_m - 0.5).abs() < 1e-3, "{odom:?}");
    // A quaternion that is not a rotation is ignored.
    odom.on_orientation([f32::NAN, 0.0, 0.0, 0.0]);
    assert!((odom.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-5);
}

#[test]
fn the_ellipse_spans_two_sigma_along_each_axis() {
    // sigma_x = 2 m, sigma_y = 1 m, uncorrelated.
    let cov = [4.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.1];
    let update = scene::covariance_ellipse([1.0, 1.0, 0.0], &cov, 0);
    let points = &update.entities[0].lines[0].points;
    let max_x = points.iter().map(|p| p.x - 1.0).fold(f64::MIN, f64::max);
    let max_y = points.iter().map(|p| p.y - 1.0).fold(f64::MIN, f64::max);
    assert!((max_x - 4.0).abs() < 1e-6, "{max_x}");
    assert!((max_y - 2.0).abs() < 0.02, "{max_y}");
}

#[test]
fn the_frames_chain_map_odom_base_and_every_link_hangs_off_base() {
    let model = a1();
    let frames = scene::frames(
        &model,
        [0.0; 3],
        &Odometry::new(),
        0.3,
        &model.default_pose,
        0,
    );
    let t = &frames.transforms;
    assert_eq!(t.len(), 2 + model.bodies.len() - 1);
    assert_eq!(
        (t[0].parent_frame_id.as_str(), t[0].child_frame_id.as_str()),
        ("map", "odom")
    );
    assert_eq!(
        (t[1].parent_frame_id.as_str(), t[1].child_frame_id.as_str()),
        ("odom", "base")
    );
    assert!(t[2..].iter().all(|f| f.parent_frame_id == "base"));
    for body in &model.bodies[1..] {
        assert!(
            t.iter().any(|f| f.child_frame_id == body.name),
            "{}",
            body.name
        );
    }
}

/// Each leg is drawn from the hip through the knee to the foot the kinematics put there.
#[test]
fn the_legs_end_at_the_feet() {
    let model = a1();
    let mut q = model.default_pose;
    q[2] -= 0.4; // bend the front right knee
    let body = scene::robot_body(&model, &q, 0);
    let lines = &body.entities[0].lines;
    assert_eq!(lines.len(), 4);
    for (leg, line) in lines.iter().enumerate() {
        assert_eq!(line.points.len(), 4, "hip, thigh, calf, foot");
        let foot = model.foot_position(leg, [q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]]);
        let last = line.points.last().unwrap();
        assert!((last.x - foot.x).abs() < 1e-9 && (last.z - foot.z).abs() < 1e-9);
        assert!(last.z < -0.2, "the foot below the trunk: {}", last.z);
    }
}

#[test]
fn wall_clock_moves_monotonic_stamps_to_the_unix_epoch() {
    let clock = WallClock::with_offset(1_700_000_000_000_000_000);
    assert_eq!(clock.unix_ns(5), 1_700_000_000_000_000_005);
    let now = WallClock::now();
    let unix = now.unix_ns(ipc_runtime::monotonic_ns()) as f64 * 1e-9;
    let wall = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64();
    assert!((unix - wall).abs() < 1.0, "{unix} against {wall}");
}
