//! Human intent. The person steers by tugging the leash; this crate tells a tug's side from
//! a 50 Hz signal (the force estimator's lateral output, or the raw lateral accelerometer),
//! and a speed cue (slow, stop, resume) from its forward output.
//!
//! - [`peakdet`]: Billauer's peak detection as the paper used it.
//! - [`tug::TugDetector`]: the paper's 2 Hz detector over the last 200 samples.
//! - [`cue::CueDetector`]: pulls back and pushes forward, every sample.

pub mod cue;
pub mod guide;
pub mod node;
pub mod peakdet;
pub mod tug;

pub use cue::{Cue, CueDetection, CueDetector, CueDetectorConfig};
pub use tug::{Side, Tug, TugDetector, TugDetectorConfig};
