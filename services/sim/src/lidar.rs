//! A planar 2D lidar on the trunk, ray-cast against walls and obstacles.

use ipc_types::{LidarScan, LIDAR_MAX_BEAMS};
use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::SimRobot;

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarConfig {
    pub beams: usize,
    pub rate_hz: f64,
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// Standard deviation of range noise.
    pub noise_m: f64,
    /// Mount point on the trunk (body frame).
    pub mount_m: [f64; 3],
}

impl Default for LidarConfig {
    fn default() -> Self {
        // A small 360-degree scanner of the kind mounted on the paper's robot.
        Self {
            beams: 360,
            rate_hz: 10.0,
            range_min_m: 0.1,
            range_max_m: 12.0,
            noise_m: 0.01,
            mount_m: [0.1, 0.0, 0.1],
        }
    }
}

impl ipc_runtime::config::Validate for LidarConfig {
    fn validate(&self, p: &mut Vec<ipc_runtime::config::Invalid>) {
        use ipc_runtime::config::Invalid;
        if !(1..=LIDAR_MAX_BEAMS).contains(&self.beams) {
            p.push(Invalid::new(
                "beams",
                format!("must be 1 to {LIDAR_MAX_BEAMS}"),
            ));
        }
        if !(self.rate_hz > 0.0 && self.rate_hz <= 100.0) {
            p.push(Invalid::new("rate_hz", "must be in (0, 100]"));
        }
        if !(self.range_min_m >= 0.0
            && self.range_max_m > self.range_min_m
            && self.range_max_m.is_finite())
        {
            p.push(Invalid::new(
                "range_max_m",
                "needs 0 <= range_min_m < range_max_m",
            ));
        }
        if !(self.noise_m >= 0.0 && self.noise_m.is_finite()) {
            p.push(Invalid::new("noise_m", "must be finite and >= 0"));
        }
        if self.mount_m.iter().any(|v| !v.is_finite()) {
            p.push(Invalid::new("mount_m", "must be finite"));
        }
    }
}

pub struct Lidar {
    pub config: LidarConfig,
    rng: ChaCha8Rng,
}

impl Lidar {
    pub fn new(config: LidarConfig, rng: ChaCha8Rng) -> Self {
        Self { config, rng }
    }

    /// One scan from the robot's current pose, counter-clockwise from straight behind.
    pub fn scan(&mut self, robot: &SimRobot) -> LidarScan {
        let c = self.config;
        let base = robot.base();
        let origin = base.position_m + base.orientation * Vector3::from(c.mount_m);
        let increment = 2.0 * std::f64::consts::PI / c.beams as f64;
        let angle_min = -std::f64::consts::PI;
        let mut scan = LidarScan {
            angle_min_rad: angle_min as f32,
            angle_increment_rad: increment as f32,
            range_min_m: c.range_min_m as f32,
            range_max_m: c.range_max_m as f32,
            scan_duration_s: (1.0 / c.rate_hz) as f32,
            count: c.beams as u32,
            ..Default::default()
        };
        for i in 0..c.beams {
            let a = angle_min + i as f64 * increment;
            let dir = base.orientation * Vector3::new(a.cos(), a.sin(), 0.0);
            scan.ranges_m[i] = match robot.cast_ray(&origin, &dir, c.range_max_m) {
                Some(d) => {
                    let noisy = d + crate::sensors::gaussian(&mut self.rng, c.noise_m);
                    if noisy < c.range_min_m {
                        f32::INFINITY
                    } else {
                        noisy.min(c.range_max_m) as f32
                    }
                }
                None => f32::INFINITY,
            };
        }
        scan
    }
}
