//! The speed cues (the paper's future work): a pull back on the leash slows the guide, a firm
//! one stops it where it stands, a push forward walks on. Read from the force estimate's
//! forward value (`value[0]`, 1 = 100 N, positive forward) at its 50 Hz.
//!
//! Unlike a turn, a stop cannot wait for the pull to end (the tug detector confirms a peak
//! only once the signal has come back from it): a firm pull is a stop as soon as the last
//! `hold` samples' mean is past `stop_below`. A pull that stays between `slow_below` and
//! `stop_below` is a slow cue once it ends (until then it may still become a stop). A pull
//! that is more sideways than back (the lateral value's swing over the pull larger than
//! `lateral_ratio` times the forward one) is a turn, left to the tug detector. A stop is
//! the tug detector's veto (a handler who pulls back while the robot turns is
//! never taken for a turn), and a tug is a slow's: a slow waits a second for one
//! ([`crate::node::IntentNode`]).

use std::collections::VecDeque;

use ipc_types::cue;

/// Which cue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cue {
    Slow,
    Stop,
    Resume,
}

impl Cue {
    pub const ALL: [Cue; 3] = [Cue::Stop, Cue::Slow, Cue::Resume];

    /// As [`ipc_types::cue`] numbers it.
    pub fn code(self) -> u8 {
        match self {
            Cue::Slow => cue::SLOW,
            Cue::Stop => cue::STOP,
            Cue::Resume => cue::RESUME,
        }
    }

    pub fn name(self) -> &'static str {
        cue::name(self.code())
    }
}

/// The cue detector's numbers (signal units: 1 = 100 N of push).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CueDetectorConfig {
    /// A pull back whose `hold` mean falls below minus this begins a cue.
    pub slow_below: f32,
    /// ... and below minus this is a stop, reported at once.
    pub stop_below: f32,
    /// A push forward whose `hold` mean rises above this is a resume.
    pub resume_above: f32,
    /// Samples averaged (5 at 50 Hz: 0.1 s): a single noisy sample is not a cue.
    pub hold: usize,
    /// Samples the baseline is the median of (200: 4 s; 0: judged from zero). The forward
    /// estimate sits off zero by the gait's own pitch and the sensors' biases.
    pub baseline_window: usize,
    /// A pull whose lateral swing exceeds this times its forward swing is a turn, not a cue.
    pub lateral_ratio: f32,
    /// Walking, no cue is taken in the first this many samples (50: 1 s) after the robot
    /// starts from a stand (or the detector starts): the network's forward value swings as
    /// the trot starts, by as much as a firm pull, from the level it read standing. A
    /// handler's firm pull in that second is missed (a pull before it, standing, is read by
    /// the legs' statics).
    pub blind_after_start: usize,
    /// Walking, a slow or a resume needs this many samples in the baseline first (100: 2 s):
    /// as a walk starts the network's forward value drifts to the gait's own level, which
    /// a short window's median lags. A stop is taken at any time.
    pub warmup: usize,
    /// The lateral swing is the largest of the last this many samples (50: 1 s): a turn's
    /// tug swings the forward value too, after its own peak.
    pub lateral_window: usize,
    /// Samples after a cue in which no other cue is taken (the trunk's rebound after a pull,
    /// and the robot's own braking, swing the estimate the other way).
    pub refractory: usize,
    /// Standing still, the push is the legs' statics (`ForceEstimate::standing_force_n`,
    /// zeroed when the robot came to rest, about 1 N of noise) in newtons: these levels
    /// replace the three above, with no baseline. The statics read about 0.7 of a push along
    /// the leash (its horizontal part, through the motors' torque estimate).
    pub standing_slow_below_n: f32,
    pub standing_stop_below_n: f32,
    pub standing_resume_above_n: f32,
}

impl Default for CueDetectorConfig {
    fn default() -> Self {
        Self {
            slow_below: 0.15,
            stop_below: 0.35,
            resume_above: 0.2,
            hold: 5,
            baseline_window: 200,
            lateral_ratio: 1.0,
            blind_after_start: 50,
            warmup: 100,
            lateral_window: 50,
            refractory: 75,
            standing_slow_below_n: 8.0,
            standing_stop_below_n: 16.0,
            standing_resume_above_n: 8.0,
        }
    }
}

impl ipc_runtime::config::Validate for CueDetectorConfig {
    fn validate(&self, p: &mut Vec<ipc_runtime::config::Invalid>) {
        use ipc_runtime::config::Invalid;
        for (k, v) in [
            ("slow_below", self.slow_below),
            ("stop_below", self.stop_below),
            ("resume_above", self.resume_above),
            ("lateral_ratio", self.lateral_ratio),
            ("standing_slow_below_n", self.standing_slow_below_n),
            ("standing_stop_below_n", self.standing_stop_below_n),
            ("standing_resume_above_n", self.standing_resume_above_n),
        ] {
            if !(v.is_finite() && v > 0.0) {
                p.push(Invalid::new(k, format!("must be positive, got {v}")));
            }
        }
        if self.stop_below <= self.slow_below {
            p.push(Invalid::new(
                "stop_below",
                format!(
                    "must be more than slow_below ({}), got {}",
                    self.slow_below, self.stop_below
                ),
            ));
        }
        if self.standing_stop_below_n <= self.standing_slow_below_n {
            p.push(Invalid::new(
                "standing_stop_below_n",
                "must be more than standing_slow_below_n",
            ));
        }
        if self.hold == 0 {
            p.push(Invalid::new("hold", "must be at least 1"));
        }
        if self.lateral_window == 0 {
            p.push(Invalid::new("lateral_window", "must be at least 1"));
        }
    }
}

/// A cue found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CueDetection {
    pub cue: Cue,
    /// The sample that confirmed it (since the detector started).
    pub sample: u64,
    /// The forward value, from the baseline, that decided it (signal units): a stop's or a
    /// resume's `hold` mean when it passed the level, a slow's most negative one.
    pub peak: f32,
}

/// A pull back under way.
#[derive(Debug, Clone, Copy)]
struct Pull {
    /// Its most negative forward value and its largest lateral swing, from the baselines.
    fx_min: f32,
    fy_swing: f32,
    samples: usize,
    /// Reported as a stop already: its end is not a slow.
    stopped: bool,
}

/// Feeds on one estimate at a time; says when a cue is confirmed.
#[derive(Debug, Clone)]
pub struct CueDetector {
    pub config: CueDetectorConfig,
    fx: VecDeque<f32>,
    fy: VecDeque<f32>,
    count: u64,
    pull: Option<Pull>,
    last_cue_at: Option<u64>,
    /// The lateral hold means' magnitudes, newest last (for the lateral swing).
    lateral: VecDeque<f32>,
    /// Reading a standing robot's statics (N / 100), not the network.
    standing: bool,
}

/// The levels a signal is judged by, in its units.
#[derive(Debug, Clone, Copy)]
struct Levels {
    slow: f32,
    stop: f32,
    resume: f32,
    baseline: bool,
}

impl CueDetector {
    pub fn new(config: CueDetectorConfig) -> Self {
        let cap = config.baseline_window.max(config.hold);
        Self {
            config,
            fx: VecDeque::with_capacity(cap),
            fy: VecDeque::with_capacity(cap),
            count: 0,
            pull: None,
            last_cue_at: None,
            lateral: VecDeque::with_capacity(config.lateral_window.max(1)),
            standing: false,
        }
    }

    fn levels(&self) -> Levels {
        let c = self.config;
        if self.standing {
            Levels {
                slow: c.standing_slow_below_n / 100.0,
                stop: c.standing_stop_below_n / 100.0,
                resume: c.standing_resume_above_n / 100.0,
                baseline: false,
            }
        } else {
            Levels {
                slow: c.slow_below,
                stop: c.stop_below,
                resume: c.resume_above,
                baseline: c.baseline_window > 0,
            }
        }
    }

    /// One estimate of a standing robot: the legs' statics (N, x forward, y left), judged
    /// by the `standing_*_n` levels. The first after walking (or the first walking one
    /// after standing) starts the window afresh.
    pub fn push_standing(&mut self, fx_n: f32, fy_n: f32) -> Option<CueDetection> {
        if !self.standing {
            self.standing = true;
            self.rebase();
        }
        self.step(fx_n / 100.0, fy_n / 100.0, false)
    }

    /// Samples seen so far.
    pub fn samples(&self) -> u64 {
        self.count
    }

    /// The signal changes source (the robot stood still or began to walk: the legs' statics
    /// and the network have different levels): the baseline and any pull under way start
    /// afresh; the refractory period after the last cue stays.
    fn rebase(&mut self) {
        self.fx.clear();
        self.fy.clear();
        self.pull = None;
        self.lateral.clear();
    }

    /// Whether the pull back under way has been taken for a stop already.
    pub fn pulling_past_stop(&self) -> bool {
        self.pull.is_some_and(|p| p.stopped)
    }

    /// One estimate's forward and lateral values from the network (non-finite ones count
    /// as zero).
    pub fn push(&mut self, fx: f32, fy: f32) -> Option<CueDetection> {
        self.push_walking(fx, fy, true)
    }

    /// [`CueDetector::push`], told whether the velocity command held steady
    /// (`ForceEstimate::command_steady`): while it changes, the trunk's own acceleration
    /// swings the estimate as a pull would, and no cue is taken (a pull under way is
    /// dropped; the baseline goes on).
    pub fn push_walking(&mut self, fx: f32, fy: f32, command_steady: bool) -> Option<CueDetection> {
        if self.standing {
            self.standing = false;
            self.rebase();
        }
        self.step(fx, fy, !command_steady)
    }

    fn step(&mut self, fx: f32, fy: f32, blind: bool) -> Option<CueDetection> {
        let c = self.config;
        let l = self.levels();
        let fx = if fx.is_finite() { fx } else { 0.0 };
        let fy = if fy.is_finite() { fy } else { 0.0 };
        let cap = c.baseline_window.max(c.hold);
        if self.fx.len() == cap {
            self.fx.pop_front();
            self.fy.pop_front();
        }
        self.fx.push_back(fx);
        self.fy.push_back(fy);
        self.count += 1;
        if self.fx.len() < c.hold {
            return None;
        }
        let (bx, by) = if l.baseline {
            (median(&self.fx), median(&self.fy))
        } else {
            (0.0, 0.0)
        };
        let n = self.fx.len();
        let mean = |v: &VecDeque<f32>, base: f32| {
            v.range(n - c.hold..).map(|x| x - base).sum::<f32>() / c.hold as f32
        };
        let mx = mean(&self.fx, bx);
        let my = mean(&self.fy, by);
        if self.lateral.len() == c.lateral_window.max(1) {
            self.lateral.pop_front();
        }
        self.lateral.push_back(my.abs());
        let lateral_swing = self.lateral.iter().copied().fold(0.0, f32::max);
        let quiet = self
            .last_cue_at
            .is_some_and(|at| self.count <= at + c.refractory as u64);
        let warm = !l.baseline || self.fx.len() >= c.warmup.min(cap);
        if blind || (l.baseline && self.fx.len() < c.blind_after_start.min(cap)) {
            self.pull = None;
            return None;
        }
        let sideways = |fx_swing: f32, fy_swing: f32| fy_swing > c.lateral_ratio * fx_swing;

        // A pull back: begins, grows, may be a stop at once, is a slow when it ends.
        if mx < -l.slow {
            let p = self.pull.get_or_insert(Pull {
                fx_min: 0.0,
                fy_swing: 0.0,
                samples: 0,
                stopped: false,
            });
            p.fx_min = p.fx_min.min(mx);
            p.fy_swing = p.fy_swing.max(lateral_swing);
            p.samples += 1;
            if mx < -l.stop && !p.stopped && !quiet && !sideways(-p.fx_min, p.fy_swing) {
                p.stopped = true;
                let peak = p.fx_min;
                return Some(self.confirm(Cue::Stop, peak));
            }
            return None;
        }
        if mx > -0.5 * l.slow {
            if let Some(p) = self.pull.take() {
                let fy_swing = p.fy_swing.max(lateral_swing);
                if !p.stopped && !quiet && warm && !sideways(-p.fx_min, fy_swing) {
                    return Some(self.confirm(Cue::Slow, p.fx_min));
                }
            }
        }
        // A push forward.
        if mx > l.resume && !quiet && warm && !sideways(mx, lateral_swing) {
            return Some(self.confirm(Cue::Resume, mx));
        }
        None
    }

    fn confirm(&mut self, cue: Cue, peak: f32) -> CueDetection {
        self.last_cue_at = Some(self.count);
        CueDetection {
            cue,
            sample: self.count,
            peak,
        }
    }
}

/// The middle value (the upper of the two middle ones for an even count; 0 when empty).
fn median(values: &VecDeque<f32>) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v: Vec<f32> = values.iter().copied().collect();
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f32::total_cmp).1
}

/// Runs the detector over a whole recorded signal of (forward, lateral) values.
pub fn detect_all(signal: &[(f32, f32)], config: CueDetectorConfig) -> Vec<CueDetection> {
    let mut d = CueDetector::new(config);
    signal.iter().filter_map(|&(x, y)| d.push(x, y)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 4 s of a walk's noise-free level, then `pull` for `n` samples, then the level again.
    fn signal(level: (f32, f32), pull: (f32, f32), n: usize) -> Vec<(f32, f32)> {
        let mut s = vec![level; 200];
        s.extend(std::iter::repeat_n((level.0 + pull.0, level.1 + pull.1), n));
        s.extend(std::iter::repeat_n(level, 150));
        s
    }

    fn cues(s: &[(f32, f32)]) -> Vec<Cue> {
        detect_all(s, CueDetectorConfig::default())
            .into_iter()
            .map(|d| d.cue)
            .collect()
    }

    #[test]
    fn a_firm_pull_back_stops_at_once_and_is_not_also_a_slow() {
        let s = signal((0.05, -0.1), (-0.5, 0.05), 25);
        let found = detect_all(&s, CueDetectorConfig::default());
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].cue, Cue::Stop);
        // Confirmed within the hold's 5 samples of the pull's start (sample 200), not at its end.
        assert!(found[0].sample <= 206, "{found:?}");
        // The hold's mean when it passed the stop level, from the baseline (0.05).
        let peak = found[0].peak;
        assert!((-0.5 - 1e-4..-0.35).contains(&peak), "{found:?}");
    }

    #[test]
    fn a_gentle_pull_back_slows_when_it_ends() {
        let s = signal((0.05, 0.0), (-0.25, 0.0), 25);
        let found = detect_all(&s, CueDetectorConfig::default());
        assert_eq!(found.iter().map(|d| d.cue).collect::<Vec<_>>(), [Cue::Slow]);
        assert!(found[0].sample > 225, "after the pull: {found:?}");
    }

    #[test]
    fn a_push_forward_resumes_and_sideways_pulls_are_turns_not_cues() {
        assert_eq!(cues(&signal((0.0, 0.0), (0.4, 0.0), 20)), [Cue::Resume]);
        // Back and to the side, more side than back: a turn.
        assert!(cues(&signal((0.0, 0.0), (-0.4, 0.6), 20)).is_empty());
        assert!(cues(&signal((0.0, 0.0), (0.3, -0.5), 20)).is_empty());
        // Under the thresholds: nothing.
        assert!(cues(&signal((0.0, 0.0), (-0.1, 0.0), 40)).is_empty());
        assert!(cues(&signal((0.0, 0.0), (0.15, 0.0), 40)).is_empty());
    }

    #[test]
    fn the_rebound_after_a_pull_is_not_a_resume() {
        let mut s = signal((0.0, 0.0), (-0.5, 0.0), 20);
        // The trunk swings forward as the pull lets go.
        for v in s.iter_mut().skip(220).take(10) {
            v.0 = 0.4;
        }
        assert_eq!(cues(&s), [Cue::Stop]);
    }

    #[test]
    fn standing_the_statics_are_judged_in_newtons_from_zero() {
        let c = CueDetectorConfig::default();
        let mut d = CueDetector::new(c);
        // Walking at the network's level, then standing: a 12 N push forward is a resume
        // (the network's +0.12 would not be), found within the hold.
        for _ in 0..100 {
            assert_eq!(d.push(-0.12, 0.0), None);
        }
        for _ in 0..50 {
            assert_eq!(d.push_standing(0.5, -0.3), None);
        }
        let found: Vec<_> = (0..20).filter_map(|_| d.push_standing(12.0, 0.0)).collect();
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].cue, Cue::Resume);
        assert!(found[0].sample <= 155, "{found:?}");
        // Walking again: the network's standing level is not a pull.
        let mut d = CueDetector::new(c);
        for _ in 0..100 {
            d.push_standing(0.0, 0.0);
        }
        assert!((0..300).filter_map(|_| d.push(-0.3, 0.0)).next().is_none());
    }

    #[test]
    fn a_standing_offset_is_the_baseline_not_a_pull() {
        // The estimate sitting at -0.4 for the whole walk: no cue (judged from zero, a stop).
        assert!(cues(&[(-0.4, 0.0); 600]).is_empty());
        let from_zero = CueDetectorConfig {
            baseline_window: 0,
            ..Default::default()
        };
        let found = detect_all(&[(-0.4, 0.0); 600], from_zero);
        assert_eq!(found.iter().map(|d| d.cue).collect::<Vec<_>>(), [Cue::Stop]);
    }
}
