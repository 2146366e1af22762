//! What the person asked for by the leash.

use iceoryx2::prelude::ZeroCopySend;

use crate::Header;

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
