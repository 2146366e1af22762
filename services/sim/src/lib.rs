//! The simulated A1, as a library stepped in-process by tools and tests, and as the `sim`
//! process that stands in for the robot in the stack.
//!
//! - [`physics`]: the rapier3d multibody robot with motor-level PD at the physics rate.
//! - [`actuator`]: the joint motors as the robot has them (torque-speed envelope, rotor
//!   inertia, friction, the board's quantised gains), or the ideal motor; [`condition`]: the
//!   named simulated robots evaluations run on.
//! - [`sensors`]: IMU, encoders, torque estimates and foot forces with seeded noise.
//! - [`watchdog`]: what the motors do when commands stop.
//! - [`world`]: the map extruded into walls, and obstacles; [`lidar`]: the 2D scanner.
//! - [`pushes`]: the paper's training pushes as base-velocity overwrites.
//! - [`leash`]: the person on the leash and their tugs; [`scenario`]: the TOML that sets a run up.
//! - [`node`]: the process's logic without IPC.

pub mod actuator;
pub mod condition;
pub mod config;
pub mod leash;
pub mod lidar;
pub mod motor;
pub mod node;
pub mod physics;
pub mod pushes;
pub mod scenario;
pub mod seeds;
pub mod sensors;
pub mod watchdog;
pub mod world;

pub use actuator::ActuatorConfig;
pub use condition::{Condition, TrialSim};
pub use motor::{MotorCommand, MotorLimits};
pub use physics::{BaseState, PhysicsConfig, SimRobot};
