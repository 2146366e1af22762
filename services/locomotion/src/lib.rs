//! Locomotion for the A1.
//!
//! - [`Controller`]: (LowState, velocity command, force estimate) -> LowCmd, plus the base
//!   velocity estimate it publishes.
//! - [`mpc::ModelBased`]: the class of the paper's MPC baseline: a trotting gait, Raibert-style
//!   footholds, stance forces from a convex QP on the single-rigid-body model (clarabel),
//!   Jacobian-transpose torques, and a base state estimate from leg kinematics and the IMU.
//!
//! - [`policy`]: the learned policy's controller (its networks and layout are the
//!   `neural-net` crate's: weights from safetensors or ONNX).
//! - [`node`]: the process's logic without IPC (stand-up ramp, timeouts, last checks).
//! - [`trim`]: integral action on a controller's command from leg odometry and the gyroscope,
//!   what `--controller learned` runs the policy inside (the policies under-track).

pub mod config;
pub mod estimator;
pub mod mpc;
pub mod node;
pub mod policy;
pub mod qp;
pub mod trim;

use ipc_types::{ForceEstimate, LowCmd, LowState, VelocityCommand};

/// A locomotion controller.
pub trait Controller {
    /// One control step: the command to send for the newest state.
    fn step(
        &mut self,
        state: &LowState,
        command: &VelocityCommand,
        force: Option<&ForceEstimate>,
        dt_s: f64,
    ) -> LowCmd;
    /// The trunk's linear velocity, body frame, as the robot's own sensors measure it (what
    /// the process publishes on estimate/base_velocity and localisation dead-reckons on).
    fn base_velocity(&self) -> [f64; 3];
}
