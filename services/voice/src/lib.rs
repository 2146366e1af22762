//! The handler's voice. A blind handler cannot read the log: what the guide decides has to
//! reach them in sound, briefly and when it matters.
//!
//! - [`config`]: the process's settings and the phrase file (`config/voice/phrases.toml`,
//!   one line per thing said, for a person to edit or translate).
//! - [`node`]: which message means which phrase, and when to keep quiet (the same thing
//!   is not said twice in a few seconds).
//! - [`speaker`]: espeak-ng, one phrase at a time with warnings first, or the log.

pub mod config;
pub mod node;
pub mod speaker;

pub use config::{Phrases, VoiceConfig};
pub use node::{Cue, Utterance, VoiceNode};
pub use speaker::{Engine, Speaker};
