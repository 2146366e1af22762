//! Adaptive Monte Carlo localisation on an occupancy map from a 2D lidar.
//!
//! The filter follows the ROS navigation stack's `amcl` in its models and defaults (after
//! Thrun, Burgard and Fox, Probabilistic Robotics): an omnidirectional odometry motion model
//! (alpha1..5), the likelihood-field sensor model over a precomputed distance field (z_hit,
//! z_rand, sigma_hit, a subset of beams), low-variance resampling with KLD-sampling of the
//! particle count, and recovery by injecting random particles when the short-term fit falls
//! below the long-term fit.
//!
//! Differences on purpose, each measured with `eval localisation`:
//! - the KLD bound takes the upper standard normal quantile as a z-value (2.33 for 99%),
//!   where ROS passes the probability 0.99 itself;
//! - beams combine as a product tempered to 10 independent beams rather than ROS's
//!   `1 + sum(p^3)` (see [`LikelihoodField`]);
//! - resampling waits until the effective sample size falls below half the particles, so
//!   that hypotheses a self-similar corridor cannot yet tell apart survive.

pub mod config;
mod filter;
mod motion;
pub mod node;
mod sensor;

pub use filter::{Amcl, AmclConfig, Estimate, Particle};
pub use motion::{OdometryDelta, OmniMotionModel};
pub use sensor::LikelihoodField;

/// Wraps an angle into (-pi, pi] (the map crate's, shared with planning and intent).
pub use occupancy_map::wrap_angle;
