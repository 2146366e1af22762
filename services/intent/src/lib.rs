//! Human intent. The person steers by tugging the leash; this crate tells a tug's side from
//! a 50 Hz signal (the force estimator's lateral output, or the raw lateral accelerometer).
//!
//! - [`peakdet`]: Billauer's peak detection as the paper used it.
//! - [`tug::TugDetector`]: the paper's 2 Hz detector over the last 200 samples.

pub mod guide;
pub mod node;
pub mod peakdet;
pub mod tug;

pub use tug::{Side, Tug, TugDetector, TugDetectorConfig};
