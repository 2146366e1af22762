//! What the person asked for by the leash.

use iceoryx2::prelude::ZeroCopySend;

use crate::Header;

message! {
    /// A tug the human gave, and what the intent logic did with it.
    pub struct TugEvent as "seeing_eye::TugEvent.v2", size = 64 {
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
    /// The operator's hand on the leash, in simulation only (`operator/command`): from the
    /// live view's client when its config allows client publishing (never on the robot).
    /// The simulation makes its person tug; the planner follows a manual velocity while
    /// such commands keep coming.
    pub struct OperatorCommand as "seeing_eye::OperatorCommand.v1", size = 64 {
        pub header: Header => "",
        /// See [`operator`].
        pub kind: u8 => "",
        pub reserved: [u8; 3] => "",
        /// A tug's force on the handle (N) and how long it lasts (s).
        pub tug_force_n: f32 => "N",
        pub tug_duration_s: f32 => "s",
        /// A manual velocity (body frame).
        pub vx_m_s: f32 => "m/s",
        pub vy_m_s: f32 => "m/s",
        pub wz_rad_s: f32 => "rad/s",
    }
}

/// Values of [`OperatorCommand::kind`].
pub mod operator {
    /// The simulated person tugs left now.
    pub const TUG_LEFT: u8 = 1;
    /// The simulated person tugs right now.
    pub const TUG_RIGHT: u8 = 2;
    /// Follow this velocity instead of the route, while such commands keep coming.
    pub const VELOCITY: u8 = 3;
}
