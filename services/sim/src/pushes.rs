//! The paper's training pushes, as base-velocity overwrites (the authors'
//! public legged_gym configuration):
//!
//! - tug pushes every 3 s: an xy velocity uniform in +-0.75 m/s and z in [0, 0.1] m/s,
//!   rotated by the robot's yaw, held for 12 to 24 policy steps (0.24 to 0.48 s at 50 Hz);
//!   these are the force estimator's labels;
//! - leash pushes every 0.6 s for 0.1 s: 0.25 m/s backward; labelled zero (not to be detected).
//!
//! Times are in policy steps of `policy_dt_s`; a caller applies [`PushSchedule::at`] once per
//! policy step, overwriting the trunk's velocity while a push is active.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushScheduleConfig {
    pub policy_dt_s: f64,
    pub tug_interval_s: f64,
    pub tug_max_xy_m_s: f64,
    pub tug_max_z_m_s: f64,
    pub tug_hold_steps: (u32, u32),
    pub leash_interval_s: f64,
    pub leash_duration_s: f64,
    pub leash_speed_m_s: f64,
}

impl Default for PushScheduleConfig {
    fn default() -> Self {
        Self {
            policy_dt_s: 0.02,
            tug_interval_s: 3.0,
            tug_max_xy_m_s: 0.75,
            tug_max_z_m_s: 0.1,
            tug_hold_steps: (12, 24),
            leash_interval_s: 0.6,
            leash_duration_s: 0.1,
            leash_speed_m_s: 0.25,
        }
    }
}

/// What to do to the trunk at one policy step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushNow {
    /// Overwrite the trunk's linear velocity with this (world frame).
    pub velocity_world_m_s: Vector3<f64>,
    /// The force estimator's label: the tug push velocity, or zero for leash pushes.
    pub label_world_m_s: Vector3<f64>,
    pub is_tug: bool,
}

pub struct PushSchedule {
    pub config: PushScheduleConfig,
    rng: ChaCha8Rng,
    /// Active tug: (first step, last step, velocity in the robot's yaw frame).
    tug: Option<(u64, u64, Vector3<f64>)>,
}

impl PushSchedule {
    pub fn new(config: PushScheduleConfig, seed: u64) -> Self {
        Self {
            config,
            rng: ChaCha8Rng::seed_from_u64(seed),
            tug: None,
        }
    }

    fn every(&self, interval_s: f64) -> u64 {
        (interval_s / self.config.policy_dt_s).round().max(1.0) as u64
    }

    /// The push at policy step `step` for a robot heading `yaw_rad`, if any. Call once per
    /// step, in order (the schedule draws its random pushes as it goes).
    pub fn at(&mut self, step: u64, yaw_rad: f64) -> Option<PushNow> {
        let c = self.config;
        if step > 0 && step.is_multiple_of(self.every(c.tug_interval_s)) {
            let hold =
                self.rng
                    .random_range(c.tug_hold_steps.0..=c.tug_hold_steps.1) as u64;
            let v = Vector3::new(
                self.rng.random_range(-c.tug_max_xy_m_s..=c.tug_max_xy_m_s),
                self.rng.random_range(-c.tug_max_xy_m_s..=c.tug_max_xy_m_s),
                self.rng.random_range(0.0..=c.tug_max_z_m_s),
            );
            self.tug = Some((step, step + hold - 1, v));
        }
        let (s, c_) = yaw_rad.sin_cos();
        let rotate = |v: Vector3<f64>| Vector3::new(c_ * v.x - s * v.y, s * v.x + c_ * v.y, v.z);
        if let Some((first, last, v)) = self.tug {
            if step >= first && step <= last {
                let w = rotate(v);
                return Some(PushNow {
                    velocity_world_m_s: w,
                    label_world_m_s: w,
                    is_tug: true,
                });
            }
            if step > last {
                self.tug = None;
            }
        }
        let period = self.every(c.leash_interval_s);
        let duration = self.every(c.leash_duration_s);
        if step > 0 && step % period < duration {
            let back = rotate(Vector3::new(-c.leash_speed_m_s, 0.0, 0.0));
            return Some(PushNow {
                velocity_world_m_s: back,
                label_world_m_s: Vector3::zeros(),
                is_tug: false,
            });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_follows_the_paper() {
        let mut s = PushSchedule::new(PushScheduleConfig::default(), 3);
        let mut tug_runs = Vec::new();
        let mut run = 0u32;
        let mut leash_steps = 0;
        let mut labels = Vec::new();
        for step in 0..(60.0f64 / 0.02) as u64 {
            match s.at(step, 0.5) {
                Some(p) if p.is_tug => {
                    run += 1;
                    labels.push(p.label_world_m_s);
                    assert!(p.velocity_world_m_s.xy().norm() <= 0.75 * 2f64.sqrt() + 1e-9);
                    assert!((0.0..=0.1).contains(&p.velocity_world_m_s.z));
                }
                other => {
                    if run > 0 {
                        tug_runs.push(run);
                        run = 0;
                    }
                    if let Some(p) = other {
                        leash_steps += 1;
                        assert_eq!(p.label_world_m_s, Vector3::zeros());
                        // Backward in the robot's frame: heading 0.5 rad.
                        assert!((p.velocity_world_m_s.x - (-0.25 * 0.5f64.cos())).abs() < 1e-12);
                    }
                }
            }
        }
        // A tug every 3 s for 60 s: 19 of them (none at t = 0), each held 12 to 24 steps.
        assert_eq!(tug_runs.len(), 19, "{tug_runs:?}");
        assert!(
            tug_runs.iter().all(|r| (12..=24).contains(r)),
            "{tug_runs:?}"
        );
        assert!(
            tug_runs.iter().any(|r| *r != tug_runs[0]),
            "hold lengths never vary"
        );
        assert!(leash_steps > 100, "leash pushes {leash_steps}");
        // Tug directions spread over the plane.
        assert!(labels.iter().any(|l| l.x > 0.3) && labels.iter().any(|l| l.x < -0.3));
    }

    #[test]
    fn same_seed_same_pushes() {
        let draw = |seed| {
            let mut s = PushSchedule::new(PushScheduleConfig::default(), seed);
            (0..2000)
                .filter_map(|i| s.at(i, 0.0))
                .map(|p| p.velocity_world_m_s)
                .collect::<Vec<_>>()
        };
        assert_eq!(draw(5), draw(5));
        assert_ne!(draw(5), draw(6));
    }
}
