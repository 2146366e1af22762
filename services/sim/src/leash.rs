//! A person on a leash: a walker who follows the robot's handle at leash length, pulling a
//! little when the leash goes taut, and who tugs left or right when a scenario (or a caller)
//! says so.

use nalgebra::{Vector2, Vector3};
use serde::Deserialize;

use crate::SimRobot;

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PersonConfig {
    pub enabled: bool,
    pub leash_length_m: f64,
    /// The person's top walking speed.
    pub walking_speed_m_s: f64,
    /// Leash stiffness and damping when taut.
    pub stiffness_n_per_m: f64,
    pub damping_n_s_per_m: f64,
    /// Most force the leash carries (the person lets go of slack beyond it).
    pub max_force_n: f64,
    /// Handle attachment on the trunk (body frame) and the height of the person's hand.
    pub handle_m: [f64; 3],
    pub hand_height_m: f64,
    /// The handler's body, a circle of this radius (m; [`HANDLER_HALF_WIDTH_M`] for a
    /// person's shoulders): walls, boxes and standing people stop it, and the leash pulls
    /// the robot back when they do. 0 (the default until the planner keeps the pair clear):
    /// a point that passes through walls. The referee measures the handler's clearance with
    /// the shoulders' width either way.
    pub body_radius_m: f64,
}

impl Default for PersonConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            leash_length_m: 1.0,
            walking_speed_m_s: 1.2,
            stiffness_n_per_m: 200.0,
            damping_n_s_per_m: 10.0,
            max_force_n: 60.0,
            handle_m: [-0.13, 0.0, 0.06],
            hand_height_m: 0.9,
            body_radius_m: 0.0,
        }
    }
}

impl ipc_runtime::config::Validate for PersonConfig {
    fn validate(&self, p: &mut Vec<ipc_runtime::config::Invalid>) {
        use ipc_runtime::config::Invalid;
        for (k, v) in [
            ("leash_length_m", self.leash_length_m),
            ("walking_speed_m_s", self.walking_speed_m_s),
            ("max_force_n", self.max_force_n),
            ("hand_height_m", self.hand_height_m),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                p.push(Invalid::new(k, format!("{v} must be positive")));
            }
        }
        for (k, v) in [
            ("stiffness_n_per_m", self.stiffness_n_per_m),
            ("damping_n_s_per_m", self.damping_n_s_per_m),
            ("body_radius_m", self.body_radius_m),
        ] {
            if v.is_nan() || v < 0.0 {
                p.push(Invalid::new(k, format!("{v} must not be negative")));
            }
        }
        if self.handle_m.iter().any(|v| !v.is_finite()) {
            p.push(Invalid::new("handle_m", "must be finite"));
        }
    }
}

/// Which way a tug pulls, seen from the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Left,
    Right,
}

/// A sideways yank on the leash: a force on the handle, perpendicular to the robot's heading.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tug {
    pub at_s: f64,
    pub side: Side,
    pub force_n: f64,
    pub duration_s: f64,
}

/// A scripted push's time, force and duration (a tug's or a pull's): the same bounds.
fn validate_timed_push(
    at_s: f64,
    force_n: f64,
    duration_s: f64,
    p: &mut Vec<ipc_runtime::config::Invalid>,
) {
    use ipc_runtime::config::Invalid;
    if at_s.is_nan() || at_s < 0.0 {
        p.push(Invalid::new("at_s", "must be >= 0"));
    }
    if !(force_n > 0.0 && force_n <= 500.0) {
        p.push(Invalid::new("force_n", "must be in (0, 500]"));
    }
    if !(duration_s > 0.0 && duration_s <= 10.0) {
        p.push(Invalid::new("duration_s", "must be in (0, 10]"));
    }
}

impl ipc_runtime::config::Validate for Tug {
    fn validate(&self, p: &mut Vec<ipc_runtime::config::Invalid>) {
        validate_timed_push(self.at_s, self.force_n, self.duration_s, p);
    }
}

/// Which way a speed cue pushes the handle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PullDirection {
    /// Back along the leash toward the hand (a pull back: slow, or stop when firm).
    Back,
    /// Forward along it (a push on a harness handle: walk on).
    Forward,
}

/// A speed cue on the leash: a pull back or a push forward along the leash's line (from the
/// handle up to the hand), building and easing over its duration (a half sine peaking at
/// `force_n`), as a person's hand does.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pull {
    pub at_s: f64,
    pub direction: PullDirection,
    pub force_n: f64,
    pub duration_s: f64,
}

impl Pull {
    /// The force along the leash toward the hand at `t` (N; negative: a push forward).
    pub fn toward_hand_n(&self, t: f64) -> f64 {
        let u = (t - self.at_s) / self.duration_s;
        if !(0.0..1.0).contains(&u) {
            return 0.0;
        }
        let sign = match self.direction {
            PullDirection::Back => 1.0,
            PullDirection::Forward => -1.0,
        };
        sign * self.force_n * (std::f64::consts::PI * u).sin()
    }
}

impl ipc_runtime::config::Validate for Pull {
    fn validate(&self, p: &mut Vec<ipc_runtime::config::Invalid>) {
        validate_timed_push(self.at_s, self.force_n, self.duration_s, p);
    }
}

/// One choice of the person's route: at this decision point, tug this way.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Turn {
    pub point: u32,
    pub side: Side,
}

/// The person's intent: where they tug on the way, and how. They tug once per listed turn, in
/// order, when the robot comes within that turn's distance of its decision point (the way a
/// person who knows the building tugs as the junction opens up); at points not listed they
/// follow on a taut leash and the robot goes straight on.
#[derive(Debug, Clone, PartialEq)]
pub struct TurnScript {
    pub turns: Vec<ScriptedTurn>,
    pub force_n: f64,
    pub duration_s: f64,
    next: usize,
}

/// A turn placed on the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptedTurn {
    pub turn: Turn,
    /// The decision point's position (world frame).
    pub at: Vector2<f64>,
    /// The person tugs when the trunk comes this near the point.
    pub distance_m: f64,
}

impl TurnScript {
    pub fn new(turns: Vec<ScriptedTurn>, force_n: f64, duration_s: f64) -> Self {
        Self {
            turns,
            force_n,
            duration_s,
            next: 0,
        }
    }

    /// Turns still to come.
    pub fn remaining(&self) -> usize {
        self.turns.len() - self.next
    }

    /// The tug due now, if the robot (its trunk at `robot_xy`) has come near the next turn.
    pub fn due(&mut self, robot_xy: Vector2<f64>, t: f64) -> Option<Tug> {
        let s = *self.turns.get(self.next)?;
        if (s.at - robot_xy).norm() > s.distance_m {
            return None;
        }
        self.next += 1;
        Some(Tug {
            at_s: t,
            side: s.turn.side,
            force_n: self.force_n,
            duration_s: self.duration_s,
        })
    }
}

/// Half a handler's shoulders (about 0.45 m across): the body walls stop, and the width the
/// referee measures the handler's clearance with.
pub const HANDLER_HALF_WIDTH_M: f64 = 0.225;

/// What stops the handler's body: the map's walls and the scenario's boxes and cylinders.
pub struct Surroundings {
    walls_and_boxes: occupancy_map::costmap::Costmap,
    /// Standing people and pillars: (x, y, radius).
    cylinders: Vec<(f64, f64, f64)>,
}

impl Surroundings {
    pub fn new(map: &occupancy_map::OccupancyMap, obstacles: &[crate::world::Obstacle]) -> Self {
        let cylinders = obstacles
            .iter()
            .filter_map(|o| match *o {
                crate::world::Obstacle::Cylinder { x, y, radius, .. } => Some((x, y, radius)),
                _ => None,
            })
            .collect();
        Self {
            walls_and_boxes: occupancy_map::costmap::Costmap::new(crate::world::with_boxes(
                map, obstacles,
            )),
            cylinders,
        }
    }

    /// Distance from (x, y) to the nearest wall, box or cylinder (m).
    pub fn clearance(&self, x: f64, y: f64) -> f64 {
        self.cylinders
            .iter()
            .map(|&(cx, cy, r)| (x - cx).hypot(y - cy) - r)
            .fold(self.walls_and_boxes.clearance(x, y), f64::min)
    }

    /// `p` moved out of anything nearer than `radius`, along the clearance's slope.
    fn push_out(&self, mut p: Vector2<f64>, radius: f64) -> Vector2<f64> {
        const H: f64 = 0.05;
        for _ in 0..4 {
            let c = self.clearance(p.x, p.y);
            if c >= radius {
                break;
            }
            let g = Vector2::new(
                self.clearance(p.x + H, p.y) - self.clearance(p.x - H, p.y),
                self.clearance(p.x, p.y + H) - self.clearance(p.x, p.y - H),
            );
            let Some(dir) = g.try_normalize(1e-9) else {
                break;
            };
            p += dir * (radius - c);
        }
        p
    }
}

/// The person and their leash.
pub struct Person {
    pub config: PersonConfig,
    pub position: Vector2<f64>,
    tugs: Vec<Tug>,
    pulls: Vec<Pull>,
    prev_stretch: f64,
    /// Where the person means to go, if they choose at decision points.
    pub route: Option<TurnScript>,
    /// Tugs begun so far (scripted and chosen).
    pub tugs_given: u32,
    /// The force applied in the last update (world frame, leash and tug together).
    pub last_force_world_n: Vector3<f64>,
    /// What stops the body (none: an open floor).
    pub surroundings: Option<Surroundings>,
}

impl Person {
    /// Standing at leash length behind the robot.
    pub fn behind(robot: &SimRobot, config: PersonConfig) -> Self {
        let handle = Self::handle_world(robot, &config);
        let heading = robot.base().orientation * Vector3::x();
        let back = -Vector2::new(heading.x, heading.y)
            .try_normalize(1e-9)
            .unwrap_or(Vector2::x());
        Self {
            position: handle.xy() + back * (config.leash_length_m * 0.95),
            config,
            tugs: Vec::new(),
            pulls: Vec::new(),
            prev_stretch: 0.0,
            route: None,
            tugs_given: 0,
            last_force_world_n: Vector3::zeros(),
            surroundings: None,
        }
    }

    fn handle_world(robot: &SimRobot, config: &PersonConfig) -> Vector3<f64> {
        let b = robot.base();
        b.position_m + b.orientation * Vector3::from(config.handle_m)
    }

    /// Schedules a tug (scenario scripts and tests use this).
    pub fn tug(&mut self, tug: Tug) {
        self.tugs.push(tug);
    }

    /// Schedules a speed cue (scenario scripts and tests use this).
    pub fn pull(&mut self, pull: Pull) {
        self.pulls.push(pull);
    }

    /// The speed cues' force along the leash toward the hand at `t` (N; negative: forward).
    pub fn pull_n(&self, t: f64) -> f64 {
        self.pulls.iter().map(|p| p.toward_hand_n(t)).sum()
    }

    /// The tug force active at `t` (world frame), if any.
    pub fn tug_force(&self, robot: &SimRobot, t: f64) -> Vector3<f64> {
        let heading = robot.base().orientation * Vector3::x();
        let left = Vector3::new(-heading.y, heading.x, 0.0)
            .try_normalize(1e-9)
            .unwrap_or(Vector3::y());
        left * self.tug_lateral_n(t)
    }

    /// The tugs' force at `t` along the robot's left (N, negative to the right): what the
    /// person means, without the leash's own pull.
    pub fn tug_lateral_n(&self, t: f64) -> f64 {
        self.tugs
            .iter()
            .filter(|g| t >= g.at_s && t < g.at_s + g.duration_s)
            .map(|g| g.force_n * if g.side == Side::Left { 1.0 } else { -1.0 })
            .sum()
    }

    /// Walks for `dt` and applies the leash's pull (and any tug) to the robot for its next
    /// step. Returns the force applied (world frame).
    pub fn update(&mut self, robot: &mut SimRobot, t: f64, dt: f64) -> Vector3<f64> {
        if !self.config.enabled {
            return Vector3::zeros();
        }
        let c = self.config;
        let handle = Self::handle_world(robot, &c);
        if let Some(tug) = self
            .route
            .as_mut()
            .and_then(|r| r.due(robot.base().position_m.xy(), t))
        {
            self.tugs.push(tug);
        }
        self.tugs_given = self.tugs.iter().filter(|g| g.at_s <= t).count() as u32;
        let to_handle = handle.xy() - self.position;
        let dist = to_handle.norm();
        // Walk toward the handle until the leash is just slack.
        let want = dist - c.leash_length_m * 0.95;
        if want > 0.0 {
            let step = want.min(c.walking_speed_m_s * dt);
            let mut next = self.position + to_handle / dist * step;
            if let (Some(world), true) = (&self.surroundings, c.body_radius_m > 0.0) {
                // Walls and boxes stop the body; it slides along them.
                next = world.push_out(next, c.body_radius_m);
                if world.clearance(next.x, next.y) < c.body_radius_m - 0.02 {
                    // Wedged (a corner the slide cannot clear): the handler stays put.
                    next = self.position;
                }
            }
            self.position = next;
        }
        let hand = Vector3::new(self.position.x, self.position.y, c.hand_height_m);
        let leash = hand - handle;
        let length = leash.norm();
        let stretch = (length - c.leash_length_m).max(0.0);
        let stretch_rate = (stretch - self.prev_stretch) / dt;
        self.prev_stretch = stretch;
        let mut force = Vector3::zeros();
        if stretch > 0.0 && length > 1e-9 {
            let pull = (c.stiffness_n_per_m * stretch + c.damping_n_s_per_m * stretch_rate)
                .clamp(0.0, c.max_force_n);
            force += leash / length * pull;
        }
        force += self.tug_force(robot, t);
        let cue_n = self.pull_n(t);
        if cue_n != 0.0 && length > 1e-9 {
            force += leash / length * cue_n;
        }
        self.last_force_world_n = force;
        if force != Vector3::zeros() {
            robot.add_force_at_trunk_point(force, Vector3::from(c.handle_m));
        }
        force
    }
}

#[cfg(test)]
mod body_tests {
    use super::*;

    /// Free floor west of x = 2 m, a wall from there (0.1 m cells), 4 x 2 m.
    fn room_with_wall() -> occupancy_map::OccupancyMap {
        let rows: Vec<String> = (0..20)
            .map(|_| (0..40).map(|c| if c >= 20 { '#' } else { '.' }).collect())
            .collect();
        let refs: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
        occupancy_map::OccupancyMap::from_rows(&refs, 0.1, [0.0, 0.0, 0.0])
    }

    #[test]
    fn a_wall_stops_the_handlers_body_at_its_shoulders() {
        let world = Surroundings::new(&room_with_wall(), &[]);
        let r = HANDLER_HALF_WIDTH_M;
        // Walked into the wall: out again, the shoulders' half width from its face (x = 2 m;
        // the field is measured between cell centres, a cell's half either way).
        let p = world.push_out(Vector2::new(1.95, 1.0), r);
        assert!(p.x <= 2.0 - r + 0.05 + 1e-9 && p.x >= 2.0 - r - 0.1, "{p}");
        assert!((p.y - 1.0).abs() < 1e-6, "slid straight out: {p}");
        // In the open it is left where it is.
        let q = world.push_out(Vector2::new(1.0, 1.0), r);
        assert_eq!(q, Vector2::new(1.0, 1.0));
        // A standing person (a cylinder) is as solid.
        let world = Surroundings::new(
            &room_with_wall(),
            &[crate::world::Obstacle::Cylinder {
                x: 1.0,
                y: 1.0,
                radius: 0.25,
                height: 1.7,
            }],
        );
        let p = world.push_out(Vector2::new(1.3, 1.0), r);
        assert!(p.x >= 1.0 + 0.25 + r - 0.06, "{p}");
    }
}
