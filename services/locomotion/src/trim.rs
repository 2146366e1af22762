//! Integral action around a controller that under-tracks its commands.
//!
//! The learned policies answer a command with a steady fraction of it (the shipped one turns in
//! place at 0.48 of 1 rad/s and crabs at 0.79 of 0.3 m/s, docs/locomotion.md), yet answer larger commands
//! with more (2 rad/s asked: 1.04 turned). [`TrackingTrim`] closes that loop the way a servo
//! does: it adds to each axis of the command the integral of what the robot falls short by, so
//! the command the inner controller sees settles where the robot does what was asked. Yaw rate
//! comes from the IMU's gyroscope; planar velocity from the stance legs' kinematics
//! ([`StateEstimator`]'s contact-gated odometry), not from the policy's own velocity
//! estimator, which reads sideways walking 15-27% off (docs/locomotion.md). Not the paper's: its policy
//! sees the command as given.

use ipc_runtime::config::{check_range, Invalid};
use ipc_types::{ForceEstimate, LowCmd, LowState, VelocityCommand};
use robot_model::RobotModel;

use crate::estimator::StateEstimator;
use crate::Controller;

/// The trim's gains and limits: `[tracking_trim]` of `locomotion --config FILE`
/// (config/locomotion.toml), every field optional, the defaults these.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingTrimConfig {
    /// Integral gain on the planar velocity error (1/s: m/s of trim per second per m/s short).
    pub linear_gain_per_s: f64,
    /// Integral gain on the yaw-rate error (1/s).
    pub yaw_gain_per_s: f64,
    /// The most the trim adds to vx or vy.
    pub max_linear_trim_m_s: f64,
    /// The most the trim adds to wz (the shipped policy needs ~1 rad/s more to turn at 1).
    pub max_yaw_trim_rad_s: f64,
    /// The most the trim adds to vx or vy while the command leaves that axis at zero (it
    /// then only nulls a crab or a slip, and must not steer the robot against a push).
    pub max_unasked_linear_trim_m_s: f64,
    /// The same for wz.
    pub max_unasked_yaw_trim_rad_s: f64,
    /// A planar error beyond this is a disturbance (a push, a tug on the leash), not a
    /// shortfall: the trim holds while it lasts rather than fight it. Measured: integrating
    /// every error, the shipped policies fell in 0.175-0.18 of 200 push trials, not 0.07-0.125.
    pub linear_band_m_s: f64,
    /// The same for the yaw rate.
    pub yaw_band_rad_s: f64,
    /// After an error beyond its band the whole trim holds this long more: the recovery from
    /// a push (the robot decelerating back through the bands) is not a shortfall either.
    pub hold_after_disturbance_s: f64,
    /// An error beyond its band for longer than this is a shortfall after all (a push or a
    /// tug lasts 0.25-0.5 s; a policy that turns at 0.45 of what it is asked does so for good),
    /// and the trim integrates it.
    pub longest_disturbance_s: f64,
    /// The bands judge the error low-passed over this time constant, so the trot's
    /// stride-to-stride swing in the readings does not switch the integration on and off.
    pub band_filter_s: f64,
}

impl Default for TrackingTrimConfig {
    fn default() -> Self {
        // A time constant near 1 s for a policy that answers with half the command: well
        // under the 2 s the walking tests leave before they measure, and slow against the
        // gait (a trot cycle is ~0.4 s), so the trim follows the mean, not each stride.
        Self {
            linear_gain_per_s: 2.0,
            yaw_gain_per_s: 2.0,
            max_linear_trim_m_s: 0.3,
            max_yaw_trim_rad_s: 1.5,
            max_unasked_linear_trim_m_s: 0.15,
            max_unasked_yaw_trim_rad_s: 0.3,
            linear_band_m_s: 0.15,
            yaw_band_rad_s: 1.0,
            band_filter_s: 0.2,
            hold_after_disturbance_s: 1.0,
            longest_disturbance_s: 1.5,
        }
    }
}

impl TrackingTrimConfig {
    /// Range checks, keys prefixed with `prefix` (`tracking_trim.`).
    pub fn validate(&self, prefix: &str, problems: &mut Vec<Invalid>) {
        let key = |k: &str| format!("{prefix}{k}");
        check_range(
            problems,
            key("linear_gain_per_s"),
            self.linear_gain_per_s,
            0.0,
            20.0,
        );
        check_range(
            problems,
            key("yaw_gain_per_s"),
            self.yaw_gain_per_s,
            0.0,
            20.0,
        );
        for (k, v) in [
            ("max_linear_trim_m_s", self.max_linear_trim_m_s),
            (
                "max_unasked_linear_trim_m_s",
                self.max_unasked_linear_trim_m_s,
            ),
        ] {
            check_range(problems, key(k), v, 0.0, 2.0);
        }
        for (k, v) in [
            ("max_yaw_trim_rad_s", self.max_yaw_trim_rad_s),
            (
                "max_unasked_yaw_trim_rad_s",
                self.max_unasked_yaw_trim_rad_s,
            ),
        ] {
            check_range(problems, key(k), v, 0.0, 4.0);
        }
        // A band may be `inf` (never hold); it may not be NaN or negative.
        for (k, v) in [
            ("linear_band_m_s", self.linear_band_m_s),
            ("yaw_band_rad_s", self.yaw_band_rad_s),
        ] {
            if v.is_nan() || v <= 0.0 {
                problems.push(Invalid::new(
                    key(k),
                    format!("{v} must be above 0 (inf: no band)"),
                ));
            }
        }
        check_range(
            problems,
            key("hold_after_disturbance_s"),
            self.hold_after_disturbance_s,
            0.0,
            10.0,
        );
        check_range(
            problems,
            key("band_filter_s"),
            self.band_filter_s,
            0.001,
            5.0,
        );
    }
}

/// Where the trim reads the planar velocity it servoes.
pub enum PlanarVelocity {
    /// The stance legs' kinematics fused with the accelerometer (contact-gated odometry).
    LegOdometry(Box<StateEstimator>),
    /// The inner controller's own `base_velocity()`.
    Inner,
}

/// A controller with [`TrackingTrimConfig`]'s integral action on its command.
pub struct TrackingTrim<C: Controller + ?Sized = dyn Controller> {
    inner: Box<C>,
    config: TrackingTrimConfig,
    source: PlanarVelocity,
    /// The planar velocity last measured, body frame (what `base_velocity` reports).
    planar: [f64; 3],
    /// What is added to (vx, vy, wz).
    trim: [f64; 3],
    /// The command the trim was built for, per axis.
    last_asked: [f64; 3],
    /// The error, low-passed over `band_filter_s`.
    filtered_error: [f64; 3],
    /// Seconds the trim still holds after the last error beyond its band.
    holding_s: f64,
    /// Seconds the error has been beyond its band without a break.
    disturbed_s: f64,
    /// Steps whose measurement was not finite (the trim held, the command passed as asked).
    pub skipped_steps: u64,
    /// Steps the trim held for a disturbance (or the hold after one).
    pub held_steps: u64,
}

/// Below this an axis of the command counts as not asked (m/s or rad/s).
const UNASKED: f64 = 1e-3;

impl<C: Controller + ?Sized> TrackingTrim<C> {
    /// The trim on leg odometry and the gyroscope, as the locomotion process runs it.
    pub fn new(inner: Box<C>, model: &RobotModel, config: TrackingTrimConfig) -> Self {
        Self::with_source(
            inner,
            PlanarVelocity::LegOdometry(Box::new(StateEstimator::new(model))),
            config,
        )
    }

    pub fn with_source(inner: Box<C>, source: PlanarVelocity, config: TrackingTrimConfig) -> Self {
        Self {
            inner,
            config,
            source,
            planar: [0.0; 3],
            trim: [0.0; 3],
            last_asked: [0.0; 3],
            filtered_error: [0.0; 3],
            holding_s: 0.0,
            disturbed_s: 0.0,
            skipped_steps: 0,
            held_steps: 0,
        }
    }

    /// What the trim adds now to (vx, vy, wz).
    pub fn trim(&self) -> [f64; 3] {
        self.trim
    }

    /// Returns false (and keeps the last reading) for a state with a non-finite value, which
    /// would leave the odometry's filter non-finite for good.
    fn measure_planar(&mut self, state: &LowState, dt_s: f64) -> bool {
        let finite = [
            &state.imu_quat_wxyz[..],
            &state.imu_gyro_rad_s,
            &state.imu_accel_m_s2,
            &state.q_rad,
            &state.dq_rad_s,
            &state.foot_force_n,
        ]
        .iter()
        .all(|a| a.iter().all(|v| v.is_finite()));
        if !finite || !dt_s.is_finite() || dt_s <= 0.0 {
            return false;
        }
        self.planar = match &mut self.source {
            PlanarVelocity::LegOdometry(est) => {
                let e = est.update(state, [true; 4], dt_s);
                (e.orientation.inverse() * e.odometry_world).into()
            }
            PlanarVelocity::Inner => self.inner.base_velocity(),
        };
        true
    }
}

impl<C: Controller + ?Sized> Controller for TrackingTrim<C> {
    fn step(
        &mut self,
        state: &LowState,
        command: &VelocityCommand,
        force: Option<&ForceEstimate>,
        dt_s: f64,
    ) -> LowCmd {
        let measured_ok = self.measure_planar(state, dt_s);
        let asked = [
            command.vx_m_s as f64,
            command.vy_m_s as f64,
            command.wz_rad_s as f64,
        ];
        if !asked.iter().all(|c| c.is_finite()) {
            self.skipped_steps += 1;
            return self.inner.step(state, command, force, dt_s);
        }
        // The trim makes up a shortfall in proportion to what is asked: when an axis's command
        // shrinks, so does its trim, and a sign change or a stop drops it, so a robot told to
        // stop turning does not turn on until the integral unwinds.
        for ((trim, old), new) in self.trim.iter_mut().zip(self.last_asked).zip(asked) {
            if old.abs() >= UNASKED {
                if new.abs() < UNASKED || old.signum() != new.signum() {
                    *trim = 0.0;
                } else if new.abs() < old.abs() {
                    *trim *= new.abs() / old.abs();
                }
            }
        }
        self.last_asked = asked;
        // Standing still is the inner controller's own business: a trim there would walk it
        // off on the odometry's noise.
        if asked.iter().all(|c| c.abs() < UNASKED) {
            self.trim = [0.0; 3];
            self.filtered_error = [0.0; 3];
            self.holding_s = 0.0;
            self.disturbed_s = 0.0;
            return self.inner.step(state, command, force, dt_s);
        }
        let measured = [
            self.planar[0],
            self.planar[1],
            state.imu_gyro_rad_s[2] as f64,
        ];
        if measured_ok && measured.iter().all(|m| m.is_finite()) {
            let c = &self.config;
            let gains = [c.linear_gain_per_s, c.linear_gain_per_s, c.yaw_gain_per_s];
            let limits: [f64; 3] =
                core::array::from_fn(|k| match (k == 2, asked[k].abs() >= UNASKED) {
                    (false, true) => c.max_linear_trim_m_s,
                    (false, false) => c.max_unasked_linear_trim_m_s,
                    (true, true) => c.max_yaw_trim_rad_s,
                    (true, false) => c.max_unasked_yaw_trim_rad_s,
                });
            let bands = [c.linear_band_m_s, c.linear_band_m_s, c.yaw_band_rad_s];
            let alpha = (dt_s / c.band_filter_s.max(dt_s)).min(1.0);
            let mut disturbed = false;
            for k in 0..3 {
                let error = asked[k] - measured[k];
                self.filtered_error[k] += alpha * (error - self.filtered_error[k]);
                disturbed |= self.filtered_error[k].abs() > bands[k];
            }
            self.disturbed_s = if disturbed {
                self.disturbed_s + dt_s
            } else {
                0.0
            };
            let lasting = self.disturbed_s > c.longest_disturbance_s;
            if disturbed && !lasting {
                self.holding_s = c.hold_after_disturbance_s;
                self.held_steps += 1;
            } else if self.holding_s > 0.0 && !lasting {
                self.holding_s -= dt_s;
                self.held_steps += 1;
            } else {
                self.holding_s = 0.0;
                for k in 0..3 {
                    let error = asked[k] - measured[k];
                    self.trim[k] =
                        (self.trim[k] + gains[k] * error * dt_s).clamp(-limits[k], limits[k]);
                }
            }
        } else {
            self.skipped_steps += 1;
        }
        let trimmed = VelocityCommand {
            vx_m_s: (asked[0] + self.trim[0]) as f32,
            vy_m_s: (asked[1] + self.trim[1]) as f32,
            wz_rad_s: (asked[2] + self.trim[2]) as f32,
            ..*command
        };
        self.inner.step(state, &trimmed, force, dt_s)
    }

    /// The planar velocity the trim servoes on: with leg odometry, the odometry (the learned
    /// policy's own estimate reads sideways walking 15-27% off), else the inner controller's.
    fn base_velocity(&self) -> [f64; 3] {
        self.planar
    }
}

#[cfg(test)]
mod tests {
    use std::cell::Cell;
    use std::rc::Rc;

    use super::*;

    /// A plant that walks at `gain` times the command it is given and reports its planar
    /// velocity exactly; the test writes its yaw rate into the next state's gyroscope.
    struct HalfHearted {
        gain: f64,
        given: Rc<Cell<[f64; 3]>>,
        /// Added to the planar velocity it walks: a push.
        push: Rc<Cell<[f64; 3]>>,
    }

    impl Controller for HalfHearted {
        fn step(
            &mut self,
            _state: &LowState,
            command: &VelocityCommand,
            _force: Option<&ForceEstimate>,
            _dt_s: f64,
        ) -> LowCmd {
            self.given.set([
                command.vx_m_s as f64,
                command.vy_m_s as f64,
                command.wz_rad_s as f64,
            ]);
            LowCmd::default()
        }
        fn base_velocity(&self) -> [f64; 3] {
            let (g, p) = (self.given.get(), self.push.get());
            [g[0] * self.gain + p[0], g[1] * self.gain + p[1], 0.0]
        }
    }

    const GAIN: f64 = 0.6;

    struct Rig {
        trim: TrackingTrim<HalfHearted>,
        given: Rc<Cell<[f64; 3]>>,
        push: Rc<Cell<[f64; 3]>>,
        wz: f64,
    }

    impl Rig {
        fn new() -> Self {
            Self::with(TrackingTrimConfig::default())
        }

        fn with(config: TrackingTrimConfig) -> Self {
            let given = Rc::new(Cell::new([0.0; 3]));
            let push = Rc::new(Cell::new([0.0; 3]));
            let plant = HalfHearted {
                gain: GAIN,
                given: given.clone(),
                push: push.clone(),
            };
            Self {
                trim: TrackingTrim::with_source(Box::new(plant), PlanarVelocity::Inner, config),
                given,
                push,
                wz: 0.0,
            }
        }

        fn without_bands() -> Self {
            Self::with(TrackingTrimConfig {
                linear_band_m_s: f64::INFINITY,
                yaw_band_rad_s: f64::INFINITY,
                ..Default::default()
            })
        }

        /// `seconds` of the command at 500 Hz; returns what the plant walks (vx, vy, wz).
        fn run(&mut self, cmd: [f32; 3], seconds: f64) -> [f64; 3] {
            let command = VelocityCommand {
                vx_m_s: cmd[0],
                vy_m_s: cmd[1],
                wz_rad_s: cmd[2],
                ..Default::default()
            };
            let dt = 0.002;
            for _ in 0..((seconds / dt).round() as usize).max(1) {
                let state = LowState {
                    imu_gyro_rad_s: [0.0, 0.0, self.wz as f32],
                    ..Default::default()
                };
                self.trim.step(&state, &command, None, dt);
                self.wz = self.given.get()[2] * GAIN;
            }
            let g = self.given.get();
            [g[0] * GAIN, g[1] * GAIN, self.wz]
        }
    }

    #[test]
    fn a_plant_that_answers_with_sixty_percent_walks_what_is_asked_after_three_seconds() {
        let got = Rig::new().run([0.0, 0.3, 0.0], 3.0);
        assert!((got[1] - 0.3).abs() < 0.006, "vy {:.4}", got[1]);
        let got = Rig::new().run([0.3, 0.0, -1.0], 3.0);
        assert!((got[0] - 0.3).abs() < 0.006, "vx {:.4}", got[0]);
        assert!((got[2] + 1.0).abs() < 0.02, "wz {:.4}", got[2]);
        // Untrimmed it would walk 0.18 m/s and turn at -0.6 rad/s.
    }

    #[test]
    fn the_trim_stops_at_its_limits() {
        let mut rig = Rig::without_bands();
        // 0.6 of (3 + 1.5) is 2.7: a 3 rad/s turn is out of reach, and the trim stops at 1.5.
        let got = rig.run([0.0, 0.0, 3.0], 5.0);
        assert_eq!(rig.trim.trim()[2], 1.5);
        assert!((got[2] - 2.7).abs() < 1e-5, "wz {:.4}", got[2]);
    }

    #[test]
    fn a_push_does_not_wind_the_trim_against_it() {
        // 0.5 s of a push that turns a 0.3 m/s crab into 0.7 m/s the other way.
        // Returns the trim before the push and at its end.
        let through_push = |rig: &mut Rig| {
            rig.run([0.0, 0.3, 0.0], 3.0);
            let before = rig.trim.trim()[1];
            rig.push.set([0.0, -1.0, 0.0]);
            rig.run([0.0, 0.3, 0.0], 0.5);
            rig.push.set([0.0; 3]);
            (before, rig.trim.trim()[1])
        };
        let mut rig = Rig::new();
        let (before, after) = through_push(&mut rig);
        let banded = after - before;
        // It holds for a second after the push, then takes up the shortfall again.
        rig.run([0.0, 0.3, 0.0], 0.9);
        assert_eq!(rig.trim.trim()[1], after, "held after the push");
        let got = rig.run([0.0, 0.3, 0.0], 3.0);
        assert!(
            (got[1] - 0.3).abs() < 0.006,
            "vy {:.4} after the push",
            got[1]
        );
        let (_, unbanded_after) = through_push(&mut Rig::without_bands());
        // The filtered error crosses the band ~30 ms in (0.2 s filter): the trim moves for
        // that long, then holds; without the band it winds to its limit against the push
        // (from 0.2, what the 0.6 plant needs, to 0.3).
        assert!(
            banded.abs() < 0.1,
            "the trim moved {banded:.3} m/s during the push"
        );
        let limit = TrackingTrimConfig::default().max_linear_trim_m_s;
        assert!(
            (unbanded_after - limit).abs() < 1e-9,
            "without the band it winds to {unbanded_after:.3} (limit {limit})"
        );
    }

    #[test]
    fn a_shortfall_beyond_the_band_is_taken_up_once_it_lasts() {
        // 0.6 of 0.3 m/s leaves 0.12 m/s: beyond a 0.05 band from the start, for good.
        let narrow = TrackingTrimConfig {
            linear_band_m_s: 0.05,
            ..Default::default()
        };
        let got = Rig::with(narrow).run([0.0, 0.3, 0.0], 5.0);
        assert!((got[1] - 0.3).abs() < 0.006, "vy {:.4}", got[1]);
        let never = TrackingTrimConfig {
            longest_disturbance_s: f64::INFINITY,
            ..narrow
        };
        let got = Rig::with(never).run([0.0, 0.3, 0.0], 5.0);
        // It integrates until the filtered error crosses the band (~0.1 s), then holds.
        assert!(got[1] < 0.25, "held for good: vy {:.4}", got[1]);
    }

    #[test]
    fn a_stop_or_a_reversal_drops_the_trim_and_a_smaller_command_shrinks_it() {
        let mut rig = Rig::new();
        rig.run([0.0, 0.0, 1.0], 3.0);
        let built = rig.trim.trim()[2];
        assert!(built > 0.5, "trim {built}");
        // Half the command: the trim halves on the first step (then integrates anew).
        rig.run([0.0, 0.0, 0.5], 0.002);
        let halved = rig.trim.trim()[2];
        assert!((halved - built / 2.0).abs() < 0.01, "{halved} of {built}");
        rig.run([0.0, 0.0, -1.0], 0.002);
        assert!(
            rig.trim.trim()[2].abs() < 0.01,
            "reversed: trim {}",
            rig.trim.trim()[2]
        );
        rig.run([0.0, 0.0, -1.0], 3.0);
        rig.run([0.0, 0.0, 0.0], 0.002);
        assert_eq!(rig.trim.trim(), [0.0; 3]);
        assert_eq!(rig.given.get(), [0.0; 3], "a zero command passes as zero");
    }

    #[test]
    fn a_non_finite_state_leaves_the_leg_odometry_finite() {
        let model = RobotModel::from_urdf_file(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
        )
        .unwrap();
        let given = Rc::new(Cell::new([0.0; 3]));
        let plant = HalfHearted {
            gain: GAIN,
            given: given.clone(),
            push: Rc::new(Cell::new([0.0; 3])),
        };
        let mut t = TrackingTrim::new(Box::new(plant), &model, TrackingTrimConfig::default());
        let command = VelocityCommand {
            vx_m_s: 0.5,
            ..Default::default()
        };
        let mut state = LowState {
            imu_quat_wxyz: [1.0, 0.0, 0.0, 0.0],
            imu_accel_m_s2: [0.0, 0.0, 9.81],
            q_rad: model.default_pose.map(|q| q as f32),
            foot_force_n: [40.0; 4],
            ..Default::default()
        };
        for _ in 0..10 {
            t.step(&state, &command, None, 0.002);
        }
        state.q_rad[4] = f32::NAN;
        t.step(&state, &command, None, 0.002);
        state.q_rad[4] = 0.8;
        for _ in 0..10 {
            t.step(&state, &command, None, 0.002);
        }
        assert!(
            t.base_velocity().iter().all(|v| v.is_finite()),
            "{:?}",
            t.base_velocity()
        );
        assert!(given.get().iter().all(|v| v.is_finite()));
        assert_eq!(t.skipped_steps, 1);
    }

    #[test]
    fn a_non_finite_reading_holds_the_trim_and_the_command_stays_finite() {
        let mut rig = Rig::new();
        rig.run([0.0, 0.0, 1.0], 1.0);
        let before = rig.trim.trim();
        let command = VelocityCommand {
            wz_rad_s: 1.0,
            ..Default::default()
        };
        let state = LowState {
            imu_gyro_rad_s: [0.0, 0.0, f32::NAN],
            ..Default::default()
        };
        rig.trim.step(&state, &command, None, 0.002);
        assert_eq!(rig.trim.trim(), before);
        assert_eq!(rig.trim.skipped_steps, 1);
        assert!(rig.given.get().iter().all(|v| v.is_finite()));
    }
}
