//! The live view: a Foxglove WebSocket server (Foxglove's own SDK) fed from the stack's
//! topics. [`node::VizNode`] turns messages into Foxglove's well-known schemas
//! ([`scene`]); the process (`main.rs`) subscribes and serves. Topic names and what each
//! carries: [`node::channels`] and docs/live-view.md.

pub mod config;
pub mod node;
pub mod operator;
pub mod picture;
pub mod playback;
pub mod scene;
