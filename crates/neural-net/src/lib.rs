//! The networks the stack runs, written out without an ML runtime so a process loads in
//! milliseconds and steps in microseconds, and the training tool (candle) builds the same
//! networks under the same tensor names.
//!
//! - [`Mlp`]: dense layers with ELU between them (the policy's actor and velocity estimator),
//!   weights from safetensors or, through [`onnx`], from ONNX.
//! - [`cnn::ForceCnn`]: the paper's 1-D CNN force estimator over [`window::StateWindow`].
//! - [`observation`]: the 48-value observation, the 42-value state and its 50 Hz
//!   [`observation::StateSampler`], actions to PD targets, the left-right mirror.
//! - [`weights`]: safetensors tensors with their shapes checked, and why a file was refused.
//!
//! Locomotion, the force estimator and the training tool all use these; none of them owns
//! them.

pub mod cnn;
mod mlp;
pub mod observation;
pub mod onnx;
pub mod weights;
pub mod window;

pub use cnn::{ForceCnn, HISTORY};
pub use mlp::{elu, Mlp};
pub use weights::{read_f32, WeightsError};
pub use window::StateWindow;
