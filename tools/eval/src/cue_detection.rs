//! `eval tug-detection --cues`: the speed cues (slow, stop, resume) from the force
//! estimate's forward value, judged like the tugs.
//!
//! Each trial stands the model-based controller (or a learned one) on the condition's robot
//! for 1.5 s, walks it from there as the guide does, and gives at most one cue 1 to 3 s
//! after the walk starts: a pull back (slow: gentle, stop: firm) while walking at
//! 0.5 m/s, a push forward while standing (resume), or a firm pull back while the robot
//! walks 0.3 m/s and turns at 0.6 rad/s (a handler pulling back in a turn, which must never
//! be taken for a turn). The force acts at the leash's handle along the leash's line (from
//! the handle up to a hand 0.9 m high, 1 m away: 0.84 of it backward, the rest upward; a push
//! is the opposite), a half sine of 0.4 to 0.8 s peaking at the level. Trials without a cue
//! (a straight walk, a turning walk, the beginner's LEFT and RIGHT tugs) measure cues found
//! where none was given.
//!
//! The estimate goes through the intent process's own node ([`intent::node::IntentNode`],
//! the `[tug]` and `[cue]` of the intent config): a cue is found when its event names it
//! from the pull's start to 1 s after its end; a trial has a false positive when any other
//! cue is found, or one outside that window. A tug the node takes for a turn (not vetoed by a
//! cue) in a turning-pull trial counts as `turns_taken`.

use crate::force_tolerance::MakeController;
use crate::tug_detection::{self as td, TugPush};
use force_estimator::{Estimator, ForceCnn};
use intent::node::{IntentNode, TugMonitor};
use intent::{Cue, CueDetectorConfig, TugDetectorConfig};
use ipc_types::{ForceEstimate, VelocityCommand};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use sim::sensors::{SensorNoise, Sensors};
use sim::{Condition, SimRobot, TrialSim};

/// The leash's line from the handle, in the robot's yaw frame (x forward, z up): a hand
/// 0.9 m high and 1 m from a handle about 0.36 m high.
const LEASH_DIRECTION: [f64; 3] = [-0.84, 0.0, 0.54];

/// What a trial gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Protocol {
    /// A pull back while walking 0.5 m/s at this peak force (N): firm ones are stops.
    Stop(f64),
    /// A gentle pull back while walking 0.5 m/s.
    Slow(f64),
    /// A push forward while standing.
    Resume(f64),
    /// A firm pull back while walking 0.3 m/s and turning 0.6 rad/s.
    TurningStop(f64),
    /// No cue: 10 s at 0.5 m/s.
    Walk,
    /// No cue: 10 s at 0.3 m/s turning 0.6 rad/s.
    TurningWalk,
    /// No cue: the beginner's LEFT and RIGHT tugs of `eval tug-detection` while walking.
    BeginnerTugs,
}

impl Protocol {
    /// The cue the trial gives, if any.
    pub fn cue(self) -> Option<Cue> {
        match self {
            Protocol::Stop(_) | Protocol::TurningStop(_) => Some(Cue::Stop),
            Protocol::Slow(_) => Some(Cue::Slow),
            Protocol::Resume(_) => Some(Cue::Resume),
            _ => None,
        }
    }

    pub fn force_n(self) -> Option<f64> {
        match self {
            Protocol::Stop(f)
            | Protocol::Slow(f)
            | Protocol::Resume(f)
            | Protocol::TurningStop(f) => Some(f),
            _ => None,
        }
    }

    /// Its name in the result lines: `walk`, `turning` (turning while cued or not), ...
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Stop(_) | Protocol::Slow(_) | Protocol::Resume(_) => "straight",
            Protocol::TurningStop(_) | Protocol::TurningWalk => "turning",
            Protocol::Walk => "walk",
            Protocol::BeginnerTugs => "beginner-tugs",
        }
    }
}

/// The protocols `eval tug-detection --cues` runs, in order.
pub fn protocols() -> Vec<Protocol> {
    let mut v = Vec::new();
    v.extend([40.0, 50.0, 60.0].map(Protocol::Stop));
    v.extend([15.0, 20.0, 25.0, 30.0].map(Protocol::Slow));
    v.extend([20.0, 30.0, 40.0].map(Protocol::Resume));
    v.extend([40.0, 50.0, 60.0].map(Protocol::TurningStop));
    v.extend([
        Protocol::Walk,
        Protocol::TurningWalk,
        Protocol::BeginnerTugs,
    ]);
    v
}

/// One trial.
#[derive(Debug, Clone)]
pub struct CuePlan {
    pub seed: u64,
    pub protocol: Protocol,
    pub walk_s: f64,
    pub command: VelocityCommand,
    /// The robot stands (commanded zero) until this time (s), then walks `command`.
    pub start_walking_s: f64,
    /// The cue's start and duration (s), with a cue.
    pub pull: Option<(f64, f64)>,
    /// The tugs of a [`Protocol::BeginnerTugs`] trial.
    pub tugs: Vec<TugPush>,
}

impl CuePlan {
    /// When a cue may be found: from the pull's start to 1 s after its end (2 s for a slow,
    /// which waits a second for a tug before it is acted on:
    /// [`intent::node::SLOW_WAITS_FOR_TUG_SAMPLES`]).
    pub fn window(&self) -> Option<(f64, f64)> {
        let after_s = if self.protocol.cue() == Some(Cue::Slow) {
            2.0
        } else {
            1.0
        };
        self.pull.map(|(a, d)| (a, a + d + after_s))
    }

    /// The cue's force along the leash at `t` (N, negative: a push forward).
    fn pull_n(&self, t: f64) -> f64 {
        let (Some((a, d)), Some(f)) = (self.pull, self.protocol.force_n()) else {
            return 0.0;
        };
        let u = (t - a) / d;
        if !(0.0..1.0).contains(&u) {
            return 0.0;
        }
        let sign = if self.protocol.cue() == Some(Cue::Resume) {
            -1.0
        } else {
            1.0
        };
        sign * f * (std::f64::consts::PI * u).sin()
    }
}

/// When the walks start (s): the robot stands first, as it does before the guide's first goal.
pub const START_WALKING_S: f64 = 1.5;

/// The trial of `protocol` from `seed`.
pub fn plan(seed: u64, protocol: Protocol) -> CuePlan {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let turning = |rng: &mut ChaCha8Rng| VelocityCommand {
        vx_m_s: 0.3,
        wz_rad_s: if rng.random_bool(0.5) { 0.6 } else { -0.6 },
        ..Default::default()
    };
    let walking = VelocityCommand {
        vx_m_s: 0.5,
        ..Default::default()
    };
    let command = match protocol {
        Protocol::Resume(_) => VelocityCommand::default(),
        Protocol::TurningStop(_) | Protocol::TurningWalk => turning(&mut rng),
        _ => walking,
    };
    match protocol {
        Protocol::Walk | Protocol::TurningWalk => CuePlan {
            seed,
            protocol,
            walk_s: START_WALKING_S + 10.0,
            command,
            start_walking_s: START_WALKING_S,
            pull: None,
            tugs: Vec::new(),
        },
        Protocol::BeginnerTugs => {
            let mut p = td::participant_trial(seed, &td::BEGINNER);
            for t in &mut p.tugs {
                t.start_s += START_WALKING_S;
            }
            CuePlan {
                seed,
                protocol,
                walk_s: p.walk_s + START_WALKING_S,
                command,
                start_walking_s: START_WALKING_S,
                pull: None,
                tugs: p.tugs,
            }
        }
        _ => {
            let start = START_WALKING_S + rng.random_range(1.0..=3.0);
            let duration = rng.random_range(0.4..=0.8);
            CuePlan {
                seed,
                protocol,
                walk_s: start + duration + 1.5,
                command,
                start_walking_s: START_WALKING_S,
                pull: Some((start, duration)),
                tugs: Vec::new(),
            }
        }
    }
}

/// What one trial came to.
#[derive(Debug, Clone)]
pub struct CueResult {
    pub plan: CuePlan,
    pub fell: bool,
    /// The trial's cue found within its window.
    pub detected: bool,
    /// Another cue found, or one outside the window.
    pub false_positive: bool,
    /// Seconds from the pull's start to the cue, when found.
    pub latency_s: Option<f64>,
    /// Tugs taken for turns (not vetoed by a cue) in a turning trial.
    pub turns_taken: u32,
    /// Tugs the tug detector found that a cue vetoed (not taken for turns).
    pub tugs_vetoed: u32,
    /// The cues found: (time, cue).
    pub found: Vec<(f64, Cue)>,
    /// The estimates the trial produced, in order (for [`judge`] with other settings).
    pub estimates: Vec<(f64, ForceEstimate)>,
}

/// What the intent node with `detectors` makes of a trial's estimates: the verdict, as
/// [`run_trial`] reports it (the estimates do not depend on the detectors: the robot walks
/// its command whatever they find).
pub fn judge(
    plan: &CuePlan,
    fell: bool,
    estimates: Vec<(f64, ForceEstimate)>,
    detectors: (TugDetectorConfig, CueDetectorConfig),
) -> CueResult {
    let mut node = IntentNode::new(TugMonitor::new(detectors.0), None).with_cues(detectors.1);
    let mut found = Vec::new();
    let (mut turns_taken, mut tugs_vetoed) = (0, 0);
    for (t, fe) in &estimates {
        if let Ok(Some(report)) = node.on_force(fe) {
            if report.vetoed_by_cue {
                tugs_vetoed += 1;
            } else if plan.protocol.name() == "turning" {
                turns_taken += 1;
            }
        }
        for ev in node.take_cues() {
            if let Some(cue) = Cue::ALL.into_iter().find(|c| c.code() == ev.cue) {
                found.push((*t, cue));
            }
        }
    }
    let window = plan.window();
    let within = |t: f64| window.is_some_and(|(a, b)| t >= a && t <= b);
    let hit = found
        .iter()
        .find(|(t, c)| Some(*c) == plan.protocol.cue() && within(*t));
    let false_positive = found
        .iter()
        .any(|(t, c)| Some(*c) != plan.protocol.cue() || !within(*t));
    CueResult {
        plan: plan.clone(),
        fell,
        detected: hit.is_some(),
        false_positive,
        latency_s: hit.and_then(|(t, _)| plan.pull.map(|(a, _)| t - a)),
        turns_taken,
        tugs_vetoed,
        found,
        estimates,
    }
}

/// Runs one trial with `make`'s controller.
pub fn run_trial(
    model: &RobotModel,
    sim: &TrialSim,
    cnn: &ForceCnn,
    plan: &CuePlan,
    detectors: (TugDetectorConfig, CueDetectorConfig),
    make: &MakeController,
) -> CueResult {
    let mut robot = SimRobot::new(model, sim.physics);
    let mut sensors = Sensors::with_errors(
        SensorNoise::default(),
        sim.sensor_errors,
        ChaCha8Rng::seed_from_u64(plan.seed ^ 0xC0E),
    );
    let mut ctrl = make(model);
    let mut est = Estimator::new(cnn.clone(), model.default_pose).with_standing(model);
    let dt = robot.config().dt_s;
    robot.settle_in_default_pose(0.5);
    let handle = Vector3::from(sim::leash::PersonConfig::default().handle_m);
    let mut fell = false;
    let mut estimates = Vec::new();
    for i in 0..(plan.walk_s / dt).round() as usize {
        let t = i as f64 * dt;
        let yaw = robot.base().orientation.euler_angles().2;
        let (s, c) = yaw.sin_cos();
        let to_world = |x: f64, y: f64, z: f64| Vector3::new(c * x - s * y, s * x + c * y, z);
        let tug = plan
            .tugs
            .iter()
            .find_map(|p| p.force_at(t))
            .map(|(fx, fy)| to_world(fx, fy, 0.0))
            .unwrap_or_else(Vector3::zeros);
        robot.set_external_force(tug);
        let cue_n = plan.pull_n(t);
        if cue_n != 0.0 {
            let [x, y, z] = LEASH_DIRECTION;
            robot.add_force_at_trunk_point(to_world(x, y, z) * cue_n, handle);
        }
        let state = sensors.low_state(&robot);
        let command = if t >= plan.start_walking_s {
            plan.command
        } else {
            VelocityCommand::default()
        };
        if let Some(mut fe) = est.on_low_state(&state, &command, dt) {
            fe.header.stamp_ns = (t * 1e9) as u64;
            estimates.push((t, fe));
        }
        let low = ctrl.step(&state, &command, None, dt);
        est.on_low_cmd(&low);
        robot.step_low_cmd(&low);
        if robot.non_foot_contact() {
            fell = true;
            break;
        }
    }
    judge(plan, fell, estimates, detectors)
}

/// Runs `plans` on `threads` threads, printing progress every 10%.
#[allow(clippy::too_many_arguments)]
pub fn run_all(
    model: &RobotModel,
    condition: Condition,
    cnn: &ForceCnn,
    plans: &[CuePlan],
    detectors: (TugDetectorConfig, CueDetectorConfig),
    threads: usize,
    what: &str,
    make: &MakeController,
) -> Vec<CueResult> {
    crate::run_trials_with_progress(plans.len(), threads, what, |k| {
        let sim = condition.trial(plans[k].seed);
        run_trial(model, &sim, cnn, &plans[k], detectors, make)
    })
}

/// A protocol's figures over its trials.
#[derive(Debug, Clone, Copy)]
pub struct Scores {
    /// Share of trials whose cue was found in its window (NaN without a cue).
    pub accuracy: f64,
    /// Share of trials with a false positive.
    pub fpr: f64,
    /// Median latency of the cues found (s; NaN if none).
    pub median_latency_s: f64,
    pub turns_taken: u32,
    pub tugs_vetoed: u32,
    pub fell: f64,
}

pub fn score(results: &[CueResult]) -> Scores {
    let n = results.len().max(1) as f64;
    let cued = results.iter().any(|r| r.plan.protocol.cue().is_some());
    let mut lat: Vec<f64> = results.iter().filter_map(|r| r.latency_s).collect();
    lat.sort_by(f64::total_cmp);
    Scores {
        accuracy: if cued {
            results.iter().filter(|r| r.detected).count() as f64 / n
        } else {
            f64::NAN
        },
        fpr: results.iter().filter(|r| r.false_positive).count() as f64 / n,
        median_latency_s: lat.get(lat.len() / 2).copied().unwrap_or(f64::NAN),
        turns_taken: results.iter().map(|r| r.turns_taken).sum(),
        tugs_vetoed: results.iter().map(|r| r.tugs_vetoed).sum(),
        fell: results.iter().filter(|r| r.fell).count() as f64 / n,
    }
}

/// The trials as CSV, one row each.
pub fn csv(results: &[CueResult]) -> String {
    let mut s = String::from(
        "protocol,cue,force_n,seed,pull_start_s,pull_duration_s,fell,detected,false_positive,latency_s,turns_taken,tugs_vetoed,found\n",
    );
    for r in results {
        let p = r.plan.protocol;
        let (a, d) = r.plan.pull.unwrap_or((f64::NAN, f64::NAN));
        let found: Vec<String> = r
            .found
            .iter()
            .map(|(t, c)| format!("{}@{t:.2}", c.name()))
            .collect();
        s.push_str(&format!(
            "{},{},{},{},{a:.3},{d:.3},{},{},{},{},{},{},{}\n",
            p.name(),
            p.cue().map_or("none", Cue::name),
            p.force_n().map_or(String::new(), |f| format!("{f:.0}")),
            r.plan.seed,
            u8::from(r.fell),
            u8::from(r.detected),
            u8::from(r.false_positive),
            r.latency_s.map_or(String::new(), |l| format!("{l:.3}")),
            r.turns_taken,
            r.tugs_vetoed,
            found.join(" ")
        ));
    }
    s
}

/// A protocol's scores under one setting of the detector.
pub type ProtocolScores = Vec<(Protocol, Scores)>;

/// The detector settings of a sweep, each with its scores per protocol, best first by
/// [`sweep_cost`].
pub fn sweep(
    results: &[CueResult],
    tug: TugDetectorConfig,
    settings: &[CueDetectorConfig],
    threads: usize,
) -> Vec<(CueDetectorConfig, ProtocolScores, f64)> {
    let mut protocols: Vec<Protocol> = Vec::new();
    for r in results {
        if !protocols.contains(&r.plan.protocol) {
            protocols.push(r.plan.protocol);
        }
    }
    let mut ranked = crate::run_parallel(
        settings.len(),
        threads,
        |k| {
            let scores: ProtocolScores = protocols
                .iter()
                .map(|&p| {
                    let rescored: Vec<CueResult> = results
                        .iter()
                        .filter(|r| r.plan.protocol == p)
                        .map(|r| judge(&r.plan, r.fell, r.estimates.clone(), (tug, settings[k])))
                        .collect();
                    (p, score(&rescored))
                })
                .collect();
            let cost = sweep_cost(&scores);
            (settings[k], scores, cost)
        },
        |_, _, _, _| {},
    );
    ranked.sort_by(|a, b| a.2.total_cmp(&b.2));
    ranked
}

/// What a sweep minimises: cues missed plus false positives, each protocol's share, a stop
/// missed counted twice (a handler must be able to stop the robot).
pub fn sweep_cost(scores: &ProtocolScores) -> f64 {
    scores
        .iter()
        .map(|(p, s)| {
            let weight = if p.cue() == Some(Cue::Stop) { 2.0 } else { 1.0 };
            let missed = if s.accuracy.is_nan() {
                0.0
            } else {
                1.0 - s.accuracy
            };
            weight * missed + s.fpr
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_give_what_their_protocol_says() {
        let p = plan(7, Protocol::Stop(50.0));
        let (a, d) = p.pull.unwrap();
        assert!(
            (p.start_walking_s + 1.0..=p.start_walking_s + 3.0).contains(&a)
                && (0.4..=0.8).contains(&d)
        );
        assert_eq!(p.command.vx_m_s, 0.5);
        // A half sine peaking at the level, pulling toward the hand.
        let peak = p.pull_n(a + d / 2.0);
        assert!((peak - 50.0).abs() < 1e-6);
        assert_eq!(p.pull_n(a - 0.01), 0.0);
        assert_eq!(p.pull_n(a + d + 0.01), 0.0);
        // A push forward while standing.
        let r = plan(7, Protocol::Resume(30.0));
        assert_eq!(r.command.vx_m_s, 0.0);
        let (a, d) = r.pull.unwrap();
        assert!(r.pull_n(a + d / 2.0) < -29.0);
        // Turning both ways over the seeds; no cue in the walks.
        let turns: Vec<f32> = (0..20)
            .map(|k| plan(k, Protocol::TurningStop(50.0)).command.wz_rad_s)
            .collect();
        assert!(turns.contains(&0.6) && turns.contains(&-0.6));
        assert!(plan(3, Protocol::Walk).pull.is_none());
        assert_eq!(plan(3, Protocol::BeginnerTugs).tugs.len(), 2);
    }
}
