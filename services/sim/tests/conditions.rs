//! The hard simulation's other effects, each against what it must physically do: the delay
//! holds a command back by exactly its length, a payload weighs what it masses, the sensor
//! errors quantise, saturate, bias and drift as stated, and the `hard` condition draws inside
//! its ranges.

use std::path::Path;

use ipc_types::motor_mode;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use sim::sensors::{SensorErrors, SensorNoise, Sensors};
use sim::{Condition, PhysicsConfig, SimRobot};

fn a1() -> RobotModel {
    RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )
    .unwrap()
}

/// A LowCmd of pure feed-forward torque `tau` on joint 0 (no gains), every other joint idle.
fn torque_command(tau: f32) -> ipc_types::LowCmd {
    let mut c = ipc_types::LowCmd {
        motor_mode: [motor_mode::SERVO; 12],
        ..Default::default()
    };
    c.tau_ff_nm[0] = tau;
    c
}

/// 5 ms at 2 ms steps is 2.5 steps: a torque step handed over at step 0 must act not at all
/// in steps 0 and 1, for half of step 2 (the command lands in its middle: half the torque
/// over the step), and fully from step 3.
#[test]
fn the_delay_holds_a_command_back_by_its_length() {
    let config = PhysicsConfig {
        latency_ms: 5.0,
        ..PhysicsConfig::default()
    };
    let mut robot = SimRobot::new(&a1(), config);
    for _ in 0..5 {
        robot.step_low_cmd(&torque_command(0.0));
    }
    let mut applied = Vec::new();
    for _ in 0..5 {
        robot.step_low_cmd(&torque_command(2.0));
        applied.push(robot.joint_torques()[0]);
    }
    eprintln!("torque on joint 0 after the step: {applied:?}");
    let expected = [0.0, 0.0, 1.0, 2.0, 2.0];
    for (got, want) in applied.iter().zip(expected) {
        assert!(
            (got - want).abs() < 1e-9,
            "{applied:?} against {expected:?}"
        );
    }
    // No delay: the same step applies it.
    let mut robot = SimRobot::new(&a1(), PhysicsConfig::default());
    robot.step_low_cmd(&torque_command(2.0));
    assert_eq!(robot.joint_torques()[0], 2.0);
}

/// Standing still, the feet carry the whole weight: with 2 kg strapped on, 2 kg x 9.81 more,
/// and a payload forward of the centre moves load onto the front feet.
#[test]
fn a_payload_weighs_what_it_masses() {
    let model = a1();
    let stand = |payload_kg: f64, offset: [f64; 3]| {
        let mut robot = SimRobot::new(
            &model,
            PhysicsConfig {
                payload_kg,
                payload_offset_m: offset,
                ..PhysicsConfig::default()
            },
        );
        robot.settle_in_default_pose(1.5);
        // Averaged over 50 steps: single-step contact impulses ripple.
        let mut sum = [0.0; 4];
        for _ in 0..50 {
            robot.settle_in_default_pose(0.002);
            for (s, f) in sum.iter_mut().zip(robot.foot_forces_n()) {
                *s += f / 50.0;
            }
        }
        sum
    };
    let bare = stand(0.0, [0.0; 3]);
    let loaded = stand(2.0, [0.15, 0.0, 0.05]);
    let weight = |f: [f64; 4]| f.iter().sum::<f64>();
    let g = 9.81;
    let expected_bare = model.total_mass_kg() * g;
    eprintln!(
        "feet carry {:.1} N bare ({expected_bare:.1} N expected), {:.1} N loaded; front share {:.3} -> {:.3}",
        weight(bare),
        weight(loaded),
        (bare[0] + bare[1]) / weight(bare),
        (loaded[0] + loaded[1]) / weight(loaded)
    );
    assert!((weight(bare) - expected_bare).abs() < 0.03 * expected_bare);
    let extra = weight(loaded) - weight(bare);
    assert!(
        (extra - 2.0 * g).abs() < 0.2 * 2.0 * g,
        "extra {extra:.1} N"
    );
    assert!(
        (loaded[0] + loaded[1]) / weight(loaded) > (bare[0] + bare[1]) / weight(bare) + 0.02,
        "a forward payload must load the front feet"
    );
}

fn only(errors: SensorErrors) -> SensorErrors {
    SensorErrors {
        ideal: false,
        ..errors
    }
}

#[test]
fn encoders_read_in_steps_and_foot_sensors_saturate() {
    let model = a1();
    let mut robot = SimRobot::new(&model, PhysicsConfig::default());
    robot.settle_in_default_pose(1.0);
    let step = 0.001;
    let errors = only(SensorErrors {
        encoder_step_rad: step,
        foot_force_max_n: 20.0,
        ..SensorErrors::NONE
    });
    let mut sensors = Sensors::with_errors(SensorNoise::NONE, errors, ChaCha8Rng::seed_from_u64(3));
    let s = sensors.low_state(&robot);
    for q in s.q_rad {
        let k = q as f64 / step;
        assert!(
            (k - k.round()).abs() < 0.01,
            "{q} is not a multiple of {step}"
        );
    }
    // About 30 N per foot at rest: every reading stops at 20.
    let truth = robot.foot_forces_n();
    assert!(truth.iter().all(|f| *f > 22.0), "{truth:?}");
    assert!(
        s.foot_force_n.iter().all(|f| *f == 20.0),
        "{:?}",
        s.foot_force_n
    );
}

/// The filter's roll and pitch carry a run's constant bias (spread as stated over runs), and
/// its yaw drifts at a constant rate: twice the error after twice the time.
#[test]
fn orientation_errors_are_biased_per_run_and_yaw_drifts() {
    let model = a1();
    let mut robot = SimRobot::new(&model, PhysicsConfig::default());
    robot.settle_in_default_pose(0.5);
    let truth = robot.base().orientation.euler_angles();
    let sigma = 0.05;
    let mut abs_roll_err = 0.0;
    let runs = 40;
    for seed in 0..runs {
        let errors = only(SensorErrors {
            roll_pitch_bias_rad: sigma,
            ..SensorErrors::NONE
        });
        let mut sensors =
            Sensors::with_errors(SensorNoise::NONE, errors, ChaCha8Rng::seed_from_u64(seed));
        let s = sensors.low_state(&robot);
        abs_roll_err += (s.imu_rpy_rad[0] as f64 - truth.0).abs() / runs as f64;
        // The quaternion says what the angles say.
        let [w, x, y, z] = s.imu_quat_wxyz.map(|v| v as f64);
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let (r, p, yaw) = q.euler_angles();
        for (a, b) in [
            (r, s.imu_rpy_rad[0]),
            (p, s.imu_rpy_rad[1]),
            (yaw, s.imu_rpy_rad[2]),
        ] {
            assert!(
                (a - b as f64).abs() < 1e-5,
                "quaternion and angles disagree"
            );
        }
    }
    // E|N(0, sigma)| = sigma sqrt(2 / pi) = 0.040 for sigma 0.05.
    eprintln!("mean |roll error| over {runs} runs: {abs_roll_err:.4} rad (0.040 expected)");
    assert!((0.025..0.055).contains(&abs_roll_err), "{abs_roll_err}");

    let errors = only(SensorErrors {
        yaw_drift_rad_s: 0.01,
        ..SensorErrors::NONE
    });
    let mut sensors = Sensors::with_errors(SensorNoise::NONE, errors, ChaCha8Rng::seed_from_u64(9));
    let yaw_error = |robot: &SimRobot, sensors: &mut Sensors| {
        let s = sensors.low_state(robot);
        s.imu_rpy_rad[2] as f64 - robot.base().orientation.euler_angles().2
    };
    let (t1, e1) = (robot.time_s(), yaw_error(&robot, &mut sensors));
    robot.settle_in_default_pose(t1);
    let (t2, e2) = (robot.time_s(), yaw_error(&robot, &mut sensors));
    eprintln!("yaw error {e1:.5} rad at {t1:.2} s, {e2:.5} rad at {t2:.2} s");
    assert!(e1.abs() > 1e-4, "no yaw drift");
    assert!((e2 / e1 - t2 / t1).abs() < 0.02, "{e1} {e2}");
}

#[test]
fn hard_draws_inside_its_ranges_and_repeats_with_its_seed() {
    use sim::condition::{HARD_FRICTION, HARD_LATENCY_MS, HARD_PAYLOAD_KG, HARD_STRENGTH};
    let inside = |v: f64, (lo, hi): (f64, f64)| (lo..=hi).contains(&v);
    let draws: Vec<_> = (0..200u64).map(|s| Condition::Hard.trial(s)).collect();
    for d in &draws {
        let p = &d.physics;
        assert!(inside(p.ground_friction, HARD_FRICTION));
        assert!(inside(p.payload_kg, HARD_PAYLOAD_KG));
        assert!(inside(p.actuator.strength, HARD_STRENGTH));
        assert!(inside(p.latency_ms, HARD_LATENCY_MS));
        assert!(!p.actuator.ideal && !d.sensor_errors.ideal);
    }
    // The draws spread over the ranges rather than sitting at one value.
    let (lo, hi) = draws
        .iter()
        .map(|d| d.physics.ground_friction)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), f| {
            (a.min(f), b.max(f))
        });
    assert!(lo < 0.6 && hi > 1.15, "friction {lo}..{hi}");
    assert_eq!(Condition::Hard.trial(17), Condition::Hard.trial(17));
    // A condition that draws nothing gives every trial the same robot.
    assert_eq!(Condition::Payload.trial(1), Condition::Payload.trial(2));
    assert!(Condition::Ideal.trial(1).physics.actuator.ideal);
}
