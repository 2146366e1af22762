use iceoryx2::prelude::ZeroCopySend;

use crate::schema::{FieldKind, SchemaType};

message! {
    /// The first field of every message.
    pub struct Header as "seeing_eye::Header.v2", size = 40 {
        /// Publisher's CLOCK_MONOTONIC when the message was sent: what latencies, rates and
        /// time-outs are measured in (it never jumps).
        pub stamp_ns: u64 => "ns",
        /// Simulation time, or -1 where no simulation is involved.
        pub sim_time_ns: i64 => "ns",
        /// Publisher's CLOCK_REALTIME at the same instant, ns since the Unix epoch (0: not
        /// stamped): what people and viewers read (Foxglove, the recorder's MCAP log times),
        /// and comparable between hosts whose clocks are synchronised.
        pub wall_time_ns: i64 => "ns",
        /// Per publisher, +1 per message, from 0.
        pub seq: u64 => "",
        /// Identifies the publisher: `pid << 8 | publisher index in that process`.
        pub publisher_id: u32 => "",
        /// Reserved, zero.
        pub flags: u32 => "",
    }
}

impl Header {
    /// The robot's clock: the simulation's time where there is one, else the publish stamp.
    /// Controllers and estimators take their time steps from this: a simulation that fell
    /// behind catches up in a burst of steps whose wall-clock gaps are not the time the robot
    /// moved (the velocity estimate read 25% low on those gaps in the real-time demo).
    pub fn robot_time_ns(&self) -> u64 {
        match u64::try_from(self.sim_time_ns) {
            Ok(t) if t > 0 => t,
            _ => self.stamp_ns,
        }
    }

    /// The process id encoded in `publisher_id`.
    pub fn publisher_pid(&self) -> u32 {
        self.publisher_id >> 8
    }
}

/// A NUL-padded UTF-8 string of at most `N - 1` bytes, for names in messages.
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Eq, ZeroCopySend)]
pub struct FixedStr<const N: usize>(pub [u8; N]);

impl<const N: usize> FixedStr<N> {
    /// Truncates at a character boundary to fit.
    pub fn new(s: &str) -> Self {
        let mut out = [0u8; N];
        let mut end = s.len().min(N.saturating_sub(1));
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        out[..end].copy_from_slice(&s.as_bytes()[..end]);
        Self(out)
    }

    pub fn as_str(&self) -> &str {
        let end = self.0.iter().position(|&c| c == 0).unwrap_or(N);
        match core::str::from_utf8(&self.0[..end]) {
            Ok(s) => s,
            Err(e) => core::str::from_utf8(&self.0[..e.valid_up_to()]).unwrap_or(""),
        }
    }
}

impl<const N: usize> Default for FixedStr<N> {
    fn default() -> Self {
        Self([0; N])
    }
}

impl<const N: usize> core::fmt::Debug for FixedStr<N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        core::fmt::Debug::fmt(self.as_str(), f)
    }
}

impl<const N: usize> SchemaType for FixedStr<N> {
    const KIND: FieldKind = FieldKind::Str;
    const COUNT: usize = N;
    const IS_ARRAY: bool = false;
}
