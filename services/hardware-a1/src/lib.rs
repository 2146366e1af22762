//! The Unitree A1 over its own low-level UDP protocol.
//!
//! - [`wire`]: the SDK 3.2/3.3 packets (LowCmd 610 bytes, LowState 771) and their CRC.
//! - [`safety`]: the gate every command passes: ramp, watchdog, clamps, torque and power
//!   guards, tilt cut-off, dry run.
//! - [`bridge`]: the process's logic without sockets or IPC.
//! - [`config`] reads `config/hardware/a1.toml`.

pub mod bridge;
pub mod config;
pub mod safety;
pub mod wire;
