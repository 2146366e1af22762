//! Physical sanity of the simulated A1: it stands, lands, conserves momentum in the air and
//! is deterministic.

use std::path::Path;

use robot_model::RobotModel;
use sim::{MotorCommand, PhysicsConfig, SimRobot};

fn a1() -> RobotModel {
    RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )
    .unwrap()
}

fn hold_default(robot: &SimRobot) -> [MotorCommand; 12] {
    let q = robot.model().default_pose;
    core::array::from_fn(|i| MotorCommand::hold(q[i], 20.0, 0.5))
}

#[test]
fn stands_under_pd_at_the_default_pose_for_10_s() {
    let mut robot = SimRobot::new(&a1(), PhysicsConfig::default());
    let cmd = hold_default(&robot);
    let steps = (10.0 / robot.config().dt_s) as usize;
    let mut heights = Vec::new();
    let mut xy = Vec::new();
    for i in 0..steps {
        robot.step(&cmd);
        if i % 50 == 0 {
            let b = robot.base();
            heights.push(b.position_m.z);
            xy.push(b.position_m.xy());
        }
    }
    let b = robot.base();
    eprintln!(
        "standing: trunk at {:.4} m after 10 s, feet {:?} N",
        b.position_m.z,
        robot.foot_forces_n()
    );
    // Kp 20 lets the trunk sag from the nominal 0.30 m for the first few seconds (the feet
    // slide apart a little while it does); over the last 5 s it must be still: height to a
    // couple of millimetres, no drift, no jitter.
    let settled = &heights[heights.len() / 2..];
    let (lo, hi) = settled
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), h| (lo.min(*h), hi.max(*h)));
    assert!(hi - lo < 0.002, "trunk height wanders {lo}..{hi}");
    assert!(lo > 0.2 && hi < 0.35, "trunk at {lo}..{hi} m");
    let drift = (xy.last().unwrap() - xy[xy.len() / 2]).norm();
    assert!(drift < 0.005, "drifted {drift} m");
    assert!(
        b.linear_velocity_world_m_s.norm() < 0.01,
        "still moving {:?}",
        b.linear_velocity_world_m_s
    );
    assert!(b.angular_velocity_world_rad_s.norm() < 0.02);
    let total: f64 = robot.foot_forces_n().iter().sum();
    let weight = robot.model().total_mass_kg() * 9.81;
    assert!(
        (total - weight).abs() < 0.05 * weight,
        "feet carry {total} N of {weight} N"
    );
    assert!(
        !robot.non_foot_contact(),
        "touching: {:?}",
        robot.ground_contacts()
    );
}

#[test]
fn joint_readings_agree_with_body_poses() {
    let model = a1();
    let mut robot = SimRobot::new(&model, PhysicsConfig::default());
    let cmd = hold_default(&robot);
    for _ in 0..500 {
        robot.step(&cmd);
    }
    let q = robot.joint_positions();
    let trunk = robot.body_pose(0);
    let expected = model.body_poses(&q);
    for (i, e) in expected.iter().enumerate() {
        let want = trunk * e;
        let got = robot.body_pose(i);
        let d = (want.translation.vector - got.translation.vector).norm();
        let a = want.rotation.angle_to(&got.rotation);
        assert!(
            d < 1e-4 && a < 1e-3,
            "body {i} ({}): {d} m, {a} rad apart; q {q:?}",
            model.bodies[i].name
        );
    }
}

fn lowest_foot_z(robot: &SimRobot) -> f64 {
    let m = robot.model();
    (0..4)
        .map(|leg| {
            let f = m.feet[leg];
            (robot.body_pose(f.body) * nalgebra::Point3::from(f.offset)).z - f.radius_m
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn a_drop_from_half_a_metre_settles_without_sinking_into_the_ground() {
    let mut robot = SimRobot::new(&a1(), PhysicsConfig::default());
    let start = robot.base().position_m;
    robot.set_base_pose(nalgebra::Vector3::new(start.x, start.y, start.z + 0.5), 0.0);
    // Landing gains: Kp 20 folds the legs until the knees touch down.
    let q = robot.model().default_pose;
    let cmd: [MotorCommand; 12] = core::array::from_fn(|i| MotorCommand::hold(q[i], 60.0, 2.0));
    let mut deepest: f64 = 0.0;
    let mut touched = false;
    for _ in 0..(4.0 / robot.config().dt_s) as usize {
        robot.step(&cmd);
        let z = lowest_foot_z(&robot);
        deepest = deepest.min(z);
        touched |= robot.foot_forces_n().iter().any(|f| *f > 0.0);
    }
    let b = robot.base();
    eprintln!(
        "after the drop: height {:.4} m, deepest foot {:.4} m",
        b.position_m.z, deepest
    );
    assert!(touched);
    // Measured about 5 mm at the impact's peak with 4 solver iterations at 500 Hz.
    assert!(deepest > -0.008, "a foot went {deepest} m into the ground");
    assert!(
        b.linear_velocity_world_m_s.norm() < 0.01,
        "not settled: {:?}",
        b.linear_velocity_world_m_s
    );
    assert!(b.position_m.z > 0.15, "collapsed to {} m", b.position_m.z);
    assert!(
        !robot.non_foot_contact(),
        "landed on something other than its feet"
    );
}

#[test]
fn an_impulse_in_the_air_changes_momentum_by_exactly_the_impulse() {
    let cfg = PhysicsConfig {
        gravity_m_s2: 0.0,
        ..Default::default()
    };
    let mut robot = SimRobot::new(&a1(), cfg);
    let start = robot.base().position_m;
    robot.set_base_pose(nalgebra::Vector3::new(start.x, start.y, start.z + 1.0), 0.0);
    let cmd = hold_default(&robot);
    robot.step(&cmd);
    let before = robot.linear_momentum();
    let impulse = nalgebra::Vector3::new(3.0, -2.0, 0.5);
    robot.apply_impulse(impulse);
    for _ in 0..50 {
        robot.step(&cmd);
    }
    let change = robot.linear_momentum() - before;
    eprintln!("momentum change {change:?} for impulse {impulse:?}");
    // f32 physics: measured within 0.2% (the multibody integrator and single precision).
    assert!(
        (change - impulse).norm() < 5e-3 * impulse.norm(),
        "{change:?}"
    );
}

/// Pushes the standing robot sideways with 30 N for 0.1 s and returns (pushed, momentum change).
fn push_standing(friction: f64) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
    let cfg = PhysicsConfig {
        ground_friction: friction,
        ..Default::default()
    };
    let mut robot = SimRobot::new(&a1(), cfg);
    let cmd = hold_default(&robot);
    for _ in 0..500 {
        robot.step(&cmd);
    }
    let dt = robot.config().dt_s;
    let before = robot.linear_momentum();
    let push = nalgebra::Vector3::new(0.0, 30.0, 0.0);
    let steps = (0.1 / dt) as usize;
    robot.set_external_force(push);
    for _ in 0..steps {
        robot.step(&cmd);
    }
    (push * (steps as f64 * dt), robot.linear_momentum() - before)
}

#[test]
fn a_horizontal_push_on_the_ground_changes_momentum_by_the_impulse_less_friction() {
    // On frictionless ground the contacts push only vertically: the horizontal momentum
    // change is the impulse itself.
    let (pushed, dp) = push_standing(0.0);
    eprintln!("frictionless: pushed {pushed:?}, momentum change {dp:?}");
    assert!(
        (dp.xy() - pushed.xy()).norm() < 0.01 * pushed.norm(),
        "{dp:?}"
    );
    // With friction the feet hold back part of it, never add to it.
    let (pushed, dp) = push_standing(0.8);
    eprintln!("friction 0.8: pushed {pushed:?}, momentum change {dp:?}");
    assert!(dp.y.abs() < pushed.y, "{dp:?}");
}

#[test]
fn one_seed_one_run() {
    let run = || {
        let mut robot = SimRobot::new(&a1(), PhysicsConfig::default());
        let cmd = hold_default(&robot);
        robot.set_external_force(nalgebra::Vector3::new(20.0, 10.0, 0.0));
        for i in 0..1500 {
            if i == 200 {
                robot.set_external_force(nalgebra::Vector3::zeros());
            }
            robot.step(&cmd);
        }
        (robot.base().position_m, robot.joint_positions())
    };
    assert_eq!(run(), run());
}

#[test]
fn damping_mode_lets_the_robot_sink() {
    let mut robot = SimRobot::new(&a1(), PhysicsConfig::default());
    let z0 = robot.base().position_m.z;
    for i in 0..(5.0 / robot.config().dt_s) as usize {
        robot.step(&[MotorCommand::DAMPING; 12]);
        if i % 250 == 0 {
            eprintln!(
                "damping: t {:.1} s, trunk at {:.3} m",
                robot.time_s(),
                robot.base().position_m.z
            );
        }
    }
    let z = robot.base().position_m.z;
    assert!(z < z0 - 0.1, "only sank from {z0} to {z}");
}

#[test]
fn in_free_fall_with_limp_motors_no_joint_moves() {
    // Everything falls alike: a joint that moves has a spurious internal force (a collision
    // between the robot's own parts did exactly that once).
    let mut robot = SimRobot::new(&a1(), PhysicsConfig::default());
    let start = robot.base().position_m;
    robot.set_base_pose(nalgebra::Vector3::new(start.x, start.y, start.z + 2.0), 0.0);
    let limp = [MotorCommand {
        kp: 0.0,
        kd: 0.0,
        ..MotorCommand::hold(0.0, 0.0, 0.0)
    }; 12];
    let q0 = robot.joint_positions();
    let z0 = robot.base().position_m.z;
    for _ in 0..50 {
        robot.step(&limp);
    }
    let q1 = robot.joint_positions();
    for i in 0..12 {
        assert!(
            (q1[i] - q0[i]).abs() < 1e-4,
            "joint {i} moved {} rad",
            q1[i] - q0[i]
        );
    }
    let fell = z0 - robot.base().position_m.z;
    assert!(
        (fell - 0.5 * 9.81 * 0.1f64.powi(2)).abs() < 2e-3,
        "fell {fell} m in 0.1 s"
    );
}

#[test]
fn the_public_a1_description_stands_too() {
    let Some(urdf) = shared_data::file_or_skip(
        "robots/legged_gym_a1.urdf",
        "the_public_a1_description_stands_too",
    ) else {
        return;
    };
    let model = RobotModel::from_urdf_file(&urdf).unwrap();
    let mut robot = SimRobot::new(&model, PhysicsConfig::default());
    let cmd = hold_default(&robot);
    for _ in 0..(5.0 / robot.config().dt_s) as usize {
        robot.step(&cmd);
    }
    assert!(
        robot.base().position_m.z > 0.2,
        "fell to {}",
        robot.base().position_m.z
    );
    assert!(
        !robot.non_foot_contact(),
        "touching: {:?}",
        robot.ground_contacts()
    );
}

/// The trunk's path (position, roll) standing under PD on the realistic actuators while a
/// 55 N side push acts for 0.2 s (60 N tips it over), every 10 ms over 1.5 s.
fn pushed_path(solver_iterations: usize) -> Vec<(nalgebra::Vector3<f64>, f64)> {
    let physics = PhysicsConfig {
        solver_iterations,
        ..sim::condition::Condition::Actuator.physics()
    };
    let mut robot = SimRobot::new(&a1(), physics);
    let cmd = hold_default(&robot);
    let dt = robot.config().dt_s;
    let mut path = Vec::new();
    for i in 0..(2.0 / dt) as usize {
        let t = i as f64 * dt;
        let push = if (0.5..0.7).contains(&t) { 55.0 } else { 0.0 };
        robot.set_external_force(nalgebra::Vector3::new(0.0, push, 0.0));
        robot.step(&cmd);
        if t >= 0.5 && i % 5 == 0 {
            let b = robot.base();
            path.push((b.position_m, b.orientation.euler_angles().0));
        }
    }
    path
}

/// Training steps the physics with one solver iteration where the stack uses two: the
/// contact and joint solution must not need more. A pushed, standing robot follows the
/// path eight iterations give (the converged answer) to within a few millimetres, as two
/// iterations do.
#[test]
fn one_solver_iteration_follows_the_converged_solution_under_a_push() {
    let converged = pushed_path(8);
    for iterations in [1, 2] {
        let path = pushed_path(iterations);
        let (mut dp, mut droll): (f64, f64) = (0.0, 0.0);
        for ((p, r), (p8, r8)) in path.iter().zip(&converged) {
            dp = dp.max((p - p8).norm());
            droll = droll.max((r - r8).abs());
        }
        let moved = (converged.last().unwrap().0 - converged[0].0).norm();
        eprintln!(
            "{iterations} iteration(s): {dp:.4} m and {droll:.4} rad from 8 at most (the push moves the trunk {moved:.3} m)"
        );
        assert!(moved > 0.02, "the push barely moved the robot: {moved} m");
        assert!(
            dp < 0.005,
            "{iterations} iteration(s): {dp} m off the converged path"
        );
        assert!(
            droll < 0.01,
            "{iterations} iteration(s): roll {droll} rad off"
        );
    }
}
