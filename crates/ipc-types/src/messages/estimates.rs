//! What the robot's own sensors estimate: the trunk's velocity and the tug's force.

use iceoryx2::prelude::ZeroCopySend;

use crate::Header;

message! {
    /// The trunk's linear velocity, body frame, as the locomotion controller estimates it.
    pub struct BaseVelocity as "seeing_eye::BaseVelocity.v2", size = 72 {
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
    pub struct ForceEstimate as "seeing_eye::ForceEstimate.v3", size = 64 {
        pub header: Header => "",
        pub value: [f32; 3] => "model units",
        /// 1 when the estimator had a full history; 0 while it fills or when it is silent.
        pub valid: u8 => "",
        /// 0: body frame, 1: world frame.
        pub frame: u8 => "",
        /// 1 while the robot stands still on four feet: then `standing_force_n` holds the
        /// push read from the legs' statics (the network reads a gait, and a standing robot
        /// has none); 0 while it walks.
        pub standing: u8 => "",
        /// 1 while the velocity command has held steady over the last 0.5 s (0 after a
        /// change of it: the trunk's own acceleration then swings `value` as a push would).
        pub command_steady: u8 => "",
        /// While standing: the horizontal force on the trunk (x forward, y left, level body
        /// frame) since the robot stood still, from the joints' torques through the legs'
        /// Jacobians.
        pub standing_force_n: [f32; 2] => "N",
    }
}
