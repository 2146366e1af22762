//! The processes' health, for the supervisor.

use iceoryx2::prelude::ZeroCopySend;

use crate::{FixedStr, Header};

message! {
    /// A process's own account of itself, published about twice a second on `system/health`.
    pub struct Health as "seeing_eye::Health.v2", size = 240 {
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
