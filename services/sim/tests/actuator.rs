//! The realistic actuators in the physics: a calf driven at full command spins up as a DC
//! motor with a rotor and friction must, worked out by hand from the model.
//!
//! In free fall nothing weighs, so a calf driven flat out against nothing but its own inertia,
//! the rotor's and its friction has one equation of motion:
//!   (J_link + J_rotor) dw/dt = sat (1 - w / w0) - c - b w
//! whose steady speed is w_ss = (sat - c) / (sat / w0 + b) and whose time constant is
//! T = (J_link + J_rotor) / (sat / w0 + b). The A1's numbers (sat 33.5 N m, w0 21 rad/s,
//! c 0.2 N m, b 2 N m s/rad, J_rotor 0.01 kg m^2) give w_ss = 9.26 rad/s; the ideal motor
//! would keep its full 33.5 N m to 21 rad/s.

use std::path::Path;

use robot_model::RobotModel;
use sim::{ActuatorConfig, MotorCommand, PhysicsConfig, SimRobot};

fn a1() -> RobotModel {
    RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )
    .unwrap()
}

/// The front-right calf (hardware index 2).
const CALF: usize = 2;

/// The calf's inertia about its own joint axis, from the model: the body's inertia about the
/// axis through its centre of mass, plus the parallel-axis term.
fn calf_inertia_about_the_knee(model: &RobotModel) -> f64 {
    let j = &model.joints[CALF];
    let body = &model.bodies[j.child].inertial;
    let a = j.axis.into_inner();
    let about_com = (a.transpose() * body.inertia * a)[(0, 0)];
    let off_axis = body.com - a * body.com.dot(&a);
    about_com + body.mass_kg * off_axis.norm_squared()
}

/// Drives the calf flat out (towards extension) in free fall, every other joint held stiffly;
/// returns the calf's joint speed at each physics step.
fn spin_up(actuator: ActuatorConfig, steps: usize) -> (Vec<f64>, f64) {
    let config = PhysicsConfig {
        actuator,
        ..PhysicsConfig::default()
    };
    let mut robot = SimRobot::new(&a1(), config);
    let start = robot.base().position_m;
    robot.set_base_pose(nalgebra::Vector3::new(start.x, start.y, start.z + 3.0), 0.0);
    let q0 = robot.joint_positions();
    let mut cmds: [MotorCommand; 12] =
        core::array::from_fn(|i| MotorCommand::hold(q0[i], 200.0, 2.0));
    // Far beyond the joint's limit with a huge gain: the motor gives all it can.
    cmds[CALF] = MotorCommand::hold(q0[CALF] + 100.0, 500.0, 0.0);
    let mut speeds = Vec::with_capacity(steps);
    for _ in 0..steps {
        robot.step(&cmds);
        speeds.push(robot.joint_velocities()[CALF]);
    }
    (speeds, robot.config().dt_s)
}

#[test]
fn a_calf_at_full_command_spins_up_to_the_speed_the_envelope_and_friction_allow() {
    let a = ActuatorConfig::default();
    let (sat, w0, c, b) = (
        a.saturation_torque_nm,
        a.no_load_speed_rad_s,
        a.coulomb_friction_nm,
        a.viscous_friction_nm_s_per_rad,
    );
    let w_ss = (sat - c) / (sat / w0 + b);
    assert!((w_ss - 9.262).abs() < 0.01, "by hand: {w_ss}");
    // 40 ms: many time constants, and still well short of the knee's extension limit.
    let (speeds, dt) = spin_up(a, 20);
    let top = speeds.iter().cloned().fold(f64::MIN, f64::max);
    let last = *speeds.last().unwrap();
    eprintln!("realistic: top {top:.3} rad/s, after 40 ms {last:.3} rad/s (by hand {w_ss:.3})");
    assert!(
        top <= w_ss * 1.03,
        "faster than the envelope allows: {top} > {w_ss}"
    );
    assert!(
        (last - w_ss).abs() < 0.05 * w_ss,
        "steady at {last}, by hand {w_ss}"
    );

    // The time to 63% of the steady speed is the time constant, set by the rotor's inertia.
    let j_link = calf_inertia_about_the_knee(&a1());
    let tau = (j_link + a.armature_kg_m2) / (sat / w0 + b);
    let reached = speeds.iter().position(|w| *w >= 0.632 * w_ss).unwrap() as f64 + 1.0;
    let measured = reached * dt;
    eprintln!("time constant: measured {measured:.4} s, by hand {tau:.4} s (J_link {j_link:.5})");
    // One physics step of resolution, and the trunk's small reaction.
    assert!(
        (measured - tau).abs() <= dt + 0.15 * tau,
        "time constant {measured} s, by hand {tau} s"
    );
    // Without the rotor it would spin up several times faster.
    let no_rotor = ActuatorConfig {
        armature_kg_m2: 0.0,
        ..a
    };
    let (fast, _) = spin_up(no_rotor, 20);
    let reached_fast = fast.iter().position(|w| *w >= 0.632 * w_ss).unwrap() as f64 + 1.0;
    assert!(
        reached_fast < reached,
        "the rotor's inertia did not slow the spin-up: {reached_fast} vs {reached} steps"
    );
}

#[test]
fn the_ideal_motor_spins_the_calf_far_faster() {
    let (speeds, _) = spin_up(ActuatorConfig::IDEAL, 20);
    let top = speeds.iter().cloned().fold(f64::MIN, f64::max);
    eprintln!("ideal: top {top:.3} rad/s (then the knee's limit stops it)");
    // Full 33.5 N m on a few grams of leg: well past anything the realistic motor allows.
    assert!(top > 15.0, "ideal calf only reached {top} rad/s");
}
