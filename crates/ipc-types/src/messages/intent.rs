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
    /// A speed cue the handler gave on the leash (a pull back, a firm pull back, a push
    /// forward), read from the force estimate's forward value, and the speed the guide keeps
    /// from it: the planner scales its speed limits by `speed_scale` until the next cue.
    pub struct CueEvent as "seeing_eye::CueEvent.v1", size = 64 {
        pub header: Header => "",
        /// See [`cue`]: SLOW, STOP or RESUME.
        pub cue: u8 => "",
        /// See [`tug`]: logged or acted on.
        pub disposition: u8 => "",
        /// 1: read from a standing robot's legs (`ForceEstimate::standing_force_n`);
        /// 0: from the walking estimate.
        pub standing: u8 => "",
        pub reserved: u8 => "",
        /// The detector's extreme forward value over the cue (signal units: 1 = 100 N;
        /// negative: a pull back).
        pub peak_value: f32 => "",
        /// When the cue was confirmed (publisher clock).
        pub stamp_confirmed_ns: u64 => "ns",
        /// The share of the planner's speed limits to keep from now on (0: stand; 1: full).
        pub speed_scale: f32 => "",
        pub reserved2: u32 => "",
    }
}

/// Values of [`CueEvent::cue`].
pub mod cue {
    /// A pull back: walk slower.
    pub const SLOW: u8 = 1;
    /// A firm pull back: stop where you stand.
    pub const STOP: u8 = 2;
    /// A push forward: walk on at full speed.
    pub const RESUME: u8 = 3;

    /// The cue's name in logs and result lines.
    pub fn name(code: u8) -> &'static str {
        match code {
            SLOW => "slow",
            STOP => "stop",
            RESUME => "resume",
            _ => "unknown",
        }
    }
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
