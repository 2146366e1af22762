//! The robot side: what the robot (or the simulation) measures and is commanded, the lidar,
//! and the simulation's ground truth.

use iceoryx2::prelude::ZeroCopySend;

use super::LIDAR_MAX_BEAMS;
use crate::Header;

message! {
    /// What the robot (or the simulation) measures, at 500 Hz.
    pub struct LowState as "seeing_eye::LowState.v2", size = 272 {
        pub header: Header => "",
        /// The robot's own microsecond tick (wraps).
        pub tick_us: u32 => "us",
        /// Bit set of [`low_state_fault`] flags.
        pub fault_flags: u32 => "",
        /// Trunk orientation in the world frame.
        pub imu_quat_wxyz: [f32; 4] => "",
        /// Trunk angular velocity, body frame.
        pub imu_gyro_rad_s: [f32; 3] => "rad/s",
        /// Specific force, body frame (reads +9.81 on z at rest).
        pub imu_accel_m_s2: [f32; 3] => "m/s^2",
        pub imu_rpy_rad: [f32; 3] => "rad",
        pub q_rad: [f32; 12] => "rad",
        pub dq_rad_s: [f32; 12] => "rad/s",
        pub tau_est_nm: [f32; 12] => "N m",
        /// Vertical contact force per foot, FR, FL, RR, RL.
        pub foot_force_n: [f32; 4] => "N",
        pub motor_temperature_c: [i8; 12] => "degC",
    }
}

/// Bits of [`LowState::fault_flags`].
pub mod low_state_fault {
    /// The producer is holding the pose because commands stopped.
    pub const COMMAND_TIMEOUT_HOLD: u32 = 1 << 0;
    /// The producer has switched the motors to damping.
    pub const DAMPING: u32 = 1 << 1;
    /// The last command was rejected (NaN, out of range, bad CRC on the wire).
    pub const COMMAND_REJECTED: u32 = 1 << 2;
}

message! {
    /// Motor targets for the motor-level PD law: tau = kp (q - q_meas) + kd (dq - dq_meas) + tau_ff.
    ///
    /// v2 names the state it answers (`state_seq`, `state_stamp_ns`: that LowState's header
    /// sequence number and publish stamp), so that the control path's latency is measured
    /// per command (`ipc-bench --control-loop`); zero where no state was answered.
    pub struct LowCmd as "seeing_eye::LowCmd.v3", size = 312 {
        pub header: Header => "",
        pub q_rad: [f32; 12] => "rad",
        pub dq_rad_s: [f32; 12] => "rad/s",
        pub kp_nm_per_rad: [f32; 12] => "N m/rad",
        pub kd_nm_s_per_rad: [f32; 12] => "N m s/rad",
        pub tau_ff_nm: [f32; 12] => "N m",
        /// `header.seq` of the robot/low_state this command was computed from.
        pub state_seq: u64 => "",
        /// `header.stamp_ns` of that state (its publisher's CLOCK_MONOTONIC).
        pub state_stamp_ns: u64 => "ns",
        /// Per motor: [`motor_mode::SERVO`] or [`motor_mode::DAMPING`].
        pub motor_mode: [u8; 12] => "",
        pub reserved: [u8; 4] => "",
    }
}

/// Values of [`LowCmd::motor_mode`], as the A1's motor controllers take them.
pub mod motor_mode {
    pub const DAMPING: u8 = 0x00;
    pub const SERVO: u8 = 0x0A;
}

message! {
    /// A planar lidar scan, counter-clockwise from `angle_min_rad`, body frame.
    pub struct LidarScan as "seeing_eye::LidarScan.v2", size = 2944 {
        pub header: Header => "",
        pub angle_min_rad: f32 => "rad",
        pub angle_increment_rad: f32 => "rad",
        pub range_min_m: f32 => "m",
        pub range_max_m: f32 => "m",
        pub scan_duration_s: f32 => "s",
        /// Number of valid entries in `ranges_m`.
        pub count: u32 => "",
        /// Ranges; beyond `range_max_m` (no return) is written as +infinity.
        pub ranges_m: [f32; 720] => "m",
    }
}

impl LidarScan {
    /// The valid ranges (at most [`LIDAR_MAX_BEAMS`], whatever `count` claims).
    pub fn ranges(&self) -> &[f32] {
        &self.ranges_m[..(self.count as usize).min(LIDAR_MAX_BEAMS)]
    }

    /// The returns as points in the map frame, for a scan taken with the body at `pose`
    /// (x, y, yaw) and the lidar at `laser_pose` on the body; returns that are non-finite,
    /// nearer than `range_min_m` or further than `max_range_m` are left out.
    pub fn world_points(
        &self,
        pose: [f64; 3],
        laser_pose: [f64; 3],
        max_range_m: f64,
    ) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.world_rays(pose, laser_pose, max_range_m)
            .filter(|r| r.hit)
            .map(|r| r.end)
    }

    /// Every beam as a ray in the map frame from the lidar: to its return (`hit`), or, for a
    /// beam with no return within `max_range_m`, to that range (what it saw to be empty).
    /// Returns nearer than `range_min_m` are left out.
    pub fn world_rays(
        &self,
        pose: [f64; 3],
        laser_pose: [f64; 3],
        max_range_m: f64,
    ) -> impl Iterator<Item = ScanRay> + '_ {
        let (s, c) = pose[2].sin_cos();
        let ox = pose[0] + c * laser_pose[0] - s * laser_pose[1];
        let oy = pose[1] + s * laser_pose[0] + c * laser_pose[1];
        let a0 = pose[2] + laser_pose[2] + self.angle_min_rad as f64;
        let step = self.angle_increment_rad as f64;
        let min = self.range_min_m as f64;
        self.ranges().iter().enumerate().filter_map(move |(i, r)| {
            let r = *r as f64;
            if r.is_nan() || r < min {
                return None;
            }
            let hit = r <= max_range_m;
            let r = r.min(max_range_m);
            let a = a0 + i as f64 * step;
            Some(ScanRay {
                origin: (ox, oy),
                end: (ox + r * a.cos(), oy + r * a.sin()),
                hit,
            })
        })
    }
}

/// One beam of a scan in the map frame (see [`LidarScan::world_rays`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanRay {
    pub origin: (f64, f64),
    pub end: (f64, f64),
    /// Whether `end` is a return (else the beam saw nothing up to there).
    pub hit: bool,
}

message! {
    /// Ground truth from the simulation, for evaluation and tests (never for control).
    pub struct SimTruth as "seeing_eye::SimTruth.v3", size = 200 {
        pub header: Header => "",
        pub position_m: [f64; 3] => "m",
        pub orientation_wxyz: [f64; 4] => "",
        pub linear_velocity_world_m_s: [f64; 3] => "m/s",
        pub angular_velocity_body_rad_s: [f64; 3] => "rad/s",
        /// External force on the trunk (pushes, the leash), world frame.
        pub external_force_world_n: [f64; 3] => "N",
        /// 1 where the foot touches the ground, FR, FL, RR, RL.
        pub foot_contact: [u8; 4] => "",
        /// 1 once a non-foot part touched the ground.
        pub fallen: u8 => "",
        /// 1 while any part of the robot touches a wall or an obstacle.
        pub touching_world: u8 => "",
        /// 1 when a person holds the leash (then `person_position_m` is theirs).
        pub person_present: u8 => "",
        pub reserved: [u8; 1] => "",
        /// Tugs the simulated person has given so far (scripted and chosen at decision points).
        pub tugs_given: u32 => "",
        pub reserved2: [u8; 4] => "",
        /// Where the person on the leash stands (world frame).
        pub person_position_m: [f64; 2] => "m",
    }
}
