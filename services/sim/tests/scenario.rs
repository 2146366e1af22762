//! Scenarios set up the world, the person and their tugs; the same seed gives the same run;
//! a tug pulls the robot the way it says; broken scenario files name the file and the key.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use occupancy_map::OccupancyMap;
use robot_model::RobotModel;
use sim::config::SimConfig;
use sim::leash::{Side, Tug};
use sim::node::SimNode;
use sim::scenario::Scenario;
use sim::{MotorCommand, PhysicsConfig, SimRobot};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn a1() -> RobotModel {
    RobotModel::from_urdf_file(&root().join("config/robots/a1.urdf")).unwrap()
}

fn sim_config() -> SimConfig {
    ipc_runtime::config::load(&root().join("config/sim/sim.toml")).unwrap()
}

fn hallway() -> (Scenario, OccupancyMap) {
    let s = Scenario::load(&root().join("config/scenarios/hallway.toml")).unwrap();
    let m = OccupancyMap::load(&s.map_path().unwrap()).unwrap();
    (s, m)
}

#[test]
fn the_hallway_scenario_loads_with_its_map() {
    let (s, m) = hallway();
    assert_eq!(s.name, "hallway");
    assert_eq!((m.width, m.height), (600, 400));
    assert_eq!(s.obstacles.len(), 2);
    assert!(s.person.enabled);
    // The start is in free space.
    assert_eq!(m.at(s.start.x, s.start.y), occupancy_map::Cell::Free);
}

#[test]
fn same_seed_same_run_other_seed_other_noise() {
    let (s, m) = hallway();
    let run = |seed: u64| {
        let mut cfg = sim_config();
        cfg.seed = seed;
        let mut node = SimNode::new(&a1(), cfg, s.clone(), Some(&m));
        let mut states = Vec::new();
        let mut scans = Vec::new();
        for _ in 0..300 {
            let out = node.step();
            states.extend(out.low_state.map(|l| l.q_rad));
            scans.extend(out.lidar.map(|l| l.ranges_m.to_vec()));
        }
        (states, scans)
    };
    let a = run(1);
    assert_eq!(a.1.len(), 6, "300 steps of 2 ms at 10 Hz");
    assert_eq!(a, run(1));
    assert_ne!(a.0, run(2).0);
}

#[test]
fn the_lidar_sees_the_hallway_walls() {
    let (s, m) = hallway();
    let mut node = SimNode::new(&a1(), sim_config(), s, Some(&m));
    let mut scan = None;
    while scan.is_none() {
        scan = node.step().lidar;
    }
    let scan = scan.unwrap();
    let b = node.robot.base();
    // Facing east in a 2 m corridor (y 9 to 11) whose walls start 15 cm outside it.
    let left = scan.ranges_m[270] as f64; // +90 degrees
    let right = scan.ranges_m[90] as f64; // -90 degrees
    assert!(
        (left + right - 2.0).abs() < 0.1,
        "corridor width seen as {}",
        left + right
    );
    assert!(
        (right - (b.position_m.y - 9.0)).abs() < 0.1,
        "right wall at {right}"
    );
    // The box at x = 7.75 .. 8.25, y 9.3 .. 9.7 is off the centre line: straight ahead the
    // beam passes it, and the standing person at x = 12 (r 0.25, y 10.5) too; the corridor's
    // east end is far.
    assert!(scan.ranges_m[180] > 5.0, "ahead: {}", scan.ranges_m[180]);
}

fn standing_with_a_tug(side: Side) -> (Vector3<f64>, f64) {
    let mut s = Scenario::empty();
    s.person.enabled = true;
    s.tugs.push(Tug {
        at_s: 1.0,
        side,
        force_n: 40.0,
        duration_s: 0.3,
    });
    let mut node = SimNode::new(&a1(), sim_config(), s, None);
    let q = node.robot.model().default_pose;
    let cmd = sim::motor::low_cmd_holding(&q, 20.0, 0.5);
    let mut y0 = 0.0;
    let mut peak_force_y: f64 = 0.0;
    for i in 0..800 {
        node.handle_command(&cmd);
        let out = node.step();
        if i == 499 {
            y0 = node.robot.base().position_m.y;
        }
        if let Some(t) = out.truth {
            if t.external_force_world_n[1].abs() > peak_force_y.abs() {
                peak_force_y = t.external_force_world_n[1];
            }
        }
    }
    (
        node.robot.base().position_m - Vector3::new(0.0, y0, 0.0),
        peak_force_y,
    )
}

#[test]
fn a_tug_pulls_the_robot_toward_its_side() {
    let (moved_left, f_left) = standing_with_a_tug(Side::Left);
    let (moved_right, f_right) = standing_with_a_tug(Side::Right);
    eprintln!(
        "left tug: moved y {:.4} m, force {f_left:.1} N; right: {:.4} m, {f_right:.1} N",
        moved_left.y, moved_right.y
    );
    assert!(
        f_left > 30.0 && f_right < -30.0,
        "truth force {f_left} / {f_right}"
    );
    assert!(moved_left.y > 0.0 && moved_right.y < 0.0);
}

#[test]
fn the_person_follows_and_the_leash_pulls_back_when_taut() {
    let mut s = Scenario::empty();
    s.person.enabled = true;
    let mut node = SimNode::new(&a1(), sim_config(), s, None);
    let start = node.person.as_ref().unwrap().position;
    // Slide the robot forward at 2 m/s for a second: faster than the person walks.
    let mut pulled_back = false;
    for _ in 0..500 {
        let v = node.robot.base().linear_velocity_world_m_s;
        node.robot
            .set_base_linear_velocity(Vector3::new(2.0, 0.0, v.z));
        if let Some(t) = node.step().truth {
            pulled_back |= t.external_force_world_n[0] < -5.0;
        }
    }
    let walked = node.person.as_ref().unwrap().position - start;
    assert!(
        walked.x > 0.8 && walked.x < 1.3,
        "the person walked {walked:?} in 1 s at 1.2 m/s"
    );
    assert!(pulled_back, "the taut leash never pulled back");
}

#[test]
fn a_base_velocity_overwrite_sets_the_trunk_velocity() {
    let cfg = PhysicsConfig {
        gravity_m_s2: 0.0,
        ..Default::default()
    };
    let mut robot = SimRobot::new(&a1(), cfg);
    let z = robot.base().position_m.z;
    robot.set_base_pose(Vector3::new(0.0, 0.0, z + 1.0), 0.0);
    robot.set_base_linear_velocity(Vector3::new(0.3, -0.5, 0.1));
    robot.step(&[MotorCommand::hold(0.0, 0.0, 0.0); 12]);
    let v = robot.base().linear_velocity_world_m_s;
    assert!((v - Vector3::new(0.3, -0.5, 0.1)).norm() < 0.02, "{v:?}");
}

#[test]
fn broken_scenarios_name_the_file_and_the_key() {
    let dir = std::env::temp_dir().join(format!("se-scn-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (text, needle) in [
        ("[start]\nx = 1.0\ny = 2.0\nz = 3.0\n", "unknown field `z`"),
        (
            "[[obstacle]]\nshape = \"box\"\nx = 1.0\ny = 1.0\nsize_x = -1.0\nsize_y = 1.0\n",
            "obstacle[0]",
        ),
        (
            "[[obstacle]]\nshape = \"sphere\"\nx = 1.0\ny = 1.0\n",
            "sphere",
        ),
        (
            "[[tug]]\nat_s = 1.0\nside = \"up\"\nforce_n = 40.0\nduration_s = 0.3\n",
            "up",
        ),
        (
            "[[tug]]\nat_s = 1.0\nside = \"left\"\nforce_n = 0.0\nduration_s = 0.3\n",
            "tug[0]",
        ),
        ("[person]\nleash_length_m = -2.0\n", "person"),
        ("[route]\ntug_force_n = 0.0\n", "route.tug_force_n"),
        (
            "[route]\nturns = [{ point = 4, side = \"back\" }]\n",
            "back",
        ),
    ] {
        let p = dir.join("s.toml");
        std::fs::write(&p, text).unwrap();
        let e = Scenario::load(&p).unwrap_err().to_string();
        assert!(
            e.contains(&p.display().to_string()) && e.contains(needle),
            "{text:?}: {e}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn friction_is_drawn_from_the_range_with_the_seed() {
    let friction = |seed: u64| {
        let mut cfg = sim_config();
        cfg.seed = seed;
        cfg.physics.ground_friction_range = Some([0.5, 1.25]);
        SimNode::new(&a1(), cfg, Scenario::empty(), None)
            .robot
            .config()
            .ground_friction
    };
    let draws: Vec<f64> = (0..8).map(friction).collect();
    assert!(draws.iter().all(|f| (0.5..=1.25).contains(f)), "{draws:?}");
    assert_eq!(friction(3), friction(3));
    assert!(
        draws.iter().any(|f| (f - draws[0]).abs() > 0.01),
        "never varies: {draws:?}"
    );
}

fn demo() -> (
    Scenario,
    OccupancyMap,
    occupancy_map::decisions::DecisionMap,
) {
    let s = Scenario::load(&root().join("config/scenarios/hallway-demo.toml")).unwrap();
    let m = OccupancyMap::load(&s.map_path().unwrap()).unwrap();
    let d = occupancy_map::decisions::DecisionMap::load(&s.decisions_path().unwrap(), &m).unwrap();
    (s, m, d)
}

/// The demo's person tugs at the turns of their route, in order, as the robot comes near
/// each point; nowhere else.
#[test]
fn the_demo_person_tugs_at_the_turns_of_their_route() {
    let (s, m, d) = demo();
    let script = s.turn_script(&d).unwrap().unwrap();
    assert_eq!(script.turns.len(), 3);
    let run = |x: f64, y: f64, yaw: f64| {
        let mut node = SimNode::new(&a1(), sim_config(), s.clone(), Some(&m));
        let z = node.robot.base().position_m.z;
        node.robot.set_base_pose(Vector3::new(x, y, z), yaw);
        node.person = Some(sim::leash::Person::behind(&node.robot, s.person));
        let person = node.person.as_mut().unwrap();
        person.route = Some(script.clone());
        let q = node.robot.model().default_pose;
        let cmd = sim::motor::low_cmd_holding(&q, 20.0, 0.5);
        let mut peak_y: f64 = 0.0;
        let mut given = 0;
        for _ in 0..250 {
            node.handle_command(&cmd);
            if let Some(t) = node.step().truth {
                given = t.tugs_given;
                if t.external_force_world_n[1].abs() > peak_y.abs() {
                    peak_y = t.external_force_world_n[1];
                }
            }
        }
        (given, peak_y)
    };
    // Facing east 1.5 m before the centre junction (the first turn, LEFT): a tug north.
    let (given, peak_y) = run(13.5, 10.0, 0.0);
    assert_eq!(given, 1);
    assert!(
        peak_y > 30.0,
        "LEFT tug facing east pulls north: {peak_y:.1} N"
    );
    // At the meeting-room door (not a turn) and near the north-east junction (a turn, but
    // not the next one): no tug.
    assert_eq!(run(10.0, 10.0, 0.0).0, 0);
    assert_eq!(run(24.0, 17.0, 0.0).0, 0);
    // A turn at a point the map does not have is an error naming the turn.
    let mut bad = s.clone();
    bad.route.as_mut().unwrap().turns[1].point = 99;
    let e = bad.turn_script(&d).unwrap_err();
    assert!(e.contains("route.turns[1]") && e.contains("99"), "{e}");
}

/// The operator's tug (from the live view) is the person's: it pulls toward its side now,
/// and from then on the scripted turns are off.
#[test]
fn an_operator_tug_pulls_now_and_takes_the_leash_from_the_script() {
    let (s, m, d) = demo();
    let script = s.turn_script(&d).unwrap().unwrap();
    let mut node = SimNode::new(&a1(), sim_config(), s.clone(), Some(&m));
    let z = node.robot.base().position_m.z;
    // Facing east 1.5 m before the first scripted turn, where the script alone tugs LEFT.
    node.robot.set_base_pose(Vector3::new(13.5, 10.0, z), 0.0);
    node.person = Some(sim::leash::Person::behind(&node.robot, s.person));
    node.person.as_mut().unwrap().route = Some(script);
    let q = node.robot.model().default_pose;
    let cmd = sim::motor::low_cmd_holding(&q, 20.0, 0.5);
    let right = ipc_types::OperatorCommand {
        kind: ipc_types::operator::TUG_RIGHT,
        tug_force_n: 45.0,
        tug_duration_s: 0.4,
        ..Default::default()
    };
    assert_eq!(node.operator_tug(&right), Ok(true));
    let (mut given, mut peak_y) = (0, 0.0f64);
    for _ in 0..250 {
        node.handle_command(&cmd);
        if let Some(t) = node.step().truth {
            given = t.tugs_given;
            if t.external_force_world_n[1].abs() > peak_y.abs() {
                peak_y = t.external_force_world_n[1];
            }
        }
    }
    assert_eq!(given, 1, "the operator's tug, and not the script's");
    assert!(
        peak_y < -30.0,
        "a RIGHT tug facing east pulls south: {peak_y:.1} N"
    );

    let mut bad = right;
    bad.tug_force_n = f32::NAN;
    assert!(node.operator_tug(&bad).is_err());
    bad.tug_force_n = 45.0;
    bad.tug_duration_s = 0.0;
    assert!(node.operator_tug(&bad).is_err());
    bad.kind = ipc_types::operator::VELOCITY;
    assert_eq!(
        node.operator_tug(&bad),
        Ok(false),
        "a velocity is the planner's"
    );
    let mut alone = SimNode::new(&a1(), sim_config(), Scenario::empty(), None);
    assert_eq!(
        alone.operator_tug(&right),
        Ok(false),
        "nobody holds the leash"
    );
}
