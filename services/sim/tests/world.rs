//! The lidar sees the walls of a map and the obstacles of a scenario at the distances worked
//! out by hand, and the walls stop the robot.

use std::path::Path;

use nalgebra::Vector3;
use occupancy_map::OccupancyMap;
use rand::SeedableRng;
use robot_model::RobotModel;
use sim::lidar::{Lidar, LidarConfig};
use sim::world::{self, Obstacle};
use sim::{MotorCommand, PhysicsConfig, SimRobot};

fn a1() -> RobotModel {
    RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )
    .unwrap()
}

/// A 4 m x 4 m room of 0.1 m cells with one-cell walls: inner faces at 0.1 m and 3.9 m.
fn room() -> OccupancyMap {
    let mut rows = vec!["#".repeat(40)];
    for _ in 0..38 {
        rows.push(format!("#{}#", ".".repeat(38)));
    }
    rows.push("#".repeat(40));
    let refs: Vec<&str> = rows.iter().map(String::as_str).collect();
    OccupancyMap::from_rows(&refs, 0.1, [0.0, 0.0, 0.0])
}

#[test]
fn lidar_ranges_match_the_room_by_hand() {
    let mut robot = SimRobot::new(&a1(), PhysicsConfig::default());
    let z = robot.base().position_m.z;
    robot.set_base_pose(Vector3::new(2.0, 1.5, z), 0.0);
    let map = room();
    let n = world::build(
        &mut robot,
        Some(&map),
        &[Obstacle::Cylinder {
            x: 3.2,
            y: 1.5,
            radius: 0.2,
            height: 1.7,
        }],
    );
    assert!(n < 10, "the walls merged into {n} boxes");
    let q = robot.model().default_pose;
    let cmd: [MotorCommand; 12] = core::array::from_fn(|i| MotorCommand::hold(q[i], 20.0, 0.5));
    robot.step(&cmd);
    let config = LidarConfig {
        noise_m: 0.0,
        ..Default::default()
    };
    let mut lidar = Lidar::new(config, rand_chacha::ChaCha8Rng::seed_from_u64(1));
    let scan = lidar.scan(&robot);
    assert_eq!(scan.count, 360);
    let b = robot.base();
    let o = b.position_m + b.orientation * Vector3::from(config.mount_m);
    let r = |deg: usize| scan.ranges_m[deg] as f64;
    // Beam i points at -180 + i degrees (the trunk is level to a fraction of a degree).
    assert!(
        (r(180) - (3.0 - o.x)).abs() < 0.005,
        "east to the post: {} vs {}",
        r(180),
        3.0 - o.x
    );
    assert!(
        (r(0) - (o.x - 0.1)).abs() < 0.005,
        "west: {} vs {}",
        r(0),
        o.x - 0.1
    );
    assert!(
        (r(270) - (3.9 - o.y)).abs() < 0.005,
        "north: {} vs {}",
        r(270),
        3.9 - o.y
    );
    assert!(
        (r(90) - (o.y - 0.1)).abs() < 0.005,
        "south: {} vs {}",
        r(90),
        o.y - 0.1
    );
    // North-west corner diagonal: to the nearer wall along 135 degrees.
    let d = ((o.x - 0.1) / (135f64.to_radians().cos()).abs())
        .min((3.9 - o.y) / 135f64.to_radians().sin());
    assert!((r(315) - d).abs() < 0.01, "north-west: {} vs {d}", r(315));
}

#[test]
fn out_of_range_is_infinity_and_the_floor_is_not_seen() {
    let mut robot = SimRobot::new(&a1(), PhysicsConfig::default());
    let q = robot.model().default_pose;
    let cmd: [MotorCommand; 12] = core::array::from_fn(|i| MotorCommand::hold(q[i], 20.0, 0.5));
    robot.step(&cmd);
    let mut lidar = Lidar::new(
        LidarConfig::default(),
        rand_chacha::ChaCha8Rng::seed_from_u64(1),
    );
    let scan = lidar.scan(&robot);
    assert!(
        scan.ranges().iter().all(|r| r.is_infinite()),
        "an empty world returned hits"
    );
}

#[test]
fn walls_stop_the_robot() {
    let mut robot = SimRobot::new(&a1(), PhysicsConfig::default());
    let z = robot.base().position_m.z;
    robot.set_base_pose(Vector3::new(3.3, 2.0, z), 0.0);
    world::build(&mut robot, Some(&room()), &[]);
    let q = robot.model().default_pose;
    let cmd: [MotorCommand; 12] = core::array::from_fn(|i| MotorCommand::hold(q[i], 20.0, 0.5));
    // Shove it east into the wall at x = 3.9 for a second.
    robot.set_external_force(Vector3::new(80.0, 0.0, 0.0));
    let mut touched = false;
    for _ in 0..500 {
        robot.step(&cmd);
        touched |= robot.touches_world();
    }
    assert!(touched, "never touched the wall");
    // No part's frame origin (hip and knee axes, trunk centre) gets past the wall's face.
    let front = (0..robot.model().bodies.len())
        .map(|i| robot.body_pose(i).translation.x)
        .fold(f64::MIN, f64::max);
    eprintln!("pushed into the wall: front-most joint at x = {front:.3} (wall face at 3.9)");
    assert!(
        front < 3.9,
        "a part went {:.3} m into the wall",
        front - 3.9
    );
}
