//! The messages of the architecture's process table (README), one file per topic family:
//! `robot` (state, command, lidar, simulation truth), `estimates`, `navigation` (pose, goal,
//! velocity command), `intent` (tugs) and `system` (health).
//!
//! Layouts are packed by hand so that no struct has implicit padding (the `no_padding` test
//! checks it): every byte of a message is a field, which makes the raw bytes well defined for
//! the recorder and replay. Enumerations travel as `u8` with named constants.

use crate::{Header, Message};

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

mod estimates;
mod intent;
mod navigation;
mod robot;
mod system;

pub use estimates::*;
pub use intent::*;
pub use navigation::*;
pub use robot::*;
pub use system::*;
