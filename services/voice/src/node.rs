//! Which message means which phrase.
//!
//! - `intent/tug`: a tug acted on is the turn ("turning left"); one refused, "I can't go
//!   that way"; a tug only logged (far from any point) says nothing.
//! - `intent/goal`: a stop at a decision point is a T where the robot waits for the
//!   handler's choice ("junction: left or right"); a stop elsewhere, "stopping". A goal
//!   that leads to no further point is the walk's end, remembered for the arrival.
//! - `localisation/pose`: within that goal's tolerance, "arrived" (once per goal); a LOST
//!   status, the warning, and its return.
//! - `intent/cue`: the handler's speed cue acted on: "slower", "stopped", "walking on"
//!   (intent repeats the cue in force every second: each is said once, by its stamp).
//! - `system/health`: the planner degraded with "blocked" or "no path" in its report is a
//!   blocked way; a watched service failing, a warning naming it.

use std::collections::HashMap;

use ipc_types::{cue, pose_status, tug, CueEvent, Health, HealthState, NavGoal, Pose2D, TugEvent};

use crate::config::{Phrases, VoiceConfig};

/// What there is to say.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Cue {
    Junction,
    TurningLeft,
    TurningRight,
    Refused,
    Blocked,
    Stopping,
    Slowing,
    StoppedByHandler,
    WalkingOn,
    Arrived,
    LocalisationLost,
    LocalisationBack,
    ServiceFailing(String),
}

impl Cue {
    /// Warnings go before everything waiting.
    pub fn is_warning(&self) -> bool {
        matches!(self, Cue::LocalisationLost | Cue::ServiceFailing(_))
    }
}

/// A phrase to speak now.
#[derive(Debug, Clone, PartialEq)]
pub struct Utterance {
    pub cue: Cue,
    pub text: String,
}

/// The walk's end the guide is heading for.
#[derive(Debug, Clone, Copy)]
struct FinalGoal {
    goal_id: u32,
    x_m: f64,
    y_m: f64,
    tolerance_m: f64,
}

pub struct VoiceNode {
    phrases: Phrases,
    repeat_after_s: f64,
    watch: Vec<String>,
    last_said: HashMap<Cue, f64>,
    final_goal: Option<FinalGoal>,
    arrived_at: Option<u32>,
    lost: bool,
    /// Each service's last state and report, to speak on a change only.
    services: HashMap<String, (u8, String)>,
    /// The confirmation stamp of the last speed cue said (intent repeats the one in force).
    last_cue_stamp_ns: Option<u64>,
}

impl VoiceNode {
    pub fn new(phrases: Phrases, cfg: &VoiceConfig) -> Self {
        Self {
            phrases,
            repeat_after_s: cfg.repeat_after_s,
            watch: cfg.watch.clone(),
            last_said: HashMap::new(),
            final_goal: None,
            arrived_at: None,
            lost: false,
            services: HashMap::new(),
            last_cue_stamp_ns: None,
        }
    }

    fn text(&self, cue: &Cue) -> String {
        let p = &self.phrases;
        match cue {
            Cue::Junction => p.junction.clone(),
            Cue::TurningLeft => p.turning_left.clone(),
            Cue::TurningRight => p.turning_right.clone(),
            Cue::Refused => p.refused.clone(),
            Cue::Blocked => p.blocked.clone(),
            Cue::Stopping => p.stopping.clone(),
            Cue::Slowing => p.slowing.clone(),
            Cue::StoppedByHandler => p.stopped_by_handler.clone(),
            Cue::WalkingOn => p.walking_on.clone(),
            Cue::Arrived => p.arrived.clone(),
            Cue::LocalisationLost => p.localisation_lost.clone(),
            Cue::LocalisationBack => p.localisation_back.clone(),
            Cue::ServiceFailing(s) => p.service_failing.replace("{service}", s),
        }
    }

    /// `cue` as an utterance, unless it was said within `repeat_after_s`.
    fn say(&mut self, cue: Cue, now_s: f64) -> Option<Utterance> {
        if let Some(&t) = self.last_said.get(&cue) {
            if now_s - t < self.repeat_after_s {
                return None;
            }
        }
        self.last_said.insert(cue.clone(), now_s);
        Some(Utterance {
            text: self.text(&cue),
            cue,
        })
    }

    pub fn on_tug(&mut self, t: &TugEvent, now_s: f64) -> Option<Utterance> {
        let cue = match (t.disposition, t.side) {
            (tug::ACTED, tug::LEFT) => Cue::TurningLeft,
            (tug::ACTED, tug::RIGHT) => Cue::TurningRight,
            (tug::REFUSED, _) => Cue::Refused,
            _ => return None,
        };
        self.say(cue, now_s)
    }

    /// A speed cue: said once when acted on (a repeat, by its stamp, is not said again).
    pub fn on_cue(&mut self, c: &CueEvent, now_s: f64) -> Option<Utterance> {
        if c.disposition != tug::ACTED || self.last_cue_stamp_ns == Some(c.stamp_confirmed_ns) {
            return None;
        }
        self.last_cue_stamp_ns = Some(c.stamp_confirmed_ns);
        let said = match c.cue {
            cue::SLOW => Cue::Slowing,
            cue::STOP => Cue::StoppedByHandler,
            cue::RESUME => Cue::WalkingOn,
            _ => return None,
        };
        // A new cue is news even when the same one was said a moment ago.
        self.last_said.remove(&said);
        self.say(said, now_s)
    }

    pub fn on_goal(&mut self, g: &NavGoal, now_s: f64) -> Option<Utterance> {
        let at_point = g.decision_point_id != u32::MAX;
        if g.kind == 1 {
            // The guide holds the robot where the walk ends: that is the arrival, said once
            // the pose is there, not a stop.
            let at_the_end = self
                .final_goal
                .is_some_and(|f| (g.x_m - f.x_m).hypot(g.y_m - f.y_m) <= f.tolerance_m + 0.5);
            if at_the_end && !at_point {
                return None;
            }
            return self.say(
                if at_point {
                    Cue::Junction
                } else {
                    Cue::Stopping
                },
                now_s,
            );
        }
        if at_point {
            self.final_goal = None;
        } else if g.x_m.is_finite() && g.y_m.is_finite() {
            self.final_goal = Some(FinalGoal {
                goal_id: g.goal_id,
                x_m: g.x_m,
                y_m: g.y_m,
                tolerance_m: f64::from(g.tolerance_m).max(0.1),
            });
        }
        None
    }

    pub fn on_pose(&mut self, p: &Pose2D, now_s: f64) -> Option<Utterance> {
        match (p.status, self.lost) {
            (pose_status::LOST, false) => {
                self.lost = true;
                return self.say(Cue::LocalisationLost, now_s);
            }
            (pose_status::TRACKING, true) => {
                self.lost = false;
                return self.say(Cue::LocalisationBack, now_s);
            }
            _ => {}
        }
        let g = self.final_goal?;
        let near = (p.x_m - g.x_m).hypot(p.y_m - g.y_m) <= g.tolerance_m;
        if near && p.status == pose_status::TRACKING && self.arrived_at != Some(g.goal_id) {
            self.arrived_at = Some(g.goal_id);
            return self.say(Cue::Arrived, now_s);
        }
        None
    }

    pub fn on_health(&mut self, h: &Health, now_s: f64) -> Option<Utterance> {
        let node = h.node.as_str().to_string();
        let report = h.last_error.as_str().to_string();
        let previous = self
            .services
            .insert(node.clone(), (h.state, report.clone()));
        if previous.as_ref() == Some(&(h.state, report.clone())) {
            return None;
        }
        let state = HealthState::from_u8(h.state)?;
        let was = previous.and_then(|(s, _)| HealthState::from_u8(s));
        if node == "planner" {
            let blocked = report.contains("blocked") || report.contains("no path");
            return (state == HealthState::Degraded && blocked)
                .then(|| self.say(Cue::Blocked, now_s))
                .flatten();
        }
        if self.watch.contains(&node)
            && state == HealthState::Failing
            && was != Some(HealthState::Failing)
        {
            return self.say(Cue::ServiceFailing(node), now_s);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::FixedStr;

    fn node() -> VoiceNode {
        let phrases: Phrases = toml_phrases();
        VoiceNode::new(phrases, &VoiceConfig::default())
    }

    fn toml_phrases() -> Phrases {
        Phrases {
            junction: "junction".into(),
            turning_left: "left".into(),
            turning_right: "right".into(),
            refused: "no".into(),
            blocked: "blocked".into(),
            stopping: "stop".into(),
            slowing: "slower".into(),
            stopped_by_handler: "stopped".into(),
            walking_on: "on".into(),
            arrived: "arrived".into(),
            localisation_lost: "lost".into(),
            localisation_back: "found".into(),
            service_failing: "{service} down".into(),
        }
    }

    fn tug_event(side: u8, disposition: u8) -> TugEvent {
        TugEvent {
            side,
            disposition,
            ..Default::default()
        }
    }

    fn said(u: Option<Utterance>) -> Option<String> {
        u.map(|u| u.text)
    }

    #[test]
    fn a_tug_acted_on_is_the_turn_and_a_refused_one_is_said_so() {
        let mut n = node();
        assert_eq!(
            said(n.on_tug(&tug_event(tug::LEFT, tug::ACTED), 0.0)).as_deref(),
            Some("left")
        );
        assert_eq!(
            said(n.on_tug(&tug_event(tug::RIGHT, tug::ACTED), 0.1)).as_deref(),
            Some("right")
        );
        assert_eq!(
            said(n.on_tug(&tug_event(tug::RIGHT, tug::REFUSED), 0.2)).as_deref(),
            Some("no")
        );
        assert_eq!(
            n.on_tug(&tug_event(tug::LEFT, tug::LOGGED), 0.3),
            None,
            "logged tugs are quiet"
        );
        // Not the same thing twice in a few seconds; again after.
        assert_eq!(n.on_tug(&tug_event(tug::LEFT, tug::ACTED), 1.0), None);
        assert!(n.on_tug(&tug_event(tug::LEFT, tug::ACTED), 5.0).is_some());
    }

    #[test]
    fn a_speed_cue_is_said_once_however_often_intent_repeats_it() {
        let mut n = node();
        let ev = |c: u8, stamp: u64, disposition: u8| CueEvent {
            cue: c,
            disposition,
            stamp_confirmed_ns: stamp,
            ..Default::default()
        };
        assert_eq!(
            said(n.on_cue(&ev(cue::STOP, 10, tug::ACTED), 0.0)).as_deref(),
            Some("stopped")
        );
        // The repeats of the cue in force, every second: quiet.
        for k in 1..6 {
            assert_eq!(n.on_cue(&ev(cue::STOP, 10, tug::ACTED), k as f64), None);
        }
        assert_eq!(
            said(n.on_cue(&ev(cue::RESUME, 20, tug::ACTED), 6.0)).as_deref(),
            Some("on")
        );
        // A second stop a moment later is news; a logged cue (no guide) is quiet.
        assert_eq!(
            said(n.on_cue(&ev(cue::STOP, 30, tug::ACTED), 6.5)).as_deref(),
            Some("stopped")
        );
        assert_eq!(n.on_cue(&ev(cue::SLOW, 40, tug::LOGGED), 7.0), None);
        assert_eq!(
            said(n.on_cue(&ev(cue::SLOW, 50, tug::ACTED), 7.5)).as_deref(),
            Some("slower")
        );
    }

    fn goal(id: u32, point: u32, kind: u8, x: f64, y: f64) -> NavGoal {
        NavGoal {
            goal_id: id,
            decision_point_id: point,
            kind,
            x_m: x,
            y_m: y,
            tolerance_m: 0.5,
            ..Default::default()
        }
    }

    fn pose(x: f64, y: f64, status: u8) -> Pose2D {
        Pose2D {
            x_m: x,
            y_m: y,
            status,
            ..Default::default()
        }
    }

    #[test]
    fn a_stop_at_a_point_asks_for_the_choice_and_the_last_goal_says_arrived_once() {
        let mut n = node();
        assert_eq!(
            said(n.on_goal(&goal(1, 4, 1, 5.0, 3.0), 0.0)).as_deref(),
            Some("junction")
        );
        assert_eq!(
            said(n.on_goal(&goal(2, u32::MAX, 1, 5.0, 3.0), 10.0)).as_deref(),
            Some("stop")
        );
        // On the way to a point: nothing to say on arriving there.
        assert_eq!(n.on_goal(&goal(3, 5, 0, 9.0, 3.0), 20.0), None);
        assert_eq!(
            n.on_pose(&pose(9.0, 3.0, pose_status::TRACKING), 21.0),
            None
        );
        // The walk's end.
        assert_eq!(n.on_goal(&goal(4, u32::MAX, 0, 12.0, 3.0), 22.0), None);
        assert_eq!(
            n.on_pose(&pose(11.0, 3.0, pose_status::TRACKING), 23.0),
            None
        );
        assert_eq!(
            n.on_goal(&goal(5, u32::MAX, 1, 11.9, 3.0), 23.5),
            None,
            "held at the end: no 'stopping'"
        );
        assert_eq!(
            said(n.on_pose(&pose(11.7, 3.1, pose_status::TRACKING), 24.0)).as_deref(),
            Some("arrived")
        );
        assert_eq!(
            n.on_pose(&pose(11.8, 3.0, pose_status::TRACKING), 40.0),
            None,
            "once a goal"
        );
    }

    #[test]
    fn a_lost_pose_is_a_warning_once_until_it_is_found() {
        let mut n = node();
        let u = n.on_pose(&pose(1.0, 1.0, pose_status::LOST), 0.0).unwrap();
        assert!(u.cue.is_warning());
        assert_eq!(n.on_pose(&pose(1.0, 1.0, pose_status::LOST), 10.0), None);
        assert_eq!(
            said(n.on_pose(&pose(1.0, 1.0, pose_status::TRACKING), 11.0)).as_deref(),
            Some("found")
        );
    }

    fn health(node: &str, state: HealthState, report: &str) -> Health {
        Health {
            node: FixedStr::new(node),
            state: state as u8,
            last_error: FixedStr::new(report),
            ..Default::default()
        }
    }

    #[test]
    fn the_planner_blocked_and_a_watched_service_failing_are_said_on_the_change() {
        let mut n = node();
        assert_eq!(
            n.on_health(&health("planner", HealthState::Running, ""), 0.0),
            None
        );
        let b = health("planner", HealthState::Degraded, "planner: blocked");
        assert_eq!(said(n.on_health(&b, 1.0)).as_deref(), Some("blocked"));
        assert_eq!(
            n.on_health(&b, 10.0),
            None,
            "the same report again is no news"
        );
        let f = health("locomotion", HealthState::Failing, "stalled");
        assert_eq!(
            said(n.on_health(&f, 11.0)).as_deref(),
            Some("locomotion down")
        );
        assert_eq!(
            n.on_health(&health("recorder", HealthState::Failing, "disk"), 12.0),
            None,
            "not watched"
        );
    }
}
