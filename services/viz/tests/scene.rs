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

#[test]
fn the_particles_are_poses_on_the_map_and_non_finite_ones_are_left_out() {
    let mut cloud = ipc_types::ParticleCloud {
        count: 3,
        total: 3000,
        ..Default::default()
    };
    cloud.x_m[..3].copy_from_slice(&[1.0, 2.0, f32::NAN]);
    cloud.y_m[..3].copy_from_slice(&[5.0, 6.0, 7.0]);
    cloud.yaw_rad[..3].copy_from_slice(&[0.0, std::f32::consts::FRAC_PI_2, 0.0]);
    let poses = scene::particle_cloud(&cloud, 7);
    assert_eq!(poses.frame_id, "map");
    assert_eq!(poses.poses.len(), 2);
    let p = poses.poses[1].position.unwrap();
    assert_eq!((p.x, p.y), (2.0, 6.0));
    // A quarter turn about z: (0, 0, sin 45°, cos 45°).
    let q = poses.poses[1].orientation.unwrap();
    assert!((q.z - q.w).abs() < 1e-6 && q.z > 0.7, "{q:?}");
    // A count beyond the capacity reads no further than the arrays.
    cloud.count = u32::MAX;
    assert!(scene::particle_cloud(&cloud, 7).poses.len() <= ipc_types::PARTICLE_CLOUD_MAX);
}

#[test]
fn a_path_is_one_line_on_the_floor_and_an_empty_one_clears_it() {
    use scene::PathStyle;
    let route = ipc_types::Path2D::from_points(&[(0.0, 0.0), (1.0, 0.0), (1.0, 2.0)], 3);
    let update = scene::path_line(&route, PathStyle::Route, 1);
    let entity = &update.entities[0];
    assert_eq!(
        (entity.frame_id.as_str(), entity.id.as_str()),
        ("map", "route")
    );
    let line = &entity.lines[0];
    let xy: Vec<(f64, f64)> = line.points.iter().map(|p| (p.x, p.y)).collect();
    assert_eq!(xy, [(0.0, 0.0), (1.0, 0.0), (1.0, 2.0)]);
    let trajectory = scene::path_line(&route, PathStyle::Trajectory, 1);
    assert_eq!(trajectory.entities[0].id, "trajectory");
    assert!(
        trajectory.entities[0].lines[0].points[0].z > line.points[0].z,
        "drawn above"
    );
    // The same entity with no line: the last one disappears.
    let empty = scene::path_line(&ipc_types::Path2D::default(), PathStyle::Trajectory, 2);
    assert_eq!(empty.entities[0].id, "trajectory");
    assert!(empty.entities[0].lines.is_empty());
}

#[test]
fn the_operators_messages_become_commands_and_anything_else_is_refused_by_name() {
    use ipc_types::operator;
    use viz::operator::{command_from_client, topics, Refused, TugSettings};
    let tug = TugSettings {
        force_n: 45.0,
        duration_s: 0.4,
    };
    let left = command_from_client(topics::TUG, "json", br#"{"side": "left"}"#, tug).unwrap();
    assert_eq!(
        (left.kind, left.tug_force_n, left.tug_duration_s),
        (operator::TUG_LEFT, 45.0, 0.4)
    );
    // A Publish panel's std_msgs/String.
    let right = command_from_client(topics::TUG, "json", br#"{"data": "RIGHT"}"#, tug).unwrap();
    assert_eq!(right.kind, operator::TUG_RIGHT);
    let twist =
        br#"{"linear": {"x": 0.4, "y": -0.1, "z": 0}, "angular": {"x": 0, "y": 0, "z": 0.3}}"#;
    let v = command_from_client(topics::CMD_VEL, "json", twist, tug).unwrap();
    assert_eq!(
        (v.kind, v.vx_m_s, v.vy_m_s, v.wz_rad_s),
        (operator::VELOCITY, 0.4, -0.1, 0.3)
    );
    let turn_only = command_from_client(topics::CMD_VEL, "json", br#"{"angular": {"z": 1}}"#, tug);
    assert_eq!(turn_only.unwrap().vx_m_s, 0.0);

    let refused = |topic: &str, encoding: &str, payload: &[u8]| {
        command_from_client(topic, encoding, payload, tug).unwrap_err()
    };
    assert!(matches!(
        refused("/cmd_vel", "json", b"{}"),
        Refused::UnknownTopic { .. }
    ));
    assert!(matches!(
        refused(topics::TUG, "cdr", b"{}"),
        Refused::Encoding { .. }
    ));
    for (topic, payload, names) in [
        (topics::TUG, &br#"{"side": "back"}"#[..], "back"),
        (topics::TUG, &b"not json"[..], "not JSON"),
        (topics::TUG, &br#"{"force": 3}"#[..], "side"),
        (
            topics::CMD_VEL,
            &br#"{"linear": {"x": "fast"}}"#[..],
            "linear.x",
        ),
        (
            topics::CMD_VEL,
            &br#"{"linear": {"x": 1e300}}"#[..],
            "linear.x",
        ),
        (topics::CMD_VEL, &br#"{"vx": 1}"#[..], "Twist"),
    ] {
        let e = refused(topic, "json", payload).to_string();
        assert!(e.contains(topic) && e.contains(names), "{e}");
    }
}

#[test]
fn a_flooded_inbox_keeps_the_newest_and_says_what_it_dropped() {
    use viz::operator::{Inbox, INBOX_CAPACITY};
    let inbox = Inbox::default();
    for k in 0..(INBOX_CAPACITY + 10) {
        inbox.push(Ok(ipc_types::OperatorCommand {
            vx_m_s: k as f32,
            ..Default::default()
        }));
    }
    let got = inbox.drain();
    assert!(got.len() <= INBOX_CAPACITY + 1, "{}", got.len());
    let last = got.last().unwrap().as_ref().unwrap();
    assert_eq!(last.vx_m_s, (INBOX_CAPACITY + 9) as f32);
    assert!(got.iter().any(|c| c.is_err()), "the drops are reported");
    assert!(inbox.drain().is_empty());
}

/// The layout in config/foxglove/ opens only channels the server has (or, for the operator's
/// panels, accepts): a renamed channel would leave a panel empty without a word.
#[test]
fn the_layouts_panels_name_channels_the_view_serves() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let layout: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("config/foxglove/seeing-eye.json")).unwrap(),
    )
    .unwrap();
    let panels = layout["configById"].as_object().unwrap();
    let mut named = Vec::new();
    for (id, config) in panels {
        if let Some(topics) = config["topics"].as_object() {
            named.extend(topics.keys().map(|t| (id.clone(), t.clone())));
        }
        for key in ["topicToRender", "topicPath", "topicName", "topic"] {
            if let Some(t) = config[key].as_str() {
                named.push((id.clone(), t.to_string()));
            }
        }
        for p in config["paths"].as_array().into_iter().flatten() {
            let path = p["value"].as_str().unwrap();
            let topic = path.split('.').next().unwrap();
            named.push((id.clone(), topic.to_string()));
        }
    }
    assert!(named.len() >= 15, "{named:?}");
    let accepted = [viz::operator::topics::TUG, viz::operator::topics::CMD_VEL];
    for (panel, topic) in &named {
        assert!(
            viz::node::channels::ALL.contains(&topic.as_str())
                || accepted.contains(&topic.as_str()),
            "panel {panel} opens {topic}, which the view does not serve"
        );
    }
    // And the 3D panel shows everything drawn in space.
    let shown: Vec<&String> = named
        .iter()
        .filter(|(p, _)| p.starts_with("3D!"))
        .map(|(_, t)| t)
        .collect();
    for t in [
        "/map",
        "/scan",
        "/robot",
        "/particles",
        "/route",
        "/trajectory",
        "/route_marks",
    ] {
        assert!(
            shown.iter().any(|s| s.as_str() == t),
            "the 3D panel lacks {t}"
        );
    }
}

#[test]
fn the_picture_draws_the_route_where_it_lies_and_the_log_beneath() {
    use scene::PathStyle;
    let mut picture = viz::picture::Picture::default();
    picture.on_grid(&scene::occupancy_grid(
        &OccupancyMap::from_rows(&["####", "#..#", "####"], 1.0, [-2.0, -1.5, 0.0]),
        0,
    ));
    picture.on_base([0.0, 0.0, 0.0]);
    let route = ipc_types::Path2D::from_points(&[(0.0, 0.0), (1.0, 0.0)], 1);
    picture.on_scene(&scene::path_line(&route, PathStyle::Route, 0));
    picture.on_log("tug LEFT acted on".into());
    // 10 m across 1000 px: 100 px a metre, the robot in the middle of the map area.
    let svg = picture.svg(1000, 800, 10.0).unwrap();
    let map_h = 800 - (18 + 34);
    let y = map_h / 2;
    let line = svg
        .lines()
        .find(|l| l.contains("<polyline") && l.contains("#3373FF"))
        .unwrap_or_else(|| panic!("no route line in\n{svg}"));
    assert!(
        line.contains(&format!("500,{y}")) && line.contains(&format!("600,{y}")),
        "{line}"
    );
    assert!(svg.contains("tug LEFT acted on"));
    // The walls: filled dark cells.
    assert!(svg.contains("#28282D"), "no occupied cell drawn");
}
