//! The model-based controller walks the simulated A1.

use std::path::Path;

use ipc_types::VelocityCommand;
use locomotion::mpc::{ModelBased, ModelBasedConfig};
use locomotion::Controller;
use rand::SeedableRng;
use robot_model::RobotModel;
use sim::sensors::{SensorNoise, Sensors};
use sim::{MotorCommand, PhysicsConfig, SimRobot};

mod common;
use common::a1;

struct Run {
    mean_vx: f64,
    mean_vy: f64,
    mean_wz: f64,
    /// The controller's own body-velocity estimate, averaged like the truth.
    mean_est_vx: f64,
    mean_est_vy: f64,
    fell: bool,
    drift_m: f64,
    /// Largest |roll| or |pitch| after the first 2 s.
    max_tilt_rad: f64,
}

/// Builds the controller a walk runs.
type MakeController = fn(&RobotModel) -> Box<dyn Controller>;

fn model_based(model: &RobotModel) -> Box<dyn Controller> {
    Box::new(ModelBased::new(model, ModelBasedConfig::default()))
}

fn walk(cmd: [f32; 3], seconds: f64, seed: u64, verbose: bool) -> Run {
    walk_with(model_based, cmd, seconds, seed, verbose)
}

fn walk_with(make: MakeController, cmd: [f32; 3], seconds: f64, seed: u64, verbose: bool) -> Run {
    let model = a1();
    let mut robot = SimRobot::new(&model, PhysicsConfig::default());
    let mut sensors = Sensors::new(
        SensorNoise::default(),
        rand_chacha::ChaCha8Rng::seed_from_u64(seed),
    );
    let mut ctrl = make(&model);
    let dt = robot.config().dt_s;
    let q0 = model.default_pose;
    let hold: [MotorCommand; 12] = core::array::from_fn(|i| MotorCommand::hold(q0[i], 20.0, 0.5));
    for _ in 0..250 {
        robot.step(&hold);
    }
    let command = VelocityCommand {
        vx_m_s: cmd[0],
        vy_m_s: cmd[1],
        wz_rad_s: cmd[2],
        ..Default::default()
    };
    let steps = (seconds / dt) as usize;
    let start = robot.base();
    let mut fell = false;
    let (mut sum_vx, mut sum_vy, mut sum_wz, mut n) = (0.0, 0.0, 0.0, 0);
    let (mut est_vx, mut est_vy) = (0.0, 0.0);
    let mut max_tilt_rad: f64 = 0.0;
    for i in 0..steps {
        let state = sensors.low_state(&robot);
        let low = ctrl.step(&state, &command, None, dt);
        let cmds = MotorCommand::from_low_cmd(&low).expect("finite command");
        robot.step(&cmds);
        let b = robot.base();
        if robot.non_foot_contact() || b.position_m.z < 0.15 {
            fell = true;
            if verbose {
                eprintln!("fell at t {:.2}: z {:.3}", robot.time_s(), b.position_m.z);
            }
            break;
        }
        if i as f64 * dt > 2.0 {
            let v_body = b.orientation.inverse() * b.linear_velocity_world_m_s;
            sum_vx += v_body.x;
            sum_vy += v_body.y;
            sum_wz += b.angular_velocity_world_rad_s.z;
            let est = ctrl.base_velocity();
            est_vx += est[0];
            est_vy += est[1];
            n += 1;
            let (roll, pitch, _) = b.orientation.euler_angles();
            max_tilt_rad = max_tilt_rad.max(roll.abs()).max(pitch.abs());
        }
        if verbose && i % 250 == 0 {
            let (r, p, y) = b.orientation.euler_angles();
            eprintln!(
                "t {:.1} pos ({:.2},{:.2},{:.3}) rpy ({r:.2},{p:.2},{y:.2}) v {:?} est {:?}",
                robot.time_s(),
                b.position_m.x,
                b.position_m.y,
                b.position_m.z,
                (b.orientation.inverse() * b.linear_velocity_world_m_s)
                    .map(|v| (v * 100.0).round() / 100.0)
                    .as_slice(),
                ctrl.base_velocity().map(|v| (v * 100.0).round() / 100.0)
            );
        }
    }
    let n = n.max(1) as f64;
    let end = robot.base();
    // Drift: distance from the straight line the command asks for (forward and sideways only).
    let heading = start.orientation * nalgebra::Vector3::new(cmd[0] as f64, cmd[1] as f64, 0.0);
    let d = end.position_m - start.position_m;
    let drift_m = if heading.norm() > 1e-6 {
        (d - heading.normalize() * d.dot(&heading.normalize()))
            .xy()
            .norm()
    } else {
        d.xy().norm()
    };
    Run {
        mean_vx: sum_vx / n,
        mean_vy: sum_vy / n,
        mean_wz: sum_wz / n,
        mean_est_vx: est_vx / n,
        mean_est_vy: est_vy / n,
        fell,
        drift_m,
        max_tilt_rad,
    }
}

fn assert_tracks(cmd: [f32; 3], seeds: &[u64]) {
    assert_tracks_with(model_based, cmd, seeds)
}

fn assert_tracks_with(make: MakeController, cmd: [f32; 3], seeds: &[u64]) {
    for &seed in seeds {
        let r = walk_with(make, cmd, 10.0, seed, false);
        eprintln!(
            "cmd {cmd:?} seed {seed}: vx {:.3} vy {:.3} wz {:.3} drift {:.2} m, estimated vx {:.3} vy {:.3}",
            r.mean_vx, r.mean_vy, r.mean_wz, r.drift_m, r.mean_est_vx, r.mean_est_vy
        );
        assert!(!r.fell, "cmd {cmd:?} seed {seed}: fell");
        for (got, want, what) in [
            (r.mean_vx, cmd[0], "vx"),
            (r.mean_vy, cmd[1], "vy"),
            (r.mean_wz, cmd[2], "wz"),
        ] {
            if want != 0.0 {
                let err = (got - want as f64).abs() / (want as f64).abs();
                assert!(
                    err < 0.10,
                    "cmd {cmd:?} seed {seed}: mean {what} {got:.3}, {:.0}% off",
                    err * 100.0
                );
            } else {
                // What the command leaves at zero stays near it: a robot that circles or
                // crabs at the asked speed is not walking straight (a 10% slip of the
                // planar speed, at least 0.05 m/s; 0.1 rad/s of yaw).
                let planar = (cmd[0] as f64).hypot(cmd[1] as f64);
                let bound = if what == "wz" {
                    0.1
                } else {
                    (0.1 * planar).max(0.05)
                };
                assert!(
                    got.abs() < bound,
                    "cmd {cmd:?} seed {seed}: mean {what} {got:.3} unasked (bound {bound})"
                );
            }
        }
        // Localisation dead-reckons on the estimate between scans: a speed read 20% low
        // (feet in the trot's flight phase counted as standing) left AMCL metres behind.
        for (est, truth, want, what) in [
            (r.mean_est_vx, r.mean_vx, cmd[0], "vx"),
            (r.mean_est_vy, r.mean_vy, cmd[1], "vy"),
        ] {
            if want != 0.0 {
                let err = (est - truth).abs() / truth.abs();
                assert!(
                    err < 0.10,
                    "cmd {cmd:?} seed {seed}: estimated {what} {est:.3} against {truth:.3}"
                );
            }
        }
    }
}

#[test]
fn walks_forward_at_half_a_metre_per_second() {
    assert_tracks([0.5, 0.0, 0.0], &[1, 2, 3]);
}

#[test]
fn walks_forward_at_one_metre_per_second() {
    assert_tracks([1.0, 0.0, 0.0], &[4]);
}

/// A 0.5 m/s trot on the realistic actuators (joint friction, the torque-speed envelope, the
/// rotor), settled in the default pose, one control step at a time.
struct RealisticTrot {
    robot: SimRobot,
    sensors: Sensors,
    ctrl: ModelBased,
    command: VelocityCommand,
    dt: f64,
}

impl RealisticTrot {
    fn new(config: ModelBasedConfig, seed: u64) -> Self {
        let model = a1();
        let trial = sim::Condition::Actuator.trial(seed);
        let mut robot = SimRobot::new(&model, trial.physics);
        let sensors = Sensors::new(
            SensorNoise::default(),
            rand_chacha::ChaCha8Rng::seed_from_u64(seed),
        );
        let ctrl = ModelBased::new(&model, config);
        let dt = robot.config().dt_s;
        robot.settle_in_default_pose(0.5);
        let command = VelocityCommand {
            vx_m_s: 0.5,
            ..Default::default()
        };
        Self {
            robot,
            sensors,
            ctrl,
            command,
            dt,
        }
    }

    fn step(&mut self) {
        let s = self.sensors.low_state(&self.robot);
        let cmd = self.ctrl.step(&s, &self.command, None, self.dt);
        self.robot.step_low_cmd(&cmd);
    }
}

/// Mean and largest |pitch| of a 6 s trot at 0.5 m/s on the realistic actuators (joint
/// friction, the torque-speed envelope, the rotor), measured after the first 3 s.
fn pitch_on_realistic_actuators(config: ModelBasedConfig) -> (f64, f64) {
    let mut trot = RealisticTrot::new(config, 1);
    let dt = trot.dt;
    let (mut sum, mut n, mut peak) = (0.0, 0, 0.0f64);
    for i in 0..(6.0 / dt) as usize {
        trot.step();
        assert!(
            !trot.robot.non_foot_contact(),
            "fell at {:.2} s",
            i as f64 * dt
        );
        if i as f64 * dt > 3.0 {
            let (_, pitch, _) = trot.robot.base().orientation.euler_angles();
            sum += pitch;
            n += 1;
            peak = peak.max(pitch.abs());
        }
    }
    (sum / n as f64, peak)
}

#[test]
fn walks_level_on_the_realistic_actuators() {
    // The joints' friction leaves the stance legs short of the QP's forces; without the roll
    // and pitch integral the trunk walked 0.085 rad nose-down.
    let (mean, peak) = pitch_on_realistic_actuators(ModelBasedConfig::default());
    let (mean_without, _) = pitch_on_realistic_actuators(ModelBasedConfig {
        ki_height_roll_pitch: [0.0; 3],
        ..ModelBasedConfig::default()
    });
    eprintln!("pitch on the realistic actuators: mean {mean:+.3} rad (peak {peak:.3}); without the integral {mean_without:+.3}");
    assert!(mean.abs() < 0.02, "mean pitch {mean:+.3} rad");
    assert!(peak < 0.06, "peak pitch {peak:.3} rad");
    assert!(mean_without > 0.05, "the friction no longer pitches the trot ({mean_without:+.3}): the test no longer shows the integral's work");
}

#[test]
fn walks_sideways_both_ways() {
    assert_tracks([0.0, 0.3, 0.0], &[5]);
    assert_tracks([0.0, -0.3, 0.0], &[6]);
}

#[test]
fn turns_in_place_and_while_walking() {
    assert_tracks([0.0, 0.0, 1.0], &[7]);
    assert_tracks([0.0, 0.0, -1.0], &[8]);
    assert_tracks([0.3, 0.0, -1.0], &[9]);
}

#[test]
fn stays_level_while_turning_at_walking_speed() {
    // Turning through every heading: the roll and pitch gains differ, and when they acted about
    // the world's axes instead of the trunk's the robot rocked up to 0.44 rad facing north.
    let r = walk([0.5, 0.0, 0.3], 12.0, 11, false);
    eprintln!(
        "0.5 m/s turning 0.3 rad/s: wz {:.3}, largest tilt {:.3} rad",
        r.mean_wz, r.max_tilt_rad
    );
    assert!(!r.fell);
    assert!(r.max_tilt_rad < 0.12, "rocked {:.3} rad", r.max_tilt_rad);
}

#[test]
fn stands_still_on_a_zero_command() {
    let r = walk([0.0, 0.0, 0.0], 10.0, 10, false);
    eprintln!(
        "zero command: vx {:.3} vy {:.3} wz {:.3}, moved {:.3} m",
        r.mean_vx, r.mean_vy, r.mean_wz, r.drift_m
    );
    assert!(!r.fell);
    assert!(r.mean_vx.abs() < 0.02 && r.mean_vy.abs() < 0.02 && r.mean_wz.abs() < 0.02);
    assert!(r.drift_m < 0.15, "moved {} m standing", r.drift_m);
}

#[test]
fn the_trot_clock_follows_the_feet_another_controller_puts_down() {
    let model = a1();
    let mut robot = SimRobot::new(&model, PhysicsConfig::default());
    robot.settle_in_default_pose(0.5);
    let mut sensors = Sensors::new(
        SensorNoise::default(),
        rand_chacha::ChaCha8Rng::seed_from_u64(3),
    );
    let mut ctrl = ModelBased::new(&model, ModelBasedConfig::default());
    let dt = robot.config().dt_s;
    let walk = VelocityCommand {
        vx_m_s: 0.4,
        ..Default::default()
    };
    // Walk until the gait runs, then stop at the middle of a half cycle (period 0.2 s).
    let mut steps = 0;
    while ctrl.scheduled_stance() == [true; 4] || steps < 1000 {
        let s = sensors.low_state(&robot);
        let low = ctrl.step(&s, &walk, None, dt);
        robot.step_low_cmd(&low);
        steps += 1;
        assert!(steps < 5000, "the trot never started");
    }
    let mut mid = 0;
    while mid < 200 {
        let st = ctrl.scheduled_stance();
        let s = sensors.low_state(&robot);
        let low = ctrl.step(&s, &walk, None, dt);
        robot.step_low_cmd(&low);
        mid += 1;
        // 25 steps (50 ms) into a half cycle of 50 steps: the stance set just changed 25 ago.
        if st != ctrl.scheduled_stance() {
            for _ in 0..25 {
                let s = sensors.low_state(&robot);
                let low = ctrl.step(&s, &walk, None, dt);
                robot.step_low_cmd(&low);
            }
            break;
        }
    }
    let now = ctrl.scheduled_stance();
    assert!(
        now[0] == now[3] && now[1] == now[2] && now[0] != now[1],
        "{now:?}"
    );
    // The feet say the same pair: nothing changes.
    ctrl.follow_contacts(now);
    assert_eq!(ctrl.scheduled_stance(), now);
    // The feet say the other pair is down: the schedule moves on half a period.
    let other = now.map(|b| !b);
    ctrl.follow_contacts(other);
    assert_eq!(ctrl.scheduled_stance(), other);
    // All four down (no trot to follow): nothing changes.
    ctrl.follow_contacts([true; 4]);
    assert_eq!(ctrl.scheduled_stance(), other);
}

/// The learned controller that ships (`config/models/policy.safetensors`, made by `train
/// policy`: `policy.json` beside it says how), through the same walks as the locomotion process
/// runs it (`--controller learned --policy FILE`: the policy inside `TrackingTrim`, the
/// integral action on its command from leg odometry and the gyroscope; no force estimate,
/// nothing pushes here).
mod learned {
    use super::*;
    use locomotion::policy::LearnedPolicy;
    use locomotion::trim::{TrackingTrim, TrackingTrimConfig};

    /// `LEARNED_POLICY=FILE` puts another policy file (a checkpoint's, through `train
    /// checkpoint-weights`) through these walks; the default is the shipped one.
    pub(super) fn policy_alone(model: &RobotModel) -> Box<dyn Controller> {
        let path = std::env::var_os("LEARNED_POLICY")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| {
                Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/models/policy.safetensors")
            });
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        Box::new(LearnedPolicy::from_safetensors(&bytes, model.default_pose).unwrap())
    }

    /// What `locomotion --controller learned` walks with.
    fn learned(model: &RobotModel) -> Box<dyn Controller> {
        Box::new(TrackingTrim::new(
            policy_alone(model),
            model,
            TrackingTrimConfig::default(),
        ))
    }

    /// The floor under every command, for the policy alone (no trim): it stays up on each
    /// command of the walking tests and goes the way each asks, at a quarter of the asked
    /// speed or more (the shipped policy, learned-v18 at 5,300: 0.53 to 1.16 of it;
    /// learned-v15 before it 0.475 to 1.04), and at 0.5 m/s forward it keeps within 25% of the
    /// pace (0.567-0.568 m/s).
    #[test]
    fn the_policy_alone_stays_up_on_every_walking_command_and_goes_the_way_it_is_asked() {
        for (cmd, seed) in [
            ([0.5, 0.0, 0.0], 1),
            ([0.5, 0.0, 0.0], 2),
            ([0.5, 0.0, 0.0], 3),
            ([0.0, 0.3, 0.0], 5),
            ([0.0, -0.3, 0.0], 6),
            ([0.0, 0.0, 1.0], 7),
            ([0.0, 0.0, -1.0], 8),
            ([0.3, 0.0, -1.0], 9),
            ([0.0, 0.0, 0.0], 10),
        ] {
            let r = walk_with(policy_alone, cmd, 10.0, seed, false);
            eprintln!(
                "cmd {cmd:?} seed {seed}: vx {:.3} vy {:.3} wz {:.3} drift {:.2} m",
                r.mean_vx, r.mean_vy, r.mean_wz, r.drift_m
            );
            assert!(!r.fell, "cmd {cmd:?} seed {seed}: fell");
            for (asked, got) in cmd.iter().zip([r.mean_vx, r.mean_vy, r.mean_wz]) {
                let asked = *asked as f64;
                if asked != 0.0 {
                    assert!(
                        got / asked >= 0.25,
                        "cmd {cmd:?} seed {seed}: {got:.3} of {asked}"
                    );
                }
            }
            if cmd[0] == 0.5 {
                let err = (r.mean_vx - 0.5).abs() / 0.5;
                assert!(err < 0.25, "seed {seed}: mean vx {:.3}", r.mean_vx);
            }
        }
    }

    #[test]
    fn walks_forward_at_half_a_metre_per_second() {
        assert_tracks_with(learned, [0.5, 0.0, 0.0], &[1, 2, 3]);
    }

    #[test]
    fn walks_sideways_both_ways() {
        assert_tracks_with(learned, [0.0, 0.3, 0.0], &[5]);
        assert_tracks_with(learned, [0.0, -0.3, 0.0], &[6]);
    }

    #[test]
    fn turns_in_place_and_while_walking() {
        assert_tracks_with(learned, [0.0, 0.0, 1.0], &[7]);
        assert_tracks_with(learned, [0.0, 0.0, -1.0], &[8]);
        assert_tracks_with(learned, [0.3, 0.0, -1.0], &[9]);
    }

    #[test]
    fn stands_still_on_a_zero_command() {
        let r = walk_with(learned, [0.0, 0.0, 0.0], 10.0, 10, false);
        eprintln!(
            "zero command: vx {:.3} vy {:.3} wz {:.3}, moved {:.3} m",
            r.mean_vx, r.mean_vy, r.mean_wz, r.drift_m
        );
        assert!(!r.fell);
        assert!(r.mean_vx.abs() < 0.05 && r.mean_vy.abs() < 0.05 && r.mean_wz.abs() < 0.05);
        assert!(r.drift_m < 0.5, "moved {} m standing", r.drift_m);
    }

    /// The walking tests' bar for the policy by itself (the paper's controller, no trim):
    /// not met by any policy trained here yet (issue 8).
    mod policy_alone {
        use super::super::*;
        use super::policy_alone;

        #[test]
        #[ignore = "not yet (issue 8): learned-v18 alone walks 0.568 m/s when asked 0.5 (three seeds; learned-v15 0.52)"]
        fn walks_forward_at_half_a_metre_per_second() {
            assert_tracks_with(policy_alone, [0.5, 0.0, 0.0], &[1, 2, 3]);
        }

        #[test]
        #[ignore = "not yet (issue 8): learned-v18 alone crabs 0.256 and -0.250 of +-0.3 m/s, yawing 0.06 and -0.12 rad/s"]
        fn walks_sideways_both_ways() {
            assert_tracks_with(policy_alone, [0.0, 0.3, 0.0], &[5]);
            assert_tracks_with(policy_alone, [0.0, -0.3, 0.0], &[6]);
        }

        #[test]
        #[ignore = "not yet (issue 8): learned-v18 alone turns in place at 0.532 and -0.626 of +-1 rad/s"]
        fn turns_in_place_and_while_walking() {
            assert_tracks_with(policy_alone, [0.0, 0.0, 1.0], &[7]);
            assert_tracks_with(policy_alone, [0.0, 0.0, -1.0], &[8]);
            assert_tracks_with(policy_alone, [0.3, 0.0, -1.0], &[9]);
        }
    }
}

/// Largest push-recovery level over a 0.5 m/s trot on the realistic actuators, and the share
/// of its steps with any recovery at all, from 1 s to 4 s; then the level reached while a
/// sideways push `push_n` acts on the trunk from 4 s for 0.3 s, the largest |roll| or
/// |pitch| from then on, and whether it fell.
fn recovery_levels(config: ModelBasedConfig, push_n: f64) -> (f64, f64, f64, f64, bool) {
    let mut trot = RealisticTrot::new(config, 2);
    let dt = trot.dt;
    let (mut walking_peak, mut engaged, mut walking_steps, mut pushed_peak) =
        (0.0f64, 0, 0, 0.0f64);
    let mut fell = false;
    let mut pushed_tilt = 0.0f64;
    for i in 0..(6.0 / dt) as usize {
        let t = i as f64 * dt;
        let push = (4.0..4.3).contains(&t);
        trot.robot.set_external_force(nalgebra::Vector3::new(
            0.0,
            if push { push_n } else { 0.0 },
            0.0,
        ));
        trot.step();
        fell |= trot.robot.non_foot_contact();
        let level = trot.ctrl.recovery_level();
        assert!((0.0..=1.0).contains(&level), "level {level}");
        if (1.0..4.0).contains(&t) {
            walking_peak = walking_peak.max(level);
            engaged += (level > 0.0) as usize;
            walking_steps += 1;
        } else if t >= 4.0 {
            pushed_peak = pushed_peak.max(level);
            let (roll, pitch, _) = trot.robot.base().orientation.euler_angles();
            pushed_tilt = pushed_tilt.max(roll.abs()).max(pitch.abs());
        }
    }
    (
        walking_peak,
        engaged as f64 / walking_steps as f64,
        pushed_peak,
        pushed_tilt,
        fell,
    )
}

#[test]
fn push_recovery_stays_out_of_a_plain_trot_and_answers_a_push() {
    // The trot's own velocity estimate swings by 0.3 m/s within a stride: before the error
    // was low-passed it held the recovery at 0.8 through every walk, the stiff gains always
    // on (which falls in the guided walk's turns).
    // The preset that held pushes best (not shipped: it fell in guided walks).
    let with_recovery = ModelBasedConfig {
        recovery: locomotion::mpc::PushRecoveryConfig::STIFFEN_AND_STEP,
        ..ModelBasedConfig::default()
    };
    let (walking_peak, engaged, pushed_peak, tilt, fell) = recovery_levels(with_recovery, 90.0);
    eprintln!(
        "push recovery: walking peak {walking_peak:.2}, engaged {:.1}% of the walk; \
         under a 90 N sideways push {pushed_peak:.2}, fell {fell}",
        100.0 * engaged
    );
    assert!(
        walking_peak < 0.5,
        "a plain trot called a push: level {walking_peak:.2}"
    );
    assert!(
        engaged < 0.05,
        "recovery engaged in {:.1}% of a plain trot",
        100.0 * engaged
    );
    assert!(
        pushed_peak > 0.9,
        "a 90 N push reached level {pushed_peak:.2}"
    );
    assert!(!fell, "fell under a 90 N push with the recovery");
    // Switched off, the level never leaves zero, push or not.
    let off = ModelBasedConfig {
        recovery: locomotion::mpc::PushRecoveryConfig::OFF,
        ..ModelBasedConfig::default()
    };
    let (peak, _, pushed, tilt_off, fell_off) = recovery_levels(off, 90.0);
    eprintln!("peak tilt under the push: {tilt:.3} rad with the recovery, {tilt_off:.3} without (fell {fell_off})");
    assert_eq!((peak, pushed), (0.0, 0.0));
    assert!(
        tilt < 0.7 * tilt_off,
        "the recovery held the push to {tilt:.3} rad of tilt, {tilt_off:.3} without it"
    );
}
