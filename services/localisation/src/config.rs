//! The localisation process's configuration (`config/localisation.toml`).

use std::path::PathBuf;

use ipc_runtime::config::{Invalid, Validate};
use serde::Deserialize;

use crate::AmclConfig;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalisationConfig {
    /// map_server YAML, relative to the working directory.
    pub map: PathBuf,
    /// Where the robot starts (x, y, yaw); none: global localisation.
    pub initial_pose: Option<[f64; 3]>,
    #[serde(default)]
    pub amcl: AmclConfig,
}

impl Validate for LocalisationConfig {
    fn validate(&self, p: &mut Vec<Invalid>) {
        if let Some(pose) = self.initial_pose {
            if pose.iter().any(|v| !v.is_finite()) {
                p.push(Invalid::new("initial_pose", "values must be finite"));
            }
        }
        for (k, why) in self.amcl.validate() {
            p.push(Invalid::new(format!("amcl.{k}"), why));
        }
    }
}
