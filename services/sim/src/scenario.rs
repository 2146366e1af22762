//! Scenarios: a TOML file that names the map, the start pose, the obstacles, the person and
//! their tug script, scripted pushes, and the seed. Same file, same seed: the same run.
//!
//! ```toml
//! name = "hallway"
//! map = "../../maps/hallway.yaml"     # relative to this file
//! seed = 7
//! [start]
//! x = 2.5
//! y = 10.0
//! yaw_rad = 0.0
//! [[obstacle]]
//! shape = "box"
//! x = 8.0
//! y = 9.6
//! size_x = 0.5
//! size_y = 0.4
//! [person]
//! leash_length_m = 1.0
//! [[tug]]
//! at_s = 6.0
//! side = "left"
//! force_n = 40.0
//! duration_s = 0.3
//! [[push]]
//! at_s = 3.0
//! force_n = [0.0, 50.0, 0.0]
//! duration_s = 0.3
//! ```

use std::path::{Path, PathBuf};

use ipc_runtime::config::{Invalid, Validate};
use serde::Deserialize;

use crate::leash::{PersonConfig, Tug};
use crate::world::Obstacle;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    #[serde(default)]
    pub name: String,
    /// map_server YAML, relative to the scenario file. None: an open floor.
    pub map: Option<PathBuf>,
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub start: StartPose,
    #[serde(default, rename = "obstacle")]
    pub obstacles: Vec<Obstacle>,
    #[serde(default = "no_person")]
    pub person: PersonConfig,
    #[serde(default, rename = "tug")]
    pub tugs: Vec<Tug>,
    #[serde(default, rename = "push")]
    pub pushes: Vec<Push>,
    /// Where the file was read from (set by [`Scenario::load`]).
    #[serde(skip)]
    pub source: PathBuf,
}

fn no_person() -> PersonConfig {
    PersonConfig {
        enabled: false,
        ..Default::default()
    }
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartPose {
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub yaw_rad: f64,
}

/// A force on the trunk's centre of mass (world frame) for a while.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    pub at_s: f64,
    pub force_n: [f64; 3],
    pub duration_s: f64,
}

impl Validate for Scenario {
    fn validate(&self, p: &mut Vec<Invalid>) {
        if ![self.start.x, self.start.y, self.start.yaw_rad]
            .iter()
            .all(|v| v.is_finite())
        {
            p.push(Invalid::new("start", "x, y and yaw_rad must be finite"));
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            if let Err(e) = o.validate() {
                p.push(Invalid::new(format!("obstacle[{i}]"), e));
            }
        }
        if let Err(e) = self.person.validate() {
            p.push(Invalid::new("person", e));
        }
        for (i, t) in self.tugs.iter().enumerate() {
            if let Err(e) = t.validate() {
                p.push(Invalid::new(format!("tug[{i}]"), e));
            }
        }
        for (i, push) in self.pushes.iter().enumerate() {
            if !(push.at_s >= 0.0
                && push.duration_s > 0.0
                && push
                    .force_n
                    .iter()
                    .all(|f| f.is_finite() && f.abs() <= 2000.0))
            {
                p.push(Invalid::new(
                    format!("push[{i}]"),
                    "needs at_s >= 0, duration_s > 0 and |force_n| <= 2000 N",
                ));
            }
        }
    }
}

impl Scenario {
    /// Loads and validates a scenario; errors name the file and the key.
    pub fn load(path: &Path) -> Result<Self, ipc_runtime::config::ConfigError> {
        let mut s: Scenario = ipc_runtime::config::load(path)?;
        s.source = path.to_path_buf();
        Ok(s)
    }

    /// The map's path, resolved against the scenario file's folder.
    pub fn map_path(&self) -> Option<PathBuf> {
        self.map.as_ref().map(|m| {
            if m.is_absolute() {
                m.clone()
            } else {
                self.source.parent().unwrap_or(Path::new(".")).join(m)
            }
        })
    }

    /// The open floor with nobody around: what tests and benchmarks start from.
    pub fn empty() -> Self {
        Scenario {
            name: "empty".into(),
            map: None,
            seed: 0,
            start: StartPose::default(),
            obstacles: Vec::new(),
            person: no_person(),
            tugs: Vec::new(),
            pushes: Vec::new(),
            source: PathBuf::from("(built in)"),
        }
    }

    /// The push force active at `t`.
    pub fn push_force(&self, t: f64) -> nalgebra::Vector3<f64> {
        self.pushes
            .iter()
            .filter(|p| t >= p.at_s && t < p.at_s + p.duration_s)
            .map(|p| nalgebra::Vector3::from(p.force_n))
            .sum()
    }
}
