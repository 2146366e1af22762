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
    /// A process that restarts within this long of its last pose (a crash, a `kill -9`)
    /// starts from that pose, not from `initial_pose` (0: never). The pose is kept in a file
    /// per IPC prefix in the temp folder, removed by the supervisor when a stack
    /// starts and stops (not by a clean exit: SIGTERM also replaces a process mid-walk).
    #[serde(default = "default_resume")]
    pub resume_within_s: f64,
}

fn default_resume() -> f64 {
    5.0
}

impl Validate for LocalisationConfig {
    fn validate(&self, p: &mut Vec<Invalid>) {
        if let Some(pose) = self.initial_pose {
            if pose.iter().any(|v| !v.is_finite()) {
                p.push(Invalid::new("initial_pose", "values must be finite"));
            }
        }
        if !(self.resume_within_s >= 0.0 && self.resume_within_s.is_finite()) {
            p.push(Invalid::new("resume_within_s", "must be >= 0 (s)"));
        }
        ipc_runtime::config::validate_table(p, "amcl", &self.amcl);
    }
}

/// The last pose, kept on disk (an [`ipc_runtime::StateFile`]) so that a restarted process
/// picks up where the killed one was.
pub struct PoseFile {
    file: ipc_runtime::StateFile,
}

impl PoseFile {
    /// The file of the stack under this IPC prefix.
    pub fn for_prefix(prefix: &str) -> Self {
        Self {
            file: ipc_runtime::StateFile::for_prefix(prefix, "localisation"),
        }
    }

    pub fn path(&self) -> &std::path::Path {
        &self.file.path
    }

    pub fn save(&self, pose: [f64; 3]) -> std::io::Result<()> {
        self.file
            .save(&format!("{} {} {}\n", pose[0], pose[1], pose[2]))
    }

    /// The saved pose if the file was written within `max_age_s` and holds three finite
    /// numbers.
    pub fn load_fresh(&self, max_age_s: f64) -> Option<[f64; 3]> {
        let text = self.file.load_fresh(max_age_s)?;
        let v: Vec<f64> = text
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()
            .ok()?;
        match v[..] {
            [x, y, yaw] if v.iter().all(|a| a.is_finite()) => Some([x, y, yaw]),
            _ => None,
        }
    }

    pub fn remove(&self) {
        self.file.remove();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_saved_pose_is_read_back_while_fresh_and_garbage_is_not() {
        let f = PoseFile::for_prefix(&format!("test_{}_", std::process::id()));
        f.save([1.5, -2.0, 0.25]).unwrap();
        assert_eq!(f.load_fresh(5.0), Some([1.5, -2.0, 0.25]));
        std::thread::sleep(std::time::Duration::from_millis(30));
        assert_eq!(f.load_fresh(0.01), None, "too old");
        std::fs::write(f.path(), "1.0 NaN 2.0").unwrap();
        assert_eq!(f.load_fresh(5.0), None);
        std::fs::write(f.path(), "1.0 2.0").unwrap();
        assert_eq!(f.load_fresh(5.0), None);
        f.remove();
        assert_eq!(f.load_fresh(5.0), None);
    }
}
