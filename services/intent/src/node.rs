//! The intent process's logic without IPC ([`IntentNode`]): tugs from the force estimate,
//! which the guide ([`crate::guide`]) acts on, refuses or logs.

use std::collections::VecDeque;

use ipc_runtime::Rejected;
use ipc_types::{pose_status, tug, ForceEstimate, LidarScan, NavGoal, Pose2D, TugEvent};
use occupancy_map::Pose;
use serde::Deserialize;

use crate::guide::Guide;
use crate::tug::{Side, TugDetector, TugDetectorConfig};

/// `config/intent.toml`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntentConfig {
    #[serde(default)]
    pub tug: TugDetectorConfig,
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
        ipc_runtime::config::validate_table(problems, "guide", &self.guide);
        if !(self.resume_within_s >= 0.0 && self.resume_within_s.is_finite()) {
            problems.push(ipc_runtime::config::Invalid::new(
                "resume_within_s",
                "must be >= 0 (s)",
            ));
        }
    }
}

/// Runs the tug detector on the estimate's lateral value (valid estimates only).
pub struct TugMonitor {
    detector: TugDetector,
    /// (sample number, stamp) of the samples in the detector's window.
    stamps: VecDeque<(u64, u64)>,
    pub tugs: u64,
    last_stamp_ns: Option<u64>,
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
            last_stamp_ns: None,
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
        self.last_stamp_ns = None;
    }

    /// One estimate; a TugEvent when a query finds a new tug. An invalid estimate (the
    /// estimator refilling its window, or settling after the controller was replaced) or a
    /// gap in the stream (an estimator stopped or restarted) starts the detector's window
    /// afresh: joined across it, the values before and after made peaks of their own
    /// (`eval chaos`: tugs detected where nobody tugged, right after restarts).
    pub fn on_force(&mut self, f: &ForceEstimate) -> Option<TugEvent> {
        if f.valid != 1 {
            self.restart();
            return None;
        }
        if let Some(last) = self.last_stamp_ns {
            if f.header.stamp_ns.saturating_sub(last) > MAX_ESTIMATE_GAP_NS {
                self.restart();
            }
        }
        self.last_stamp_ns = Some(f.header.stamp_ns);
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

/// What a tug came to: the event to publish on `intent/tug`, and why it was refused (a wall
/// or a blocked way), when it was.
#[derive(Debug, Clone)]
pub struct TugReport {
    pub event: TugEvent,
    pub refusal: Option<String>,
}

/// The intent process's logic without IPC: the tug monitor on the force estimate and, with a
/// map, the guide that acts on the tugs and sends the goals. The process wires it to topics
/// (and saves the guide's walk for a replacement); the evaluations drive it in process.
pub struct IntentNode {
    pub monitor: TugMonitor,
    /// None: no map, tugs are only logged.
    pub guide: Option<Guide>,
}

impl IntentNode {
    pub fn new(monitor: TugMonitor, guide: Option<Guide>) -> Self {
        Self { monitor, guide }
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
        if f.value.iter().any(|v| !v.is_finite()) {
            return Err(Rejected("estimate/force: a non-finite estimate"));
        }
        let Some(ev) = self.monitor.on_force(f) else {
            return Ok(None);
        };
        let Some(g) = self.guide.as_mut() else {
            return Ok(Some(TugReport {
                event: ev,
                refusal: None,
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
