//! The messages of the architecture's process table (README), one per topic family.
//!
//! Layouts are packed by hand so that no struct has implicit padding (the `no_padding` test
//! checks it): every byte of a message is a field, which makes the raw bytes well defined for
//! the recorder and replay. Enumerations travel as `u8` with named constants.

use iceoryx2::prelude::ZeroCopySend;

use crate::{FixedStr, Header, Message};

/// Joints in a leg times legs: arrays indexed `3 * leg + joint` in the hardware order.
pub const NUM_JOINTS: usize = 12;
/// Capacity of [`LidarScan::ranges_m`]; `count` says how many are used.
pub const LIDAR_MAX_BEAMS: usize = 720;

macro_rules! impl_message {
    ($($t:ty),*) => {$(
        impl Message for $t {
            fn header(&self) -> &Header { &self.header }
            fn header_mut(&mut self) -> &mut Header { &mut self.header }
        }
    )*};
}

crate::for_each_message!(impl_message);

message! {
    /// What the robot (or the simulation) measures, at 500 Hz.
    pub struct LowState as "seeing_eye::LowState.v1", size = 264 {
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
    pub struct LowCmd as "seeing_eye::LowCmd.v2", size = 304 {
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
    pub struct LidarScan as "seeing_eye::LidarScan.v1", size = 2936 {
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
    pub struct SimTruth as "seeing_eye::SimTruth.v2", size = 192 {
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

message! {
    /// The trunk's linear velocity, body frame, as the locomotion controller estimates it.
    pub struct BaseVelocity as "seeing_eye::BaseVelocity.v1", size = 64 {
        pub header: Header => "",
        pub velocity_body_m_s: [f32; 3] => "m/s",
        /// One standard deviation per axis, or 0 where unknown.
        pub std_m_s: [f32; 3] => "m/s",
        /// 0: learned estimator, 1: leg kinematics and IMU.
        pub source: u8 => "",
        pub reserved: [u8; 7] => "",
    }
}

message! {
    /// External force on the trunk as the force estimator sees it.
    ///
    /// The paper's estimator is trained on push velocities, so `value` is in the estimator's
    /// units (m/s of push velocity for the paper's model); the sign and the peaks are what the
    /// tug detector uses.
    pub struct ForceEstimate as "seeing_eye::ForceEstimate.v1", size = 48 {
        pub header: Header => "",
        pub value: [f32; 3] => "model units",
        /// 1 when the estimator had a full history; 0 while it fills or when it is silent.
        pub valid: u8 => "",
        /// 0: body frame, 1: world frame.
        pub frame: u8 => "",
        pub reserved: [u8; 2] => "",
    }
}

message! {
    /// The robot's pose on the map with its covariance (x, y, yaw; row major).
    pub struct Pose2D as "seeing_eye::Pose2D.v1", size = 136 {
        pub header: Header => "",
        pub x_m: f64 => "m",
        pub y_m: f64 => "m",
        pub yaw_rad: f64 => "rad",
        pub covariance: [f64; 9] => "m^2, m rad, rad^2",
        pub particle_count: u32 => "",
        /// See [`pose_status`].
        pub status: u8 => "",
        pub reserved: [u8; 3] => "",
    }
}

/// Values of [`Pose2D::status`].
pub mod pose_status {
    pub const INITIALISING: u8 = 0;
    pub const TRACKING: u8 = 1;
    pub const LOST: u8 = 2;
}

message! {
    /// Where the planner should take the robot next.
    pub struct NavGoal as "seeing_eye::NavGoal.v1", size = 72 {
        pub header: Header => "",
        pub x_m: f64 => "m",
        pub y_m: f64 => "m",
        pub yaw_rad: f32 => "rad",
        pub tolerance_m: f32 => "m",
        /// Increments with every new goal.
        pub goal_id: u32 => "",
        /// The decision point this goal leads to, or `u32::MAX`.
        pub decision_point_id: u32 => "",
        /// 0: go, 1: stop here.
        pub kind: u8 => "",
        pub reserved: [u8; 7] => "",
    }
}

message! {
    /// A body-frame velocity command for the locomotion controller.
    pub struct VelocityCommand as "seeing_eye::VelocityCommand.v1", size = 48 {
        pub header: Header => "",
        pub vx_m_s: f32 => "m/s",
        pub vy_m_s: f32 => "m/s",
        pub wz_rad_s: f32 => "rad/s",
        pub reserved: u32 => "",
    }
}

message! {
    /// A tug the human gave, and what the intent logic did with it.
    pub struct TugEvent as "seeing_eye::TugEvent.v1", size = 56 {
        pub header: Header => "",
        /// See [`tug`]: LEFT or RIGHT.
        pub side: u8 => "",
        /// See [`tug`]: logged, acted on, refused.
        pub disposition: u8 => "",
        /// 0: force estimate, 1: raw lateral accelerometer.
        pub source: u8 => "",
        pub reserved: u8 => "",
        /// The detector's peak value (signal units).
        pub peak_value: f32 => "",
        /// When the peak was seen (publisher clock).
        pub peak_stamp_ns: u64 => "ns",
        /// The decision point it applied to, or `u32::MAX`.
        pub decision_point_id: u32 => "",
        pub reserved2: u32 => "",
    }
}

/// Values of [`TugEvent::side`] and [`TugEvent::disposition`].
pub mod tug {
    pub const LEFT: u8 = 1;
    pub const RIGHT: u8 = 2;
    pub const LOGGED: u8 = 0;
    pub const ACTED: u8 = 1;
    pub const REFUSED: u8 = 2;
}

message! {
    /// A process's own account of itself, published about twice a second on `system/health`.
    pub struct Health as "seeing_eye::Health.v1", size = 232 {
        pub header: Header => "",
        /// The node (service) name, as the supervisor knows it.
        pub node: FixedStr<32> => "",
        pub pid: u32 => "",
        /// See [`HealthState`].
        pub state: u8 => "",
        pub reserved: [u8; 3] => "",
        /// Achieved main-loop rate over the last report period.
        pub loop_rate_hz: f32 => "Hz",
        pub target_rate_hz: f32 => "Hz",
        pub iterations: u64 => "",
        /// Loop cycles that ended after their deadline.
        pub overruns: u64 => "",
        pub errors: u64 => "",
        /// Inputs rejected as malformed (NaN, out of range, bad packets).
        pub rejected_inputs: u64 => "",
        pub last_error: FixedStr<120> => "",
    }
}

/// Values of [`Health::state`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum HealthState {
    Starting = 0,
    Running = 1,
    /// Running without some input or with reduced function; `last_error` says why.
    Degraded = 2,
    Failing = 3,
    Stopping = 4,
}

impl HealthState {
    pub fn from_u8(v: u8) -> Option<Self> {
        Some(match v {
            0 => Self::Starting,
            1 => Self::Running,
            2 => Self::Degraded,
            3 => Self::Failing,
            4 => Self::Stopping,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Starting => "starting",
            Self::Running => "running",
            Self::Degraded => "degraded",
            Self::Failing => "failing",
            Self::Stopping => "stopping",
        }
    }
}
