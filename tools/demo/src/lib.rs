//! The blindfolded walk's referee. It watches a scenario walk from outside the stack, the way
//! a person beside the robot would: the simulation's truth (where the robot and the person
//! on the leash are, falls, contact with anything), the tug events the stack raises and the
//! goals the guide sends. It reports progress as it happens (decision points reached, tugs
//! detected and what became of them, distance to the destination) and ends with a summary.
//!
//! The same referee runs in the `demo` process beside the real-time stack and in
//! `eval demo`'s faster-than-real-time walks, so both report the same figures the same way.
//!
//! Wrong turns are judged against the scenario: the person's turns, walked through the map's
//! decision points from the start ([`DecisionMap::walk`]), give the places the guide should
//! send the robot to, in order; a goal elsewhere is a wrong turn.

use std::fmt;

use ipc_types::{tug, CueEvent, NavGoal, SimTruth, TugEvent};
use occupancy_map::costmap::Costmap;
use occupancy_map::decisions::{Choice, DecisionMap, Target};
use occupancy_map::OccupancyMap;
use occupancy_map::Pose;
use planner::config::Footprint;
use planner::dwa::footprint_clearance;
use sim::leash::Side;
use sim::scenario::Scenario;
use sim::world::Obstacle;

/// The robot counts as standing at the destination below this speed (m/s) ...
const ARRIVED_SPEED_M_S: f64 = 0.15;
/// ... for this long.
const ARRIVED_HOLD_S: f64 = 1.0;

/// What the referee noticed.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    PointReached {
        id: u32,
        name: String,
    },
    /// A tug event from the stack: its side, what the guide did with it, near which point.
    Tug {
        left: bool,
        disposition: u8,
        point: Option<u32>,
        peak: f32,
    },
    /// The guide sent the robot on: to a point, or to where the walk ends.
    Goal {
        place: String,
    },
    WrongTurn {
        went: String,
        expected: String,
    },
    /// The guide replaced its choice at a decision point while the robot was still there.
    LateTurn {
        at: String,
        replaced: String,
    },
    /// The handler's speed cue as the guide acted on it, and the speed it leaves.
    Cue {
        cue: u8,
        speed_scale: f32,
        /// The detector's forward value (1 = 100 N) and where it read it.
        peak: f32,
        standing: bool,
    },
    /// The robot came to a stand after a stop cue, this long after it.
    StoodAfterStop {
        after_s: f64,
    },
    Fell,
    Collided,
    /// Periodic: how far is left (straight line) and how far walked.
    Distance {
        to_destination_m: f64,
        walked_m: f64,
    },
    Arrived,
}

impl fmt::Display for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Event::PointReached { id, name } => write!(f, "reached decision point {id} ({name})"),
            Event::Tug {
                left,
                disposition,
                point,
                peak,
            } => {
                let side = if *left { "LEFT" } else { "RIGHT" };
                let what = match *disposition {
                    tug::ACTED => "acted on",
                    tug::REFUSED => "REFUSED",
                    _ => "logged (no decision point near)",
                };
                match point {
                    Some(p) => write!(
                        f,
                        "tug {side} detected (peak {peak:+.2}) at point {p}: {what}"
                    ),
                    None => write!(f, "tug {side} detected (peak {peak:+.2}): {what}"),
                }
            }
            Event::Goal { place } => write!(f, "the guide heads for {place}"),
            Event::WrongTurn { went, expected } => {
                write!(
                    f,
                    "WRONG TURN: sent to {went}, the person's route goes to {expected}"
                )
            }
            Event::LateTurn { at, replaced } => {
                write!(f, "late turn at {at}: {replaced} replaced")
            }
            Event::Cue {
                cue,
                speed_scale,
                peak,
                standing,
            } => write!(
                f,
                "the handler's {} cue (peak {peak:+.2}, {}): speed x{speed_scale:.2}",
                ipc_types::cue::name(*cue),
                if *standing { "standing" } else { "walking" }
            ),
            Event::StoodAfterStop { after_s } => {
                write!(f, "standing {after_s:.2} s after the stop cue")
            }
            Event::Fell => write!(f, "THE ROBOT FELL"),
            Event::Collided => write!(f, "THE ROBOT TOUCHED A WALL OR AN OBSTACLE"),
            Event::Distance {
                to_destination_m,
                walked_m,
            } => write!(
                f,
                "{to_destination_m:.1} m to the destination, {walked_m:.1} m walked"
            ),
            Event::Arrived => write!(f, "arrived at the destination"),
        }
    }
}

/// The walk's end figures.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    pub reached: bool,
    /// From the first truth sample to arrival (or to the last sample).
    pub time_s: f64,
    pub distance_m: f64,
    /// Least clearance of the robot's footprint from walls and boxes (m; < 0: overlap).
    pub min_clearance_obstacles_m: f64,
    /// ... from the people standing in the way (the scenario's cylinders).
    pub min_clearance_person_m: f64,
    /// The handler's (the person on the leash) least clearance from walls, boxes and the
    /// people standing (m; their shoulders' half width taken off).
    pub min_clearance_handler_m: f64,
    /// Times the handler's body came against a wall, a box or a standing person.
    pub handler_contacts: u32,
    pub falls: u32,
    pub collisions: u32,
    pub tugs_given: u32,
    pub tugs_detected: u32,
    pub tugs_acted: u32,
    pub tugs_refused: u32,
    pub wrong_turns: u32,
    /// Choices replaced while the robot was still at the decision point (a tug that came
    /// after the guide had chosen straight on); the walk is judged by the replacement.
    pub late_turns: u32,
    pub points_reached: Vec<u32>,
    /// The handler's speed cues acted on.
    pub cues_acted: u32,
    /// The longest wait from a stop cue to the robot standing (planar speed under
    /// [`STOOD_SPEED_M_S`]); NaN without a stop cue; for one the robot has not stood after
    /// yet, the wait so far.
    pub stop_response_s: f64,
    /// Each stop cue acted on: when it came and when the robot stood (simulation time, s;
    /// NaN while it has not).
    pub stops: Vec<(f64, f64)>,
}

/// A robot slower than this (m/s, planar, its trunk's) stands.
pub const STOOD_SPEED_M_S: f64 = 0.05;

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} in {:.1} s, {:.1} m walked",
            if self.reached {
                "REACHED the destination"
            } else {
                "did NOT reach the destination"
            },
            self.time_s,
            self.distance_m
        )?;
        let person = if self.min_clearance_person_m.is_finite() {
            format!(
                "{:.2} m from the standing person",
                self.min_clearance_person_m
            )
        } else {
            "nobody standing in the way".into()
        };
        writeln!(
            f,
            "least clearance: {:.2} m from walls and obstacles, {person}",
            self.min_clearance_obstacles_m
        )?;
        writeln!(
            f,
            "falls {}, collisions {}, wrong turns {}",
            self.falls, self.collisions, self.wrong_turns
        )?;
        if self.cues_acted > 0 {
            writeln!(
                f,
                "the handler's speed cues acted on: {} (longest from a stop to standing: {:.2} s)",
                self.cues_acted, self.stop_response_s
            )?;
        }
        write!(
            f,
            "tugs given {}, detected {} (acted on {}, refused {}); decision points passed {:?}",
            self.tugs_given,
            self.tugs_detected,
            self.tugs_acted,
            self.tugs_refused,
            self.points_reached
        )
    }
}

/// Errors setting a walk up: the scenario's route does not fit the map's decision points.
#[derive(Debug)]
pub struct SetupError(pub String);

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for SetupError {}

/// The places the person's turns lead through, from the scenario's start.
pub fn expected_route(
    scenario: &Scenario,
    map: &OccupancyMap,
    decisions: &DecisionMap,
) -> Result<Vec<Target>, SetupError> {
    let s = scenario.start;
    let first = decisions
        .first_ahead(map, s.x, s.y, s.yaw_rad)
        .ok_or_else(|| {
            SetupError(format!(
                "{}: no decision point ahead of the start",
                scenario.source.display()
            ))
        })?;
    let turns: Vec<_> = scenario
        .route
        .as_ref()
        .map(|r| r.turns.clone())
        .unwrap_or_default();
    let mut next = 0;
    decisions
        .walk((s.x, s.y), first, |id| match turns.get(next) {
            Some(t) if t.point == id => {
                next += 1;
                match t.side {
                    Side::Left => Choice::Left,
                    Side::Right => Choice::Right,
                }
            }
            _ => Choice::Straight,
        })
        .map_err(|e| SetupError(format!("{}: the route: {e}", scenario.source.display())))
}

pub struct Referee {
    decisions: DecisionMap,
    walls_and_boxes: Costmap,
    people: Vec<(f64, f64, f64)>,
    footprint: Footprint,
    expected: Vec<Target>,
    destination: (f64, f64, f64),
    destination_name: String,
    start_t: Option<f64>,
    last: Option<(f64, f64, f64)>,
    still_since: Option<f64>,
    last_report_t: f64,
    /// Report the distance left this often (s; 0: never).
    pub report_every_s: f64,
    goal_ids: Vec<u32>,
    went: Vec<Target>,
    /// The step of `went` judged a wrong turn.
    wrong_at: Option<usize>,
    /// Tug events seen: the peak's stamp and the latest disposition.
    tugs: Vec<(u64, u8)>,
    was_fallen: bool,
    /// Since when a fallen robot has read upright (a fall ends after FALL_RECOVERED_S).
    upright_since: Option<f64>,
    was_touching: bool,
    handler_touching: bool,
    /// The handler's shoulders' half width (whether or not the simulation's walls stop them).
    handler_radius_m: f64,
    /// A stop cue not yet stood after: its time (s).
    stop_cue_t: Option<f64>,
    /// The cues' confirmation stamps seen (intent repeats the one in force).
    cue_stamps: Vec<u64>,
    summary: Summary,
    ended: bool,
}

impl Referee {
    /// `footprint`: the planner's (the clearance it keeps is the one measured).
    pub fn new(
        scenario: &Scenario,
        map: &OccupancyMap,
        decisions: &DecisionMap,
        footprint: Footprint,
    ) -> Result<Self, SetupError> {
        let expected = expected_route(scenario, map, decisions)?;
        let (destination, destination_name) = match &scenario.destination {
            Some(d) => ((d.x, d.y, d.tolerance_m), d.name.clone()),
            None => {
                let (x, y) = decisions
                    .position(*expected.last().expect("a walk has places"))
                    .expect("validated");
                ((x, y, 0.6), "the route's end".into())
            }
        };
        let people = scenario
            .obstacles
            .iter()
            .filter_map(|o| match *o {
                Obstacle::Cylinder { x, y, radius, .. } => Some((x, y, radius)),
                Obstacle::Box { .. } => None,
            })
            .collect();
        Ok(Self {
            decisions: decisions.clone(),
            walls_and_boxes: Costmap::new(sim::world::with_boxes(map, &scenario.obstacles)),
            people,
            footprint,
            expected,
            destination,
            destination_name,
            start_t: None,
            last: None,
            still_since: None,
            last_report_t: 0.0,
            report_every_s: 10.0,
            goal_ids: Vec::new(),
            went: Vec::new(),
            wrong_at: None,
            tugs: Vec::new(),
            was_fallen: false,
            upright_since: None,
            was_touching: false,
            handler_touching: false,
            handler_radius_m: sim::leash::HANDLER_HALF_WIDTH_M,
            stop_cue_t: None,
            cue_stamps: Vec::new(),
            summary: Summary {
                stop_response_s: f64::NAN,
                min_clearance_obstacles_m: f64::INFINITY,
                min_clearance_person_m: f64::INFINITY,
                min_clearance_handler_m: f64::INFINITY,
                ..Default::default()
            },
            ended: false,
        })
    }

    /// The places the person's route goes through.
    pub fn expected(&self) -> &[Target] {
        &self.expected
    }

    fn place(&self, t: Target) -> String {
        match t {
            Target::Point(id) => match self.decisions.point(id) {
                Some(p) => format!("point {id} ({})", p.name),
                None => format!("point {id}"),
            },
            Target::Goal { x_m, y_m } => format!("({x_m:.1}, {y_m:.1})"),
        }
    }

    /// A truth sample (50 Hz in the stack).
    pub fn on_truth(&mut self, truth: &SimTruth) -> Vec<Event> {
        let mut out = Vec::new();
        let t = truth.header.sim_time_ns as f64 / 1e9;
        let [x, y, _] = truth.position_m;
        let [w, i, j, k] = truth.orientation_wxyz;
        let yaw = (2.0 * (w * k + i * j)).atan2(1.0 - 2.0 * (j * j + k * k));
        let start = *self.start_t.get_or_insert(t);
        if let Some((_, lx, ly)) = self.last {
            self.summary.distance_m += (x - lx).hypot(y - ly);
        }
        self.last = Some((t, x, y));
        self.summary.tugs_given = truth.tugs_given;
        if self.ended {
            return out;
        }
        self.summary.time_s = t - start;
        let pose = Pose {
            x_m: x,
            y_m: y,
            yaw_rad: yaw,
        };
        let clear = footprint_clearance(&self.walls_and_boxes, &self.footprint, pose);
        self.summary.min_clearance_obstacles_m = self.summary.min_clearance_obstacles_m.min(clear);
        let (s, c) = yaw.sin_cos();
        for &(px, py, pr) in &self.people {
            for k in &self.footprint.circles {
                let (fx, fy) = (x + c * k[0] - s * k[1], y + s * k[0] + c * k[1]);
                let d = (fx - px).hypot(fy - py) - pr - k[2];
                self.summary.min_clearance_person_m = self.summary.min_clearance_person_m.min(d);
            }
        }
        if truth.person_present != 0 {
            let [hx, hy] = truth.person_position_m;
            let mut c = self.walls_and_boxes.clearance(hx, hy);
            for &(px, py, pr) in &self.people {
                c = c.min((hx - px).hypot(hy - py) - pr);
            }
            let c = c - self.handler_radius_m;
            self.summary.min_clearance_handler_m = self.summary.min_clearance_handler_m.min(c);
            let touching = c <= HANDLER_CONTACT_M;
            if touching && !self.handler_touching {
                self.summary.handler_contacts += 1;
            }
            self.handler_touching = touching;
        }
        // A robot lying on the floor touches and leaves it as it settles: one fall until it
        // has been up again for a second.
        let fallen = truth.fallen != 0;
        if fallen && !self.was_fallen {
            self.summary.falls += 1;
            out.push(Event::Fell);
        }
        if fallen {
            self.was_fallen = true;
            self.upright_since = None;
        } else if self.was_fallen {
            let since = *self.upright_since.get_or_insert(t);
            if t - since >= FALL_RECOVERED_S {
                self.was_fallen = false;
            }
        }
        let touching = truth.touching_world != 0;
        if touching && !self.was_touching {
            self.summary.collisions += 1;
            out.push(Event::Collided);
        }
        self.was_touching = touching;
        for q in &self.decisions.points {
            if (q.x_m - x).hypot(q.y_m - y) < 0.8
                && self.summary.points_reached.last() != Some(&q.id)
            {
                self.summary.points_reached.push(q.id);
                out.push(Event::PointReached {
                    id: q.id,
                    name: q.name.clone(),
                });
            }
        }
        let [vx, vy, _] = truth.linear_velocity_world_m_s;
        if let Some(t0) = self.stop_cue_t {
            let waited = t - t0;
            let worst = &mut self.summary.stop_response_s;
            if vx.hypot(vy) < STOOD_SPEED_M_S {
                *worst = if worst.is_finite() {
                    worst.max(waited)
                } else {
                    waited
                };
                self.stop_cue_t = None;
                if let Some(last) = self.summary.stops.last_mut() {
                    last.1 = t;
                }
                out.push(Event::StoodAfterStop { after_s: waited });
            } else if !worst.is_finite() || waited > *worst {
                // Not standing yet: at least this long (infinite at the end if never).
                *worst = waited;
            }
        }
        let (dx, dy, tol) = self.destination;
        let to_dest = (dx - x).hypot(dy - y);
        // Only a guided arrival counts: a robot that stands at the destination because a lost
        // pose walked it there past the person's turns (a failure drill run once did) has not
        // been brought there by the guide.
        let sent_there = self
            .went
            .last()
            .and_then(|g| self.decisions.position(*g))
            .is_some_and(|(gx, gy)| (gx - dx).hypot(gy - dy) < tol);
        if to_dest < tol && sent_there && vx.hypot(vy) < ARRIVED_SPEED_M_S {
            let since = *self.still_since.get_or_insert(t);
            if t - since >= ARRIVED_HOLD_S {
                self.summary.reached = true;
                self.ended = true;
                out.push(Event::Arrived);
            }
        } else {
            self.still_since = None;
        }
        if self.report_every_s > 0.0 && t - self.last_report_t >= self.report_every_s {
            self.last_report_t = t;
            out.push(Event::Distance {
                to_destination_m: to_dest,
                walked_m: self.summary.distance_m,
            });
        }
        out
    }

    /// A speed cue from `intent/cue` (each once: intent repeats the one in force).
    pub fn on_cue(&mut self, c: &CueEvent) -> Vec<Event> {
        if c.disposition != tug::ACTED || self.cue_stamps.contains(&c.stamp_confirmed_ns) {
            return Vec::new();
        }
        self.cue_stamps.push(c.stamp_confirmed_ns);
        self.summary.cues_acted += 1;
        if c.cue == ipc_types::cue::STOP && self.stop_cue_t.is_none() {
            let t = c.header.sim_time_ns as f64 / 1e9;
            self.stop_cue_t = Some(t);
            self.summary.stops.push((t, f64::NAN));
        }
        vec![Event::Cue {
            cue: c.cue,
            speed_scale: c.speed_scale,
            peak: c.peak_value,
            standing: c.standing == 1,
        }]
    }

    /// A tug event from `intent/tug`.
    /// A tug the guide acted on and refused later (the way, seen from the point, is blocked)
    /// comes again with the same peak: it counts once, as refused.
    pub fn on_tug(&mut self, e: &TugEvent) -> Vec<Event> {
        let count = |s: &mut Summary, d: u8, k: i32| match d {
            tug::ACTED => s.tugs_acted = s.tugs_acted.saturating_add_signed(k),
            tug::REFUSED => s.tugs_refused = s.tugs_refused.saturating_add_signed(k),
            _ => {}
        };
        match self
            .tugs
            .iter_mut()
            .find(|(stamp, _)| *stamp == e.peak_stamp_ns)
        {
            Some((_, old)) => {
                count(&mut self.summary, *old, -1);
                *old = e.disposition;
            }
            None => {
                self.summary.tugs_detected += 1;
                self.tugs.push((e.peak_stamp_ns, e.disposition));
            }
        }
        count(&mut self.summary, e.disposition, 1);
        vec![Event::Tug {
            left: e.side == tug::LEFT,
            disposition: e.disposition,
            point: (e.decision_point_id != u32::MAX && e.disposition != tug::LOGGED)
                .then_some(e.decision_point_id),
            peak: e.peak_value,
        }]
    }

    /// A goal from `intent/goal` (repeats of a goal already seen are ignored).
    pub fn on_goal(&mut self, g: &NavGoal) -> Vec<Event> {
        if g.kind != 0 || self.goal_ids.contains(&g.goal_id) {
            return Vec::new();
        }
        self.goal_ids.push(g.goal_id);
        let target = if g.decision_point_id != u32::MAX {
            Target::Point(g.decision_point_id)
        } else {
            Target::Goal {
                x_m: g.x_m,
                y_m: g.y_m,
            }
        };
        let same =
            |a: Target, b: Target| match (self.decisions.position(a), self.decisions.position(b)) {
                (Some(p), Some(q)) => (p.0 - q.0).hypot(p.1 - q.1) < 0.1,
                _ => false,
            };
        // The same place sent again under a new id (a replan) is not a new step.
        if self.went.last().is_some_and(|l| same(*l, target)) {
            return Vec::new();
        }
        // A new way from the point the last step left while the robot is still inside its
        // radius replaces that step: the turn is taken there, late.
        let mut late = None;
        if let [.., Target::Point(at), replaced] = self.went[..] {
            let here = self.last.map(|(_, x, y)| (x, y));
            let inside = self
                .decisions
                .point(at)
                .zip(here)
                .is_some_and(|(q, (x, y))| (q.x_m - x).hypot(q.y_m - y) <= q.radius_m);
            if inside {
                late = Some(Event::LateTurn {
                    at: self.place(Target::Point(at)),
                    replaced: self.place(replaced),
                });
                self.went.pop();
                self.summary.late_turns += 1;
                if self.wrong_at == Some(self.went.len()) {
                    self.wrong_at = None;
                    self.summary.wrong_turns = 0;
                }
            }
        }
        let n = self.went.len();
        self.went.push(target);
        let mut out: Vec<Event> = late.into_iter().collect();
        out.push(Event::Goal {
            place: match (target, self.destination_name_if(target)) {
                (Target::Goal { .. }, name) if !name.is_empty() => {
                    format!("{name} {}", self.place(target))
                }
                _ => self.place(target),
            },
        });
        let expected = self.expected.get(n).copied();
        if self.summary.wrong_turns == 0 && !expected.is_some_and(|e| same(e, target)) {
            self.summary.wrong_turns = 1;
            self.wrong_at = Some(n);
            out.push(Event::WrongTurn {
                went: self.place(target),
                expected: expected.map_or("nowhere further".into(), |e| self.place(e)),
            });
        }
        out
    }

    fn destination_name_if(&self, t: Target) -> &str {
        let (dx, dy, _) = self.destination;
        match self.decisions.position(t) {
            Some((x, y)) if (x - dx).hypot(y - dy) < 0.5 => &self.destination_name,
            _ => "",
        }
    }

    /// Whether the walk is over (arrived).
    pub fn arrived(&self) -> bool {
        self.summary.reached
    }

    pub fn summary(&self) -> Summary {
        let mut s = self.summary.clone();
        if !s.min_clearance_handler_m.is_finite() {
            s.min_clearance_handler_m = f64::NAN;
        }
        if !s.min_clearance_person_m.is_finite() {
            s.min_clearance_person_m = f64::NAN;
        }
        s
    }
}

/// A fall is over once the robot has read upright this long (s).
pub const FALL_RECOVERED_S: f64 = 1.0;

/// A handler's body this close to a wall, a box or a standing person (m) is against it.
pub const HANDLER_CONTACT_M: f64 = 0.01;

/// The figures of the last summary line (`demo reached=1 time_s=... falls=0 ...`, as the
/// binary prints it) in a log that holds it, as key -> value; None without one. For the tools
/// and tests that judge a walk from its log.
pub fn summary_figures(log: &str) -> Option<std::collections::BTreeMap<String, f64>> {
    let line = log.lines().rev().find(|l| l.contains("demo reached="))?;
    let from = line.find("demo reached=")? + "demo ".len();
    Some(
        line[from..]
            .split_whitespace()
            .filter_map(|kv| {
                let (k, v) = kv.split_once('=')?;
                Some((k.to_string(), v.parse().ok()?))
            })
            .collect(),
    )
}

#[cfg(test)]
mod summary_tests {
    #[test]
    fn reads_the_last_summary_line() {
        let log = "demo | something\n          demo | demo reached=1 time_s=95.6 falls=0 wrong_turns=2 restarts=3\n";
        let f = super::summary_figures(log).unwrap();
        assert_eq!(f["reached"], 1.0);
        assert_eq!(f["wrong_turns"], 2.0);
        assert!(super::summary_figures("nothing").is_none());
    }
}
