//! `locomotion --config FILE` (config/locomotion.toml): the process's settings.

use ipc_runtime::config::{Invalid, Validate};

use crate::trim::TrackingTrimConfig;

/// Every table optional; the defaults are config/locomotion.toml's values.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocomotionConfig {
    /// The tracking trim around the learned policy (`--controller learned`).
    pub tracking_trim: TrackingTrimConfig,
}

impl Validate for LocomotionConfig {
    fn validate(&self, problems: &mut Vec<Invalid>) {
        self.tracking_trim.validate("tracking_trim.", problems);
    }
}
