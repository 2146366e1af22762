//! What the robot's own sensors report: IMU, joint encoders, motor torque estimates and foot
//! forces, with seeded noise, packed into a `LowState`; with [`SensorErrors`], the errors a
//! white noise leaves out (the onboard filter's orientation bias and drift, IMU biases,
//! encoder steps, the foot sensors' offset, scale and saturation, the current-based torque
//! estimate).

use ipc_types::LowState;
use nalgebra::{UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::SimRobot;

/// Standard deviations of the sensor noise (Gaussian). Zero turns a channel's noise off.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoise {
    pub gyro_rad_s: f64,
    pub accel_m_s2: f64,
    pub joint_position_rad: f64,
    pub joint_velocity_rad_s: f64,
    pub foot_force_n: f64,
}

impl Default for SensorNoise {
    fn default() -> Self {
        // Orders of magnitude of a consumer MEMS IMU and the A1's encoders.
        Self {
            gyro_rad_s: 0.005,
            accel_m_s2: 0.05,
            joint_position_rad: 0.0005,
            joint_velocity_rad_s: 0.02,
            foot_force_n: 1.0,
        }
    }
}

impl SensorNoise {
    pub const NONE: SensorNoise = SensorNoise {
        gyro_rad_s: 0.0,
        accel_m_s2: 0.0,
        joint_position_rad: 0.0,
        joint_velocity_rad_s: 0.0,
        foot_force_n: 0.0,
    };
}

/// A zero-mean Gaussian sample of standard deviation `sigma` (0: none).
pub fn gaussian(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    if sigma > 0.0 {
        sigma * rng.sample::<f64, _>(rand_distr::StandardNormal)
    } else {
        0.0
    }
}

/// The sensors' systematic errors, as spreads that each run draws its own values from (a
/// robot's biases stay put for a run and differ between runs). The values are stated
/// assumptions of the order public datasheets give for the parts the A1 carries (a consumer
/// MEMS IMU with the board's attitude filter and no magnetometer; motor-side encoders behind
/// a 9.1:1 gearbox; resistive foot sensors), not measurements of a robot.
/// [`SensorErrors::NONE`] turns them all off.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorErrors {
    /// No systematic errors (white noise only); the other keys are then unused.
    pub ideal: bool,
    /// Standard deviation of the filter's constant roll and pitch error in a run.
    pub roll_pitch_bias_rad: f64,
    /// Standard deviation of its slow roll and pitch wander (a first-order Gauss-Markov
    /// process: the accelerometer correction pulls it back within the time constant).
    pub roll_pitch_wander_rad: f64,
    pub wander_time_constant_s: f64,
    /// Standard deviation of the run's yaw drift rate: without a magnetometer nothing pulls
    /// yaw back, so its error grows for the whole run.
    pub yaw_drift_rad_s: f64,
    /// Standard deviation of each gyro axis's constant bias.
    pub gyro_bias_rad_s: f64,
    /// Standard deviation of each accelerometer axis's constant bias.
    pub accel_bias_m_s2: f64,
    /// Joint angle resolution (0: exact). A 15-bit motor-side encoder through the 9.1:1
    /// gearbox: 2 pi / 2^15 / 9.1.
    pub encoder_step_rad: f64,
    /// Standard deviation of each foot sensor's constant offset.
    pub foot_force_offset_n: f64,
    /// Standard deviation of each foot sensor's scale error (0.1: +-10%).
    pub foot_force_scale: f64,
    /// Readings stop growing here (0: no limit).
    pub foot_force_max_n: f64,
    /// Standard deviation of each motor's torque-constant error in `tau_est`, which the
    /// board computes from the current: the motor's torque before gearbox friction and the
    /// rotor's inertia, not the joint's.
    pub tau_scale: f64,
    /// White noise on `tau_est` (current sensing).
    pub tau_noise_nm: f64,
    /// `tau_est` resolution (0: exact).
    pub tau_step_nm: f64,
}

impl Default for SensorErrors {
    fn default() -> Self {
        Self {
            ideal: false,
            roll_pitch_bias_rad: 0.01,
            roll_pitch_wander_rad: 0.005,
            wander_time_constant_s: 5.0,
            yaw_drift_rad_s: 0.005,
            gyro_bias_rad_s: 0.01,
            accel_bias_m_s2: 0.1,
            encoder_step_rad: std::f64::consts::TAU / 32768.0 / 9.1,
            foot_force_offset_n: 5.0,
            foot_force_scale: 0.1,
            foot_force_max_n: 250.0,
            tau_scale: 0.05,
            tau_noise_nm: 0.2,
            tau_step_nm: 0.01,
        }
    }
}

impl SensorErrors {
    pub const NONE: SensorErrors = SensorErrors {
        ideal: true,
        roll_pitch_bias_rad: 0.0,
        roll_pitch_wander_rad: 0.0,
        wander_time_constant_s: 5.0,
        yaw_drift_rad_s: 0.0,
        gyro_bias_rad_s: 0.0,
        accel_bias_m_s2: 0.0,
        encoder_step_rad: 0.0,
        foot_force_offset_n: 0.0,
        foot_force_scale: 0.0,
        foot_force_max_n: 0.0,
        tau_scale: 0.0,
        tau_noise_nm: 0.0,
        tau_step_nm: 0.0,
    };
}

impl ipc_runtime::config::Validate for SensorErrors {
    fn validate(&self, p: &mut Vec<ipc_runtime::config::Invalid>) {
        use ipc_runtime::config::Invalid;
        for (key, v) in [
            ("roll_pitch_bias_rad", self.roll_pitch_bias_rad),
            ("roll_pitch_wander_rad", self.roll_pitch_wander_rad),
            ("yaw_drift_rad_s", self.yaw_drift_rad_s),
            ("gyro_bias_rad_s", self.gyro_bias_rad_s),
            ("accel_bias_m_s2", self.accel_bias_m_s2),
            ("encoder_step_rad", self.encoder_step_rad),
            ("foot_force_offset_n", self.foot_force_offset_n),
            ("foot_force_scale", self.foot_force_scale),
            ("foot_force_max_n", self.foot_force_max_n),
            ("tau_scale", self.tau_scale),
            ("tau_noise_nm", self.tau_noise_nm),
            ("tau_step_nm", self.tau_step_nm),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                p.push(Invalid::new(key, "must be a finite number >= 0"));
            }
        }
        if !(self.wander_time_constant_s.is_finite() && self.wander_time_constant_s > 0.0) {
            p.push(Invalid::new(
                "wander_time_constant_s",
                "must be a finite number > 0",
            ));
        }
    }
}

/// One run's draw of [`SensorErrors`], and the state of its slow processes.
#[derive(Debug, Clone, Copy)]
struct RunErrors {
    spread: SensorErrors,
    rpy_bias: [f64; 3],
    yaw_rate: f64,
    wander: [f64; 2],
    gyro_bias: [f64; 3],
    accel_bias: [f64; 3],
    foot_offset: [f64; 4],
    foot_scale: [f64; 4],
    tau_scale: [f64; 12],
    last_t: f64,
}

/// Rounds `v` to the nearest multiple of `step` (0: unchanged).
pub fn quantise(v: f64, step: f64) -> f64 {
    if step > 0.0 {
        (v / step).round() * step
    } else {
        v
    }
}

/// Reads the simulated robot like its sensors would.
pub struct Sensors {
    pub noise: SensorNoise,
    rng: ChaCha8Rng,
    errors: Option<RunErrors>,
}

impl Sensors {
    pub fn new(noise: SensorNoise, rng: ChaCha8Rng) -> Self {
        Self {
            noise,
            rng,
            errors: None,
        }
    }

    /// Sensors with systematic errors too, this run's drawn from `errors` with `rng` (so one
    /// seed gives one robot's biases).
    pub fn with_errors(noise: SensorNoise, errors: SensorErrors, mut rng: ChaCha8Rng) -> Self {
        if errors.ideal {
            return Self::new(noise, rng);
        }
        let mut g = |s: f64| gaussian(&mut rng, s);
        let e = errors;
        let run = RunErrors {
            spread: e,
            rpy_bias: [g(e.roll_pitch_bias_rad), g(e.roll_pitch_bias_rad), 0.0],
            yaw_rate: g(e.yaw_drift_rad_s),
            wander: [0.0; 2],
            gyro_bias: core::array::from_fn(|_| g(e.gyro_bias_rad_s)),
            accel_bias: core::array::from_fn(|_| g(e.accel_bias_m_s2)),
            foot_offset: core::array::from_fn(|_| g(e.foot_force_offset_n)),
            foot_scale: core::array::from_fn(|_| 1.0 + g(e.foot_force_scale)),
            tau_scale: core::array::from_fn(|_| 1.0 + g(e.tau_scale)),
            last_t: 0.0,
        };
        Self {
            noise,
            rng,
            errors: Some(run),
        }
    }

    /// This run's orientation error at time `t` (roll, pitch, yaw), advancing the wander.
    fn orientation_error(&mut self, t: f64) -> [f64; 3] {
        let Some(mut e) = self.errors else {
            return [0.0; 3];
        };
        let dt = (t - e.last_t).max(0.0);
        if dt > 0.0 {
            // Exact discretisation of the Gauss-Markov process over dt.
            let a = (-dt / e.spread.wander_time_constant_s).exp();
            let s = e.spread.roll_pitch_wander_rad * (1.0 - a * a).sqrt();
            for w in &mut e.wander {
                *w = a * *w + gaussian(&mut self.rng, s);
            }
            e.last_t = t;
        }
        self.errors = Some(e);
        [
            e.rpy_bias[0] + e.wander[0],
            e.rpy_bias[1] + e.wander[1],
            e.yaw_rate * t,
        ]
    }

    fn n(&mut self, sigma: f64) -> f64 {
        gaussian(&mut self.rng, sigma)
    }

    /// The robot's current `LowState` (header left for the publisher to stamp).
    pub fn low_state(&mut self, robot: &SimRobot) -> LowState {
        let base = robot.base();
        let [er, ep, ey] = self.orientation_error(robot.time_s());
        // The filter's estimate: the true attitude turned by the error, about the body axes
        // for roll and pitch and the world's vertical for yaw.
        let truth = base.orientation;
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), ey)
            * truth
            * UnitQuaternion::from_euler_angles(er, ep, 0.0);
        let gyro_bias = self.errors.map(|e| e.gyro_bias).unwrap_or([0.0; 3]);
        let accel_bias = self.errors.map(|e| e.accel_bias).unwrap_or([0.0; 3]);
        let gyro = truth.inverse() * base.angular_velocity_world_rad_s + Vector3::from(gyro_bias);
        let accel = robot.specific_force_body() + Vector3::from(accel_bias);
        let (roll, pitch, yaw) = r.euler_angles();
        let q = robot.joint_positions();
        let dq = robot.joint_velocities();
        let tau = robot.joint_torques();
        let feet = robot.foot_forces_n();
        let noise = self.noise;
        let mut v3 = |v: Vector3<f64>, s: f64| {
            [
                (v.x + self.n(s)) as f32,
                (v.y + self.n(s)) as f32,
                (v.z + self.n(s)) as f32,
            ]
        };
        let gyro = v3(gyro, noise.gyro_rad_s);
        let accel = v3(accel, noise.accel_m_s2);
        let mut m = LowState {
            tick_us: (robot.time_s() * 1e6) as u64 as u32,
            imu_quat_wxyz: [r.w as f32, r.i as f32, r.j as f32, r.k as f32],
            imu_gyro_rad_s: gyro,
            imu_accel_m_s2: accel,
            imu_rpy_rad: [roll as f32, pitch as f32, yaw as f32],
            ..Default::default()
        };
        let errors = self.errors;
        for i in 0..12 {
            let q_read = q[i] + self.n(noise.joint_position_rad);
            let tau_read = match errors {
                Some(e) => quantise(
                    tau[i] * e.tau_scale[i] + self.n(e.spread.tau_noise_nm),
                    e.spread.tau_step_nm,
                ),
                None => tau[i],
            };
            m.q_rad[i] = errors
                .map(|e| quantise(q_read, e.spread.encoder_step_rad))
                .unwrap_or(q_read) as f32;
            m.dq_rad_s[i] = (dq[i] + self.n(noise.joint_velocity_rad_s)) as f32;
            m.tau_est_nm[i] = tau_read as f32;
            m.motor_temperature_c[i] = 35;
        }
        for (i, f) in feet.iter().enumerate() {
            let mut read = f + self.n(noise.foot_force_n);
            if let Some(e) = errors {
                read = read * e.foot_scale[i] + e.foot_offset[i];
                if e.spread.foot_force_max_n > 0.0 {
                    read = read.min(e.spread.foot_force_max_n);
                }
            }
            m.foot_force_n[i] = read.max(0.0) as f32;
        }
        m
    }
}
