//! The simulated A1, as a library stepped in-process by tools and tests, and as the `sim`
//! process that stands in for the robot in the stack.

pub mod motor;
pub mod physics;

pub use motor::{MotorCommand, MotorLimits};
pub use physics::{BaseState, PhysicsConfig, SimRobot};
