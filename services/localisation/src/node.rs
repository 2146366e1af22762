//! The localisation process's logic without IPC: odometry between scans from the newest
//! base velocity and IMU yaw rate, AMCL on each scan, and the pose message it publishes. The
//! process wires it to topics; the evaluations drive it in process.

use ipc_runtime::Rejected;
use ipc_types::{
    pose_status, BaseVelocity, LidarScan, LowState, ParticleCloud, Pose2D, PARTICLE_CLOUD_MAX,
};
use occupancy_map::Pose;

use crate::{Amcl, Estimate, OdometryDelta};

/// The longest gap between two scans that is dead-reckoned as one step: after a longer
/// silence (a paused process, a lidar that dropped out) the velocity is stale.
pub const MAX_ODOMETRY_STEP_S: f64 = 0.5;

/// AMCL with the inputs the process subscribes to.
pub struct LocalisationNode {
    pub amcl: Amcl,
    velocity_body_m_s: [f64; 2],
    yaw_rate_rad_s: f64,
    last_scan_ns: Option<u64>,
}

/// What a request on `localisation/initial_pose` asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Restart {
    Global,
    At(Pose),
}

impl LocalisationNode {
    pub fn new(amcl: Amcl) -> Self {
        Self {
            amcl,
            velocity_body_m_s: [0.0; 2],
            yaw_rate_rad_s: 0.0,
            last_scan_ns: None,
        }
    }

    /// The newest `estimate/base_velocity` (body frame).
    pub fn on_base_velocity(&mut self, v: &BaseVelocity) -> Result<(), Rejected> {
        if !v.velocity_body_m_s.iter().all(|x| x.is_finite()) {
            return Err(Rejected("estimate/base_velocity with a non-finite value"));
        }
        self.velocity_body_m_s = [v.velocity_body_m_s[0] as f64, v.velocity_body_m_s[1] as f64];
        Ok(())
    }

    /// The newest `robot/low_state`: its gyroscope's yaw rate (a non-finite one is left out).
    pub fn on_low_state(&mut self, s: &LowState) {
        if s.imu_gyro_rad_s[2].is_finite() {
            self.yaw_rate_rad_s = s.imu_gyro_rad_s[2] as f64;
        }
    }

    /// A request on `localisation/initial_pose`: restart at its pose, or globally when its
    /// status is LOST.
    pub fn on_initial_pose(&mut self, r: &Pose2D) -> Result<Restart, Rejected> {
        if r.status == pose_status::LOST {
            self.amcl.init_global();
            return Ok(Restart::Global);
        }
        let pose = Pose::from_msg(r).ok_or(Rejected(
            "localisation/initial_pose with a non-finite value",
        ))?;
        self.amcl.init_pose(pose.x_m, pose.y_m, pose.yaw_rad);
        Ok(Restart::At(pose))
    }

    /// One scan: dead-reckon from the previous scan with the newest velocity and yaw rate,
    /// then correct with the scan. The pose to publish (status TRACKING once converged), and
    /// the estimate it came from.
    pub fn on_scan(&mut self, scan: &LidarScan) -> Option<(Pose2D, Estimate)> {
        let now = scan.header.robot_time_ns();
        if let Some(prev) = self.last_scan_ns {
            let dt = (now.saturating_sub(prev) as f64 / 1e9).min(MAX_ODOMETRY_STEP_S);
            self.amcl.predict(&OdometryDelta {
                dx_m: self.velocity_body_m_s[0] * dt,
                dy_m: self.velocity_body_m_s[1] * dt,
                dyaw_rad: self.yaw_rate_rad_s * dt,
            });
        }
        self.last_scan_ns = Some(now);
        self.amcl.update(scan);
        let e = self.amcl.estimate()?;
        let mut m = Pose2D {
            x_m: e.x,
            y_m: e.y,
            yaw_rad: e.yaw,
            covariance: e.covariance,
            particle_count: e.particles as u32,
            status: if e.converged() {
                pose_status::TRACKING
            } else {
                pose_status::INITIALISING
            },
            ..Default::default()
        };
        m.header.sim_time_ns = scan.header.sim_time_ns;
        Some((m, e))
    }

    /// A sample of the particles for `localisation/particles`: evenly by index, so the
    /// sample spreads like the filter, weights normalised over all of them.
    pub fn particle_cloud(&self) -> ParticleCloud {
        let particles = self.amcl.particles();
        let mut m = ParticleCloud {
            total: particles.len() as u32,
            ..Default::default()
        };
        let sum: f64 = particles.iter().map(|p| p.weight).sum();
        let norm = if sum > 0.0 && sum.is_finite() {
            sum
        } else {
            1.0
        };
        let take = particles.len().min(PARTICLE_CLOUD_MAX);
        let mut n = 0;
        for p in (0..take).map(|k| &particles[k * particles.len() / take]) {
            if !(p.x.is_finite() && p.y.is_finite() && p.yaw.is_finite()) {
                continue;
            }
            m.x_m[n] = p.x as f32;
            m.y_m[n] = p.y as f32;
            m.yaw_rad[n] = p.yaw as f32;
            m.weight[n] = (p.weight / norm) as f32;
            n += 1;
        }
        m.count = n as u32;
        m
    }
}
