//! Evaluations that drive the stack's libraries in-process, so that what is measured is
//! what runs. The `eval` binary's subcommands are thin shells over these.

pub mod demo;
pub mod force_tolerance;
pub mod localisation;
pub mod navigation;
pub mod tug_detection;
pub mod tug_signal;
