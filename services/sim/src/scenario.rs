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

use occupancy_map::decisions::DecisionMap;

use crate::leash::{PersonConfig, ScriptedTurn, Tug, Turn, TurnScript};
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
    /// The person's speed cues by time (`[[pull]]`: a pull back or a push forward).
    #[serde(default, rename = "pull")]
    pub pulls: Vec<crate::leash::Pull>,
    #[serde(default, rename = "push")]
    pub pushes: Vec<Push>,
    /// The person's choices at the map's decision points (they tug at each turn).
    pub route: Option<PersonRoute>,
    /// Where the walk ends, for the demo's summary.
    pub destination: Option<Destination>,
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

/// The simulated person's intent (see [`crate::leash::TurnScript`]).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PersonRoute {
    /// The decision-point file, relative to the scenario; by default the one beside the map.
    pub decisions: Option<PathBuf>,
    /// In order: at this point, tug this way. Points not listed: straight on, no tug.
    #[serde(default)]
    pub turns: Vec<Turn>,
    #[serde(default = "default_tug_force")]
    pub tug_force_n: f64,
    #[serde(default = "default_tug_duration")]
    pub tug_duration_s: f64,
    /// How far inside the decision point's radius the person tugs: 0.1 m by default, so the
    /// robot, still walking, is inside the radius when the tug is felt.
    #[serde(default = "default_inside")]
    pub tug_inside_radius_m: f64,
}

fn default_inside() -> f64 {
    0.1
}

fn default_tug_force() -> f64 {
    45.0
}
fn default_tug_duration() -> f64 {
    0.4
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Destination {
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub name: String,
    /// Within this of (x, y) and standing: arrived.
    #[serde(default = "default_arrived")]
    pub tolerance_m: f64,
}

fn default_arrived() -> f64 {
    0.6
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
            ipc_runtime::config::validate_table(p, &format!("obstacle[{i}]"), o);
        }
        ipc_runtime::config::validate_table(p, "person", &self.person);
        for (i, t) in self.tugs.iter().enumerate() {
            ipc_runtime::config::validate_table(p, &format!("tug[{i}]"), t);
        }
        for (i, t) in self.pulls.iter().enumerate() {
            ipc_runtime::config::validate_table(p, &format!("pull[{i}]"), t);
        }
        if let Some(r) = &self.route {
            if !(r.tug_force_n > 0.0 && r.tug_force_n <= 500.0) {
                p.push(Invalid::new("route.tug_force_n", "must be in (0, 500] N"));
            }
            if !(r.tug_duration_s > 0.0 && r.tug_duration_s <= 10.0) {
                p.push(Invalid::new("route.tug_duration_s", "must be in (0, 10] s"));
            }
            if !(r.tug_inside_radius_m >= 0.0 && r.tug_inside_radius_m.is_finite()) {
                p.push(Invalid::new("route.tug_inside_radius_m", "must be >= 0"));
            }
            if !self.person.enabled {
                p.push(Invalid::new(
                    "route",
                    "needs a person on the leash ([person])",
                ));
            }
            if self.map.is_none() && r.decisions.is_none() {
                p.push(Invalid::new("route", "needs a map (or route.decisions)"));
            }
        }
        if let Some(d) = &self.destination {
            if !(d.x.is_finite() && d.y.is_finite() && d.tolerance_m > 0.0) {
                p.push(Invalid::new(
                    "destination",
                    "x, y must be finite and tolerance_m positive",
                ));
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
        self.map.as_ref().map(|m| self.resolve(m))
    }

    /// Errs, naming both, unless the scenario walks on `map`: the stack names its map once
    /// (`[stack] map`) and a simulation of another floor would localise and plan against
    /// walls that are not there.
    pub fn check_walks_on(&self, map: &Path) -> Result<(), String> {
        match self.map_path() {
            Some(own) if ipc_runtime::config::same_file(&own, map) => Ok(()),
            Some(own) => Err(format!(
                "{}: the scenario walks on {}, the stack's map is {}: name a scenario on that map",
                self.source.display(),
                own.display(),
                map.display()
            )),
            None => Err(format!(
                "{}: the scenario has no map, the stack's map is {}",
                self.source.display(),
                map.display()
            )),
        }
    }

    fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.source.parent().unwrap_or(Path::new(".")).join(p)
        }
    }

    /// The decision-point file of the person's route, if the scenario has one.
    pub fn decisions_path(&self) -> Option<PathBuf> {
        let r = self.route.as_ref()?;
        match &r.decisions {
            Some(d) => Some(self.resolve(d)),
            None => self.map_path().map(|m| DecisionMap::path_beside(&m)),
        }
    }

    /// The person's route placed on the decision points; the error names the turn.
    pub fn turn_script(&self, decisions: &DecisionMap) -> Result<Option<TurnScript>, String> {
        let Some(r) = &self.route else {
            return Ok(None);
        };
        let mut turns = Vec::new();
        for (i, t) in r.turns.iter().enumerate() {
            let q = decisions.point(t.point).ok_or_else(|| {
                format!(
                    "route.turns[{i}]: no decision point {} in {}",
                    t.point,
                    decisions.source.display()
                )
            })?;
            turns.push(ScriptedTurn {
                turn: *t,
                at: nalgebra::Vector2::new(q.x_m, q.y_m),
                distance_m: (q.radius_m - r.tug_inside_radius_m).max(0.0),
            });
        }
        Ok(Some(TurnScript::new(
            turns,
            r.tug_force_n,
            r.tug_duration_s,
        )))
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
            pulls: Vec::new(),
            pushes: Vec::new(),
            route: None,
            destination: None,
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
