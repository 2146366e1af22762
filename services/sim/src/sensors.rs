//! What the robot's own sensors report: IMU, joint encoders, motor torque estimates and foot
//! forces, with seeded noise, packed into a `LowState`.

use ipc_types::LowState;
use nalgebra::Vector3;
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

/// Reads the simulated robot like its sensors would.
pub struct Sensors {
    pub noise: SensorNoise,
    rng: ChaCha8Rng,
}

impl Sensors {
    pub fn new(noise: SensorNoise, rng: ChaCha8Rng) -> Self {
        Self { noise, rng }
    }

    fn n(&mut self, sigma: f64) -> f64 {
        gaussian(&mut self.rng, sigma)
    }

    /// The robot's current `LowState` (header left for the publisher to stamp).
    pub fn low_state(&mut self, robot: &SimRobot) -> LowState {
        let base = robot.base();
        let r = base.orientation;
        let gyro = r.inverse() * base.angular_velocity_world_rad_s;
        let accel = robot.specific_force_body();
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
        for i in 0..12 {
            m.q_rad[i] = (q[i] + self.n(noise.joint_position_rad)) as f32;
            m.dq_rad_s[i] = (dq[i] + self.n(noise.joint_velocity_rad_s)) as f32;
            m.tau_est_nm[i] = tau[i] as f32;
            m.motor_temperature_c[i] = 35;
        }
        for (i, f) in feet.iter().enumerate() {
            m.foot_force_n[i] = (f + self.n(noise.foot_force_n)).max(0.0) as f32;
        }
        m
    }
}
