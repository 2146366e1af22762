//! Where the robot is, where it is sent and how fast it is asked to go.

use iceoryx2::prelude::ZeroCopySend;

use crate::Header;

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
