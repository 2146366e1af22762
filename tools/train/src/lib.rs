//! Training from the project's own simulation, in-process, so what is trained is what runs.
//!
//! - [`force_data`]: the force estimator's data (model-based walking under the paper's pushes).
//! - [`force_train`]: the paper's 1-D CNN in candle, MSE and Adam.
//! - [`policy_env`]: the learned controller's environment: the paper's observation, rewards,
//!   commands, terminations, pushes, friction and noise (the first part of `train policy`).
//! - [`ppo`]: PPO's parts: GAE, the clipped losses, the adaptive learning rate, the networks
//!   with the run-time controller's tensor names.

pub mod force_data;
pub mod force_train;
pub mod policy_env;
pub mod ppo;
