//! The intent process's logic without IPC ([`IntentNode`]): tugs from the force estimate,
//! which the guide ([`crate::guide`]) acts on, refuses or logs.

use std::collections::VecDeque;

use ipc_runtime::Rejected;
use ipc_types::{pose_status, tug, CueEvent, ForceEstimate, LidarScan, NavGoal, Pose2D, TugEvent};
use occupancy_map::Pose;
use serde::Deserialize;

use crate::cue::{Cue, CueDetection, CueDetector, CueDetectorConfig};
use crate::guide::Guide;
use crate::tug::{Side, TugDetector, TugDetectorConfig};

/// `config/intent.toml`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntentConfig {
    #[serde(default)]
    pub tug: TugDetectorConfig,
    /// The speed cues' detector, on the estimate's forward value.
    #[serde(default)]
    pub cue: CueDetectorConfig,
    /// The map walked on; without one, tugs are only logged.
    #[serde(default)]
    pub map: Option<std::path::PathBuf>,
    /// Its decision points; by default `NAME.decisions.yaml` beside the map.
    #[serde(default)]
    pub decisions: Option<std::path::PathBuf>,
    #[serde(default)]
    pub guide: crate::guide::GuideConfig,
    /// A process that restarts within this long of the last save (a crash, a `kill -9`, a
    /// stall) takes up the walk where the dead one was: its phase and goal (0: never; it
    /// would start the route again from the first point ahead). Saved every second and on
    /// every new goal, in a file per IPC prefix in the temp folder that the supervisor removes when a stack
    /// starts and stops.
    #[serde(default = "default_resume")]
    pub resume_within_s: f64,
}

fn default_resume() -> f64 {
    5.0
}

impl ipc_runtime::config::Validate for IntentConfig {
    fn validate(&self, problems: &mut Vec<ipc_runtime::config::Invalid>) {
        ipc_runtime::config::validate_table(problems, "tug", &self.tug);
        ipc_runtime::config::validate_table(problems, "cue", &self.cue);
        ipc_runtime::config::validate_table(problems, "guide", &self.guide);
        if !(self.resume_within_s >= 0.0 && self.resume_within_s.is_finite()) {
            problems.push(ipc_runtime::config::Invalid::new(
                "resume_within_s",
                "must be >= 0 (s)",
            ));
        }
    }
}

/// Whether the force estimates run on unbroken: the detectors start their windows afresh
/// where they do not.
#[derive(Debug, Default)]
struct EstimateStream {
    last_stamp_ns: Option<u64>,
}

enum Continuity {
    /// Not valid (the estimator refilling or settling): not for a detector.
    Invalid,
    /// Valid, after a silence of more than [`MAX_ESTIMATE_GAP_NS`].
    Gap,
    Continues,
}

impl EstimateStream {
    fn on_estimate(&mut self, f: &ForceEstimate) -> Continuity {
        if f.valid != 1 {
            self.last_stamp_ns = None;
            return Continuity::Invalid;
        }
        let gap = self
            .last_stamp_ns
            .is_some_and(|last| f.header.stamp_ns.saturating_sub(last) > MAX_ESTIMATE_GAP_NS);
        self.last_stamp_ns = Some(f.header.stamp_ns);
        if gap {
            Continuity::Gap
        } else {
            Continuity::Continues
        }
    }
}

/// Runs the tug detector on the estimate's lateral value (valid estimates only).
pub struct TugMonitor {
    detector: TugDetector,
    /// (sample number, stamp) of the samples in the detector's window.
    stamps: VecDeque<(u64, u64)>,
    pub tugs: u64,
    stream: EstimateStream,
    /// Times the window was started afresh (an invalid estimate or a gap in the stream).
    pub restarts: u64,
}

/// Estimates come every 20 ms; a longer silence is a stopped or restarted estimator.
const MAX_ESTIMATE_GAP_NS: u64 = 100_000_000;

impl TugMonitor {
    pub fn new(config: TugDetectorConfig) -> Self {
        Self {
            detector: TugDetector::new(config),
            stamps: VecDeque::with_capacity(config.window),
            tugs: 0,
            stream: EstimateStream::default(),
            restarts: 0,
        }
    }

    /// The window starts afresh: the samples in it and the ones to come are not one signal.
    fn restart(&mut self) {
        if self.detector.samples() > 0 {
            self.restarts += 1;
        }
        self.detector = TugDetector::new(self.detector.config);
        self.stamps.clear();
    }

    /// One estimate; a TugEvent when a query finds a new tug. An invalid estimate (the
    /// estimator refilling its window, or settling after the controller was replaced) or a
    /// gap in the stream (an estimator stopped or restarted) starts the detector's window
    /// afresh: joined across it, the values before and after made peaks of their own
    /// (`eval chaos`: tugs detected where nobody tugged, right after restarts).
    pub fn on_force(&mut self, f: &ForceEstimate) -> Option<TugEvent> {
        match self.stream.on_estimate(f) {
            Continuity::Invalid => {
                self.restart();
                return None;
            }
            Continuity::Gap => self.restart(),
            Continuity::Continues => {}
        }
        let sample = self.detector.samples();
        if self.stamps.len() == self.detector.config.window {
            self.stamps.pop_front();
        }
        self.stamps.push_back((sample, f.header.stamp_ns));
        let t = self.detector.push(f.value[1])?;
        self.tugs += 1;
        let peak_stamp_ns = self
            .stamps
            .iter()
            .find(|(s, _)| *s == t.sample)
            .map(|(_, st)| *st)
            .unwrap_or(f.header.stamp_ns);
        let mut ev = TugEvent {
            side: t.side.code(),
            disposition: tug::LOGGED,
            source: 0,
            peak_value: t.peak,
            peak_stamp_ns,
            decision_point_id: u32::MAX,
            ..Default::default()
        };
        ev.header.sim_time_ns = f.header.sim_time_ns;
        Some(ev)
    }
}

/// Runs the cue detector on the estimate's forward and lateral values (valid estimates
/// only), restarting it where the stream breaks off as [`TugMonitor`] does.
pub struct CueMonitor {
    detector: CueDetector,
    stream: EstimateStream,
    /// Cues found so far.
    pub cues: u64,
    /// The detector's sample count when the last stop was found.
    last_firm_cue_at: Option<u64>,
}

/// After a stop, a tug within this many samples (1 s at 50 Hz) is the cue's own
/// swing, not a turn: the tug detector confirms a peak up to a second after it, and a pull
/// back while the robot turns swings the lateral estimate too.
pub const CUE_VETOES_TURN_SAMPLES: u64 = 50;

/// A slow cue waits this many samples (1 s at 50 Hz) before it is acted on, and is dropped
/// if a tug is found in that time or was in as long before it: a turn's tug swings the
/// forward estimate back by as much as a gentle pull, and a turn is what the handler meant.
/// A slow is not urgent; a stop is acted on at once.
pub const SLOW_WAITS_FOR_TUG_SAMPLES: u64 = 50;

impl CueMonitor {
    pub fn new(config: CueDetectorConfig) -> Self {
        Self {
            detector: CueDetector::new(config),
            stream: EstimateStream::default(),
            cues: 0,
            last_firm_cue_at: None,
        }
    }

    pub fn config(&self) -> CueDetectorConfig {
        self.detector.config
    }

    fn restart(&mut self) {
        self.detector = CueDetector::new(self.detector.config);
        self.last_firm_cue_at = None;
    }

    /// One estimate; a cue when the detector confirms one.
    pub fn on_force(&mut self, f: &ForceEstimate) -> Option<CueDetection> {
        match self.stream.on_estimate(f) {
            Continuity::Invalid => {
                self.restart();
                return None;
            }
            Continuity::Gap => self.restart(),
            Continuity::Continues => {}
        }
        // Standing, the legs' statics read the push; walking, the network.
        let found = if f.standing == 1 {
            self.detector
                .push_standing(f.standing_force_n[0], f.standing_force_n[1])
        } else {
            self.detector
                .push_walking(f.value[0], f.value[1], f.command_steady == 1)
        }?;
        self.cues += 1;
        Some(found)
    }

    /// A stop found: tugs in the next [`CUE_VETOES_TURN_SAMPLES`] are its swing.
    fn mark_stop(&mut self) {
        self.last_firm_cue_at = Some(self.detector.samples());
    }

    /// Whether a tug found now belongs to a cue rather than a turn: a pull back under way
    /// has been taken for a stop, or a stop was found within
    /// [`CUE_VETOES_TURN_SAMPLES`]. A gentle pull (a slow) does not veto a turn: the slow
    /// gives way to the tug instead ([`SLOW_WAITS_FOR_TUG_SAMPLES`]).
    pub fn vetoes_turn(&self) -> bool {
        self.detector.pulling_past_stop()
            || self
                .last_firm_cue_at
                .is_some_and(|at| self.detector.samples() <= at + CUE_VETOES_TURN_SAMPLES)
    }
}

/// What a tug came to: the event to publish on `intent/tug`, and why it was refused (a wall
/// or a blocked way), when it was.
#[derive(Debug, Clone)]
pub struct TugReport {
    pub event: TugEvent,
    pub refusal: Option<String>,
    /// Not taken for a turn: the handler was pulling back (a speed cue) at the time.
    pub vetoed_by_cue: bool,
}

/// The intent process's logic without IPC: the tug monitor on the force estimate and, with a
/// map, the guide that acts on the tugs and sends the goals. The process wires it to topics
/// (and saves the guide's walk for a replacement); the evaluations drive it in process.
pub struct IntentNode {
    pub monitor: TugMonitor,
    pub cues: CueMonitor,
    /// None: no map, tugs and cues are only logged.
    pub guide: Option<Guide>,
    /// The share of the planner's speed limits the handler's cues keep (1: none given).
    pub speed_scale: f32,
    /// What a slow cue keeps of the speed (`[guide] slow_speed_scale`).
    slow_speed_scale: f32,
    /// Tugs not taken for turns because a cue was under way.
    pub tugs_vetoed_by_cues: u64,
    /// Slow cues dropped because a tug came within [`SLOW_WAITS_FOR_TUG_SAMPLES`] of them.
    pub slows_dropped_for_tugs: u64,
    /// Resumes found while the guide walked at full speed (nothing to resume).
    pub resumes_ignored: u64,
    cue_events: Vec<CueEvent>,
    /// Estimates seen (the clock of the slow cue's wait).
    samples: u64,
    last_tug_at: Option<u64>,
    /// A slow cue found and waiting for a tug: the cue and the sample it was found at.
    pending_slow: Option<(CueDetection, u64)>,
}

impl IntentNode {
    /// With the cue detector's defaults; [`IntentNode::with_cues`] for a config's.
    pub fn new(monitor: TugMonitor, guide: Option<Guide>) -> Self {
        let slow = guide
            .as_ref()
            .map_or(0.5, |g| g.config.slow_speed_scale as f32);
        Self {
            monitor,
            cues: CueMonitor::new(CueDetectorConfig::default()),
            guide,
            speed_scale: 1.0,
            slow_speed_scale: slow,
            tugs_vetoed_by_cues: 0,
            slows_dropped_for_tugs: 0,
            resumes_ignored: 0,
            cue_events: Vec::new(),
            samples: 0,
            last_tug_at: None,
            pending_slow: None,
        }
    }

    /// The cue detector with these settings.
    pub fn with_cues(mut self, config: CueDetectorConfig) -> Self {
        self.cues = CueMonitor::new(config);
        self
    }

    /// A cue found: the speed it leaves (with a guide), and its event for `intent/cue`.
    fn on_cue(&mut self, c: CueDetection, f: &ForceEstimate) {
        let acted = self.guide.as_ref().is_some_and(|g| g.config.act_on_cues);
        if acted {
            self.speed_scale = match c.cue {
                Cue::Stop => 0.0,
                // A slow cue while stood still keeps it still: only a push walks on.
                Cue::Slow => self.speed_scale.min(self.slow_speed_scale),
                Cue::Resume => 1.0,
            };
        }
        let mut ev = CueEvent {
            cue: c.cue.code(),
            disposition: if acted { tug::ACTED } else { tug::LOGGED },
            standing: f.standing,
            peak_value: c.peak,
            stamp_confirmed_ns: f.header.stamp_ns,
            speed_scale: self.speed_scale,
            ..Default::default()
        };
        ev.header.sim_time_ns = f.header.sim_time_ns;
        self.cue_events.push(ev);
    }

    /// Cues for `intent/cue`, oldest first.
    pub fn take_cues(&mut self) -> Vec<CueEvent> {
        std::mem::take(&mut self.cue_events)
    }

    /// A `localisation/pose`: the guide follows a tracked one.
    pub fn on_pose(&mut self, p: &Pose2D) -> Result<(), Rejected> {
        let pose =
            Pose::from_msg(p).ok_or(Rejected("localisation/pose with a non-finite value"))?;
        if let (Some(g), true) = (self.guide.as_mut(), p.status == pose_status::TRACKING) {
            g.on_pose(pose);
        }
        Ok(())
    }

    /// The newest `robot/lidar_scan`: the guide's check of the ways open.
    pub fn on_scan(&mut self, scan: &LidarScan) {
        if let Some(g) = self.guide.as_mut() {
            g.on_scan(scan);
        }
    }

    /// One `estimate/force`: a tug when the detector finds one, with what the guide made of
    /// it (without a guide: the detector's event, logged).
    pub fn on_force(&mut self, f: &ForceEstimate) -> Result<Option<TugReport>, Rejected> {
        if f.value
            .iter()
            .chain(&f.standing_force_n)
            .any(|v| !v.is_finite())
        {
            return Err(Rejected("estimate/force: a non-finite estimate"));
        }
        self.samples += 1;
        let near =
            |at: Option<u64>, now: u64| at.is_some_and(|at| now <= at + SLOW_WAITS_FOR_TUG_SAMPLES);
        match self.cues.on_force(f) {
            Some(c) if c.cue == Cue::Slow => {
                if near(self.last_tug_at, self.samples) {
                    self.slows_dropped_for_tugs += 1;
                } else {
                    self.pending_slow = Some((c, self.samples));
                }
            }
            // A resume at full speed changes nothing: with a guide it is a turn's tug
            // pushing the estimate forward (one vetoed the LEFT tug at a point in the
            // shortened demo), and ignored. Without one it is logged as found.
            Some(c)
                if c.cue == Cue::Resume
                    && self.guide.as_ref().is_some_and(|g| g.config.act_on_cues)
                    && self.speed_scale >= 1.0 =>
            {
                self.resumes_ignored += 1;
            }
            Some(c) => {
                // A stop or a resume overrides a slow still waiting; only a stop (a pull
                // back) vetoes the tugs after it: a push forward is no turn's look-alike.
                self.pending_slow = None;
                if c.cue == Cue::Stop {
                    self.cues.mark_stop();
                }
                self.on_cue(c, f);
            }
            None => {}
        }
        let tug = self.monitor.on_force(f);
        if tug.is_some() {
            self.last_tug_at = Some(self.samples);
            if self.pending_slow.take().is_some() {
                self.slows_dropped_for_tugs += 1;
            }
        }
        if let Some((c, at)) = self.pending_slow {
            if !near(Some(at), self.samples) {
                self.pending_slow = None;
                self.on_cue(c, f);
            }
        }
        let Some(ev) = tug else {
            return Ok(None);
        };
        // A cue the guide does not act on vetoes nothing: a stop found for nothing (one
        // vetoed the LEFT tug at a point in the stack's shortened demo) would cost a turn.
        let acting = self.guide.as_ref().is_some_and(|g| g.config.act_on_cues);
        if (acting || self.guide.is_none()) && self.cues.vetoes_turn() {
            self.tugs_vetoed_by_cues += 1;
            return Ok(Some(TugReport {
                event: ev,
                refusal: None,
                vetoed_by_cue: true,
            }));
        }
        let Some(g) = self.guide.as_mut() else {
            return Ok(Some(TugReport {
                event: ev,
                refusal: None,
                vetoed_by_cue: false,
            }));
        };
        let side = if ev.side == tug::LEFT {
            Side::Left
        } else {
            Side::Right
        };
        let out = g.on_tug(side, ev);
        Ok(Some(TugReport {
            event: out.event,
            refusal: out.refusal,
            vetoed_by_cue: false,
        }))
    }

    /// Tugs the guide refused after the fact (the way turned out blocked), oldest first.
    pub fn take_late_refusals(&mut self) -> Vec<TugReport> {
        self.guide.as_mut().map_or_else(Vec::new, |g| {
            std::mem::take(&mut g.late_refusals)
                .into_iter()
                .map(|o| TugReport {
                    event: o.event,
                    refusal: o.refusal,
                    vetoed_by_cue: false,
                })
                .collect()
        })
    }

    /// What the guide noted for the person's handler (system/health), oldest first.
    pub fn take_notes(&mut self) -> Vec<String> {
        self.guide
            .as_mut()
            .map_or_else(Vec::new, |g| std::mem::take(&mut g.notes))
    }

    /// New goals for `intent/goal`.
    pub fn take_goals(&mut self) -> Vec<NavGoal> {
        self.guide.as_mut().map_or_else(Vec::new, Guide::take_goals)
    }
}
