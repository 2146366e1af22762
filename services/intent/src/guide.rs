//! The guide's route logic: follow the corridor to the next decision point; near it, take
//! the person's LEFT or RIGHT tug (by the direction the robot arrives from) to choose the
//! exit; with no tug, go straight on or the only way, or wait at the point for a tug where
//! there is none. Tugs away from decision points are logged, not acted on.
//!
//! Intelligent disobedience: a tug toward a way that is not there (a wall on the map) or
//! that the live scan shows blocked is refused, and the refusal is reported, so a person is
//! never led into a wall. A way counts as blocked when the route to it through what the
//! scan sees is gone, or much longer than on the map (a box that leaves room to pass is not
//! a blockage; a corridor closed off is, even where the building's loop would go round).
//! The chosen way is checked again on reaching the point, where the robot sees into it.

use ipc_types::{tug, NavGoal, TugEvent};
use occupancy_map::costmap::{CostParams, CostToGo, Costmap};
use occupancy_map::decisions::{Choice, DecisionMap, Target};
use occupancy_map::OccupancyMap;
use occupancy_map::Pose;
use serde::Deserialize;

use crate::tug::Side;

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GuideConfig {
    /// Within this of a decision point the robot has reached it and takes the chosen exit
    /// (before the planner stops there, so the walk flows through).
    pub reach_m: f64,
    /// Goal tolerance sent to the planner for decision points.
    pub point_tolerance_m: f64,
    /// ... and for the place where a walk ends.
    pub goal_tolerance_m: f64,
    /// Half the width the robot needs: passages narrower than twice this are closed.
    pub half_width_m: f64,
    /// A way is blocked when the route through the scan's obstacles is longer than
    /// `detour_factor` times the map's route plus `detour_slack_m`.
    pub detour_factor: f64,
    pub detour_slack_m: f64,
    /// Scan returns further than this are not obstacles.
    pub scan_range_m: f64,
    /// Lidar pose on the body (x, y, yaw).
    pub laser_pose: [f64; 3],
    /// The first decision point to walk to; by default the nearest one ahead.
    pub start_point: Option<u32>,
    /// A tug that comes after the robot went straight on at a decision point, while it is
    /// still inside that point's radius, turns there. The detector reports a tug up to a
    /// second after the person gave it, and people tug as the robot arrives: without this
    /// such tugs were only logged and the walk went on the wrong way.
    pub late_tugs: bool,
    /// What a slow cue (a pull back on the leash) keeps of the planner's speed limits; a
    /// firm pull stops the robot, a push forward gives it back its full speed.
    pub slow_speed_scale: f64,
    /// Whether the guide acts on the handler's speed cues (else they are found, published
    /// as logged, and change nothing). Off by default: on the stack's walks the detector
    /// stops about one walk in three where no cue was given (docs/force-estimation.md,
    /// "Speed cues").
    pub act_on_cues: bool,
}

impl Default for GuideConfig {
    fn default() -> Self {
        Self {
            reach_m: 0.8,
            point_tolerance_m: 0.5,
            goal_tolerance_m: 0.4,
            half_width_m: 0.25,
            detour_factor: 1.5,
            detour_slack_m: 3.0,
            scan_range_m: 4.0,
            laser_pose: [0.1, 0.0, 0.0],
            start_point: None,
            late_tugs: true,
            slow_speed_scale: 0.5,
            act_on_cues: false,
        }
    }
}

impl ipc_runtime::config::Validate for GuideConfig {
    fn validate(&self, p: &mut Vec<ipc_runtime::config::Invalid>) {
        use ipc_runtime::config::Invalid;
        for (k, v) in [
            ("reach_m", self.reach_m),
            ("point_tolerance_m", self.point_tolerance_m),
            ("goal_tolerance_m", self.goal_tolerance_m),
            ("half_width_m", self.half_width_m),
            ("scan_range_m", self.scan_range_m),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                p.push(Invalid::new(k, format!("{v} must be positive")));
            }
        }
        if !(self.detour_factor >= 1.0 && self.detour_factor.is_finite()) {
            p.push(Invalid::new("detour_factor", "must be at least 1"));
        }
        if !(self.detour_slack_m >= 0.0 && self.detour_slack_m.is_finite()) {
            p.push(Invalid::new("detour_slack_m", "must be at least 0"));
        }
        if self.laser_pose.iter().any(|v| !v.is_finite()) {
            p.push(Invalid::new("laser_pose", "must be finite"));
        }
        if !(self.slow_speed_scale > 0.0 && self.slow_speed_scale <= 1.0) {
            p.push(Invalid::new(
                "slow_speed_scale",
                format!("must be in (0, 1], got {}", self.slow_speed_scale),
            ));
        }
    }
}

/// Where the guide is in the walk.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Phase {
    /// No pose yet.
    Starting,
    /// Walking to a decision point, arriving along `heading_rad`; `chosen` is the exit a tug
    /// picked on the way.
    ToPoint {
        id: u32,
        heading_rad: f64,
        chosen: Option<Choice>,
    },
    /// At a decision point with no way straight on: holding until a tug picks one.
    Waiting { id: u32, heading_rad: f64 },
    /// Walking to where the walk ends.
    ToGoal { x_m: f64, y_m: f64, name: String },
    /// There (or nowhere to go): holding.
    Holding { x_m: f64, y_m: f64, why: String },
}

/// What [`Guide::snapshot`] keeps.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Snapshot {
    goal_id: u32,
    phase: Phase,
    goal: Option<SavedGoal>,
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SavedGoal {
    x_m: f64,
    y_m: f64,
    yaw_rad: f64,
    tolerance_m: f64,
    point: Option<u32>,
    stop: bool,
}

/// What a tug became.
#[derive(Debug, Clone, PartialEq)]
pub struct TugOutcome {
    pub event: TugEvent,
    /// Why it was refused, for the log and Health.
    pub refusal: Option<String>,
}

pub struct Guide {
    pub config: GuideConfig,
    pub decisions: DecisionMap,
    /// The map alone, for the route a way should take...
    on_map: Costmap,
    /// ... and with what the scans have shown, for the route it does take.
    live: Costmap,
    phase: Phase,
    goal: Option<NavGoal>,
    goal_id: u32,
    pose: Option<Pose>,
    /// Goals to publish, oldest first.
    outbox: Vec<NavGoal>,
    /// What the guide decided on its own that a person should hear of (a way found closed
    /// on arrival), for the log and Health.
    pub notes: Vec<String>,
    /// The tug that chose the exit of the point ahead.
    accepted: Option<TugEvent>,
    /// Tug outcomes the route produced by itself (a chosen way found blocked on arrival).
    pub late_refusals: Vec<TugOutcome>,
    /// The decision point the robot last went straight on at (its id and the arrival
    /// heading), while the robot is inside its radius: a late tug still turns there.
    passed: Option<(u32, f64)>,
}

fn side_choice(side: Side) -> Choice {
    match side {
        Side::Left => Choice::Left,
        Side::Right => Choice::Right,
    }
}

fn choice_name(c: Choice) -> &'static str {
    match c {
        Choice::Left => "left",
        Choice::Right => "right",
        Choice::Straight => "straight on",
    }
}

impl Guide {
    pub fn new(map: OccupancyMap, decisions: DecisionMap, config: GuideConfig) -> Self {
        Self {
            config,
            decisions,
            live: Costmap::new(map.clone()),
            on_map: Costmap::new(map),
            phase: Phase::Starting,
            goal: None,
            goal_id: 0,
            pose: None,
            outbox: Vec::new(),
            late_refusals: Vec::new(),
            accepted: None,
            notes: Vec::new(),
            passed: None,
        }
    }

    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    /// Where the walk stands, for a guide that replaces this one ([`Guide::resume`]): the
    /// phase, the goal last published and its id. What it leaves out: a tug accepted for the
    /// point ahead is kept as the phase's choice, but not the tug event itself (so a way found
    /// closed on arrival after a restart is not reported as that tug's late refusal).
    pub fn snapshot(&self) -> String {
        let goal = self.goal.map(|g| SavedGoal {
            x_m: g.x_m,
            y_m: g.y_m,
            yaw_rad: g.yaw_rad as f64,
            tolerance_m: g.tolerance_m as f64,
            point: (g.decision_point_id != u32::MAX).then_some(g.decision_point_id),
            stop: g.kind == 1,
        });
        toml::to_string(&Snapshot {
            goal_id: self.goal_id,
            phase: self.phase.clone(),
            goal,
        })
        .unwrap_or_default()
    }

    /// Takes up a walk where a [`Guide::snapshot`] left it: the same phase, and its goal
    /// published again (with the next id, so the planner takes it as new). Refuses a
    /// snapshot that names a point this map does not have.
    pub fn resume(&mut self, snapshot: &str) -> Result<(), String> {
        let s: Snapshot = toml::from_str(snapshot).map_err(|e| e.to_string())?;
        let known = |id: u32| self.decisions.point(id).is_some();
        match &s.phase {
            Phase::ToPoint { id, .. } | Phase::Waiting { id, .. } if !known(*id) => {
                return Err(format!("decision point {id} is not on this map"));
            }
            _ => {}
        }
        if let Some(p) = s.goal.as_ref().and_then(|g| g.point) {
            if !known(p) {
                return Err(format!("decision point {p} is not on this map"));
            }
        }
        self.phase = s.phase;
        self.goal_id = s.goal_id;
        if let Some(g) = s.goal {
            self.publish(g.x_m, g.y_m, g.yaw_rad, g.tolerance_m, g.point, g.stop);
        }
        Ok(())
    }

    /// The goal last published.
    pub fn goal(&self) -> Option<&NavGoal> {
        self.goal.as_ref()
    }

    /// Goals produced since the last call, to publish in order.
    pub fn take_goals(&mut self) -> Vec<NavGoal> {
        std::mem::take(&mut self.outbox)
    }

    /// The live scan, taken at the current pose: what may block a way (remembered until a
    /// later beam sees through it).
    pub fn on_scan(&mut self, scan: &ipc_types::LidarScan) {
        if let Some(p) = self.pose {
            let rays: Vec<ipc_types::ScanRay> = scan
                .world_rays(
                    [p.x_m, p.y_m, p.yaw_rad],
                    self.config.laser_pose,
                    self.config.scan_range_m,
                )
                .collect();
            let half = self.config.scan_range_m + 0.5;
            self.live.update_scan(&rays, p.x_m, p.y_m, half);
        }
    }

    fn publish(
        &mut self,
        x_m: f64,
        y_m: f64,
        yaw_rad: f64,
        tolerance_m: f64,
        point: Option<u32>,
        stop: bool,
    ) {
        self.goal_id += 1;
        let g = NavGoal {
            x_m,
            y_m,
            yaw_rad: yaw_rad as f32,
            tolerance_m: tolerance_m as f32,
            goal_id: self.goal_id,
            decision_point_id: point.unwrap_or(u32::MAX),
            kind: u8::from(stop),
            ..Default::default()
        };
        self.goal = Some(g);
        self.outbox.push(g);
    }

    fn go_to(&mut self, from: (f64, f64), target: Target, name: &str) {
        let (tx, ty) = self.decisions.position(target).expect("validated target");
        let heading = (ty - from.1).atan2(tx - from.0);
        match target {
            Target::Point(id) => {
                self.phase = Phase::ToPoint {
                    id,
                    heading_rad: heading,
                    chosen: None,
                };
                let tol = self.config.point_tolerance_m;
                self.publish(tx, ty, heading, tol, Some(id), false);
            }
            Target::Goal { x_m, y_m } => {
                self.phase = Phase::ToGoal {
                    x_m,
                    y_m,
                    name: name.to_string(),
                };
                let tol = self.config.goal_tolerance_m;
                self.publish(x_m, y_m, heading, tol, None, false);
            }
        }
    }

    fn hold(&mut self, x_m: f64, y_m: f64, point: Option<u32>, why: String) {
        self.phase = Phase::Holding { x_m, y_m, why };
        let tol = self.config.point_tolerance_m;
        self.publish(x_m, y_m, 0.0, tol, point, true);
    }

    /// The first point: the configured one, or the nearest point ahead (within 45 degrees of
    /// the robot's heading) in plain sight on the map.
    fn first_point(&self, p: Pose) -> Option<u32> {
        if let Some(id) = self.config.start_point {
            return self.decisions.point(id).map(|q| q.id);
        }
        self.decisions
            .first_ahead(&self.on_map.map, p.x_m, p.y_m, p.yaw_rad)
    }

    /// A new pose: advances the walk.
    pub fn on_pose(&mut self, p: Pose) {
        self.pose = Some(p);
        if let Some((id, _)) = self.passed {
            if !self.inside(id, p) {
                self.passed = None;
            }
        }
        match self.phase.clone() {
            Phase::Starting => match self.first_point(p) {
                Some(id) => self.go_to((p.x_m, p.y_m), Target::Point(id), ""),
                None => self.hold(
                    p.x_m,
                    p.y_m,
                    None,
                    "no decision point ahead in sight: waiting".into(),
                ),
            },
            Phase::ToPoint {
                id,
                heading_rad,
                chosen,
            } => {
                let q = self.decisions.point(id).expect("validated").clone();
                if (q.x_m - p.x_m).hypot(q.y_m - p.y_m) > self.config.reach_m {
                    return;
                }
                let exit = q
                    .arrival(heading_rad)
                    .and_then(|a| a.exit(chosen.unwrap_or(Choice::Straight)).cloned());
                match exit {
                    Some(e) => {
                        if let Some(why) = self.blocked(&q, e.target) {
                            self.notes.push(format!(
                                "at {}: the way {} is closed ({why}): waiting for a tug",
                                q.name,
                                choice_name(chosen.unwrap_or(Choice::Straight))
                            ));
                            if let (Some(c), Some(mut ev)) = (chosen, self.accepted.take()) {
                                ev.disposition = tug::REFUSED;
                                self.late_refusals.push(TugOutcome {
                                    event: ev,
                                    refusal: Some(format!(
                                        "{} at {}: {why} (seen on arrival)",
                                        choice_name(c),
                                        q.name
                                    )),
                                });
                            }
                            self.wait_at(&q, heading_rad);
                        } else {
                            self.accepted = None;
                            self.go_to((q.x_m, q.y_m), e.target, &e.name);
                            if chosen.is_none() {
                                self.passed = Some((q.id, heading_rad));
                            }
                        }
                    }
                    None => self.wait_at(&q, heading_rad),
                }
            }
            Phase::ToGoal { x_m, y_m, .. } => {
                if (x_m - p.x_m).hypot(y_m - p.y_m) <= self.config.goal_tolerance_m {
                    self.hold(x_m, y_m, None, "arrived".into());
                }
            }
            Phase::Waiting { .. } | Phase::Holding { .. } => {}
        }
    }

    /// Whether `p` is inside decision point `id`'s radius.
    fn inside(&self, id: u32, p: Pose) -> bool {
        self.decisions
            .point(id)
            .is_some_and(|q| (q.x_m - p.x_m).hypot(q.y_m - p.y_m) <= q.radius_m)
    }

    fn wait_at(&mut self, q: &occupancy_map::decisions::DecisionPoint, heading_rad: f64) {
        self.phase = Phase::Waiting {
            id: q.id,
            heading_rad,
        };
        let tol = self.config.point_tolerance_m;
        self.publish(q.x_m, q.y_m, heading_rad, tol, Some(q.id), true);
    }

    /// Why the way from decision point `q` to `target` is closed, if it is.
    fn blocked(
        &mut self,
        q: &occupancy_map::decisions::DecisionPoint,
        target: Target,
    ) -> Option<String> {
        let (tx, ty) = self.decisions.position(target)?;
        let params = CostParams {
            lethal_m: self.config.half_width_m,
            inflation_m: 0.0,
            inflation_cost: 0.0,
        };
        let on_map = |cm: &Costmap| {
            CostToGo::compute(cm, (tx, ty), params)
                .ok()
                .map(|f| f.at(&cm.map, q.x_m, q.y_m))
                .filter(|v| v.is_finite())
        };
        let Some(map_m) = on_map(&self.on_map) else {
            return Some("no route on the map".into());
        };
        if self.live.marked() == 0 {
            return None;
        }
        self.live.refresh();
        let live = on_map(&self.live);
        match live {
            None => Some("blocked: the scan shows no way through".into()),
            Some(m) if m > self.config.detour_factor * map_m + self.config.detour_slack_m => Some(
                format!("blocked: the way round is {m:.0} m instead of {map_m:.0} m"),
            ),
            Some(_) => None,
        }
    }

    /// A tug the detector found (`logged` carries its side, peak and stamps): acted on,
    /// refused or logged, by where the robot is.
    pub fn on_tug(&mut self, side: Side, logged: TugEvent) -> TugOutcome {
        let mut event = logged;
        event.side = side.code();
        event.disposition = tug::LOGGED;
        event.decision_point_id = u32::MAX;
        let logged_only = |event: TugEvent| TugOutcome {
            event,
            refusal: None,
        };
        let Some(p) = self.pose else {
            return logged_only(event);
        };
        if let Some(outcome) = self.late_tug(side, event, p) {
            return outcome;
        }
        let (id, heading_rad, waiting) = match self.phase {
            Phase::ToPoint {
                id, heading_rad, ..
            } => (id, heading_rad, false),
            Phase::Waiting { id, heading_rad } => (id, heading_rad, true),
            _ => return logged_only(event),
        };
        let q = self.decisions.point(id).expect("validated").clone();
        if !waiting && !self.inside(id, p) {
            return logged_only(event);
        }
        event.decision_point_id = id;
        let choice = side_choice(side);
        let exit = q.arrival(heading_rad).and_then(|a| a.exit(choice).cloned());
        let refuse = |mut event: TugEvent, why: String| {
            event.disposition = tug::REFUSED;
            TugOutcome {
                event,
                refusal: Some(format!("{} at {}: {why}", choice_name(choice), q.name)),
            }
        };
        let Some(exit) = exit else {
            return refuse(event, "no way there (a wall on the map)".into());
        };
        if let Some(why) = self.blocked(&q, exit.target) {
            return refuse(event, why);
        }
        event.disposition = tug::ACTED;
        if waiting {
            self.go_to((q.x_m, q.y_m), exit.target, &exit.name);
        } else {
            self.accepted = Some(event);
            self.phase = Phase::ToPoint {
                id,
                heading_rad,
                chosen: Some(choice),
            };
        }
        TugOutcome {
            event,
            refusal: None,
        }
    }

    /// A tug for the decision point the robot just went straight on at (`config.late_tugs`):
    /// taken there when that point has a way on the tug's side, refused when that way is
    /// closed; `None` (judge it as any other tug) when the robot is past the point, already
    /// inside the next one's radius, has a choice for it, or the point has no such way.
    fn late_tug(&mut self, side: Side, mut event: TugEvent, p: Pose) -> Option<TugOutcome> {
        if !self.config.late_tugs {
            return None;
        }
        let (id, heading_rad) = self.passed?;
        let on_the_way = match self.phase {
            Phase::ToPoint {
                id: next,
                chosen: None,
                ..
            } => !self.inside(next, p),
            Phase::ToGoal { .. } => true,
            _ => false,
        };
        if !(on_the_way && self.inside(id, p)) {
            return None;
        }
        let q = self.decisions.point(id)?.clone();
        let choice = side_choice(side);
        let exit = q.arrival(heading_rad)?.exit(choice)?.clone();
        event.decision_point_id = id;
        if let Some(why) = self.blocked(&q, exit.target) {
            event.disposition = tug::REFUSED;
            return Some(TugOutcome {
                event,
                refusal: Some(format!("{} at {}: {why}", choice_name(choice), q.name)),
            });
        }
        self.passed = None;
        event.disposition = tug::ACTED;
        self.go_to((q.x_m, q.y_m), exit.target, &exit.name);
        Some(TugOutcome {
            event,
            refusal: None,
        })
    }
}
