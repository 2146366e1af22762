//! Training from the project's own simulation, in-process, so what is trained is what runs.
//!
//! - [`bench`]: `train bench-env`, the training environment's steps per second.
//! - [`dagger`]: the warm start by imitation of the model-based controller, and the rollout
//!   that measures a policy.
//! - [`force_data`]: the force estimator's data (model-based walking under the paper's pushes).
//! - [`force_train`]: the paper's 1-D CNN in candle, MSE and Adam.
//! - [`policy_env`]: the learned controller's environment: the paper's observation, rewards,
//!   commands, terminations, pushes, friction and noise (the first part of `train policy`).
//! - [`ppo`]: PPO's parts: GAE, the clipped losses, the adaptive learning rate, the networks
//!   with the run-time controller's tensor names.
//! - [`plot`]: `train plot`, a run's CSV as SVG panels.
//! - [`ship`]: `train ship`, a finished run into `config/models/` with its whole command chain.
//! - [`windows`]: `train windows`, a run's CSV summed over windows of iterations (falls per
//!   simulated minute, mean KL and learning rate).
//! - [`policy_train`]: `train policy`'s loop: rollouts on threads, PPO, both estimators,
//!   checkpoints that resume exactly.

pub mod bench;
pub mod dagger;
pub mod force_data;
pub mod force_train;
pub mod plot;
pub mod policy_env;
pub mod policy_train;
pub mod ppo;
pub mod ship;
pub mod windows;
