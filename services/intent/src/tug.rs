//! The tug detector: peak detection (see [`crate::peakdet`]) at 2 Hz over the last 200
//! samples of a 50 Hz signal; a peak within the last 50 samples is a tug, positive LEFT,
//! negative RIGHT (DeFazio et al., CoRL 2023). The same detector runs on the estimated lateral force
//! and, as the paper's baseline, on the raw lateral accelerometer.

use std::collections::VecDeque;

use crate::peakdet::peakdet;

/// LEFT or RIGHT.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "LEFT",
            Side::Right => "RIGHT",
        }
    }

    /// As [`ipc_types::tug`] numbers it.
    pub fn code(self) -> u8 {
        match self {
            Side::Left => ipc_types::tug::LEFT,
            Side::Right => ipc_types::tug::RIGHT,
        }
    }
}

/// The detector's numbers; the defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TugDetectorConfig {
    /// How far the signal must come back from an extremum to confirm it (signal units).
    pub delta: f32,
    /// Samples after a candidate that must stay on the far side of it.
    pub lookahead: usize,
    /// Samples the detector looks at (200 at 50 Hz: 4 s).
    pub window: usize,
    /// A peak within this many of the newest samples is a tug (50: 1 s).
    pub recent: usize,
    /// Query every this many samples (25 at 50 Hz: 2 Hz).
    pub every: usize,
    /// After a tug, peaks within this many samples of it are not tugs (0: the paper's
    /// detector). A tug is followed by the robot's own recovery, which swings the estimate
    /// the other way; a person does not tug left and right within a second.
    pub refractory: usize,
    /// A peak smaller than this in magnitude is not a tug (0: the paper's detector, which
    /// judges the swing alone). The leash's own pull as the robot turns swings the estimate
    /// by a delta with peaks of 0.2 to 0.3, where the person's tugs peak at 0.5 and more.
    pub min_peak: f32,
    /// Of the new peaks a query finds, report the earliest rather than the strongest (false:
    /// the strongest). A tug on the leash's handle is followed, within the same second, by
    /// the robot's recovery and the leash pulling it straight, which swing the estimate the
    /// other way, sometimes further than the tug did; the tug's own peak comes first.
    pub first_peak: bool,
    /// Judge peaks against the window's median rather than zero (false: the paper's
    /// detector). An estimate with a standing offset (sensor biases, a load off centre: on
    /// the realistic robot the walking estimate sits 0.06 to 0.14 to the right) brings one
    /// side's walking troughs past `min_peak` and keeps the other side's tugs under it; a
    /// tug lasts half a second of the window's four, so the median is the walk's own level.
    pub subtract_median: bool,
}

impl Default for TugDetectorConfig {
    fn default() -> Self {
        Self {
            delta: 0.25,
            lookahead: 1,
            window: 200,
            recent: 50,
            every: 25,
            refractory: 0,
            min_peak: 0.0,
            first_peak: false,
            subtract_median: false,
        }
    }
}

impl TugDetectorConfig {
    /// The paper's numbers with another delta (the accelerometer baseline's units differ).
    pub fn with_delta(delta: f32) -> Self {
        Self {
            delta,
            ..Self::default()
        }
    }
}

impl ipc_runtime::config::Validate for TugDetectorConfig {
    fn validate(&self, p: &mut Vec<ipc_runtime::config::Invalid>) {
        use ipc_runtime::config::Invalid;
        if !(self.delta.is_finite() && self.delta > 0.0) {
            p.push(Invalid::new(
                "delta",
                format!("must be positive, got {}", self.delta),
            ));
        }
        if !(self.min_peak.is_finite() && self.min_peak >= 0.0) {
            p.push(Invalid::new(
                "min_peak",
                format!("must be 0 or more, got {}", self.min_peak),
            ));
        }
        for (k, v) in [
            ("lookahead", self.lookahead),
            ("window", self.window),
            ("every", self.every),
        ] {
            if v == 0 {
                p.push(Invalid::new(k, "must be at least 1"));
            }
        }
        if self.recent == 0 || self.recent > self.window {
            p.push(Invalid::new(
                "recent",
                format!("must be 1 to window ({}), got {}", self.window, self.recent),
            ));
        }
    }
}

/// A detected tug.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tug {
    pub side: Side,
    /// The peak's sample number since the detector started.
    pub sample: u64,
    pub peak: f32,
}

/// Feeds on one sample at a time and says when a query finds a new tug.
#[derive(Debug, Clone)]
pub struct TugDetector {
    pub config: TugDetectorConfig,
    window: VecDeque<f32>,
    /// Samples seen so far.
    count: u64,
    /// The newest peak already reported, so a peak several queries see is one tug.
    reported_up_to: Option<u64>,
}

impl TugDetector {
    pub fn new(config: TugDetectorConfig) -> Self {
        Self {
            config,
            window: VecDeque::with_capacity(config.window),
            count: 0,
            reported_up_to: None,
        }
    }

    /// Samples seen so far.
    pub fn samples(&self) -> u64 {
        self.count
    }

    /// One sample (a non-finite one counts as zero). Every `every` samples a query runs; a
    /// new tug, if it finds one.
    pub fn push(&mut self, value: f32) -> Option<Tug> {
        let value = if value.is_finite() { value } else { 0.0 };
        if self.window.len() == self.config.window {
            self.window.pop_front();
        }
        self.window.push_back(value);
        self.count += 1;
        if !self.count.is_multiple_of(self.config.every as u64) {
            return None;
        }
        self.query()
    }

    /// Peak detection over the window now: the strongest peak of the right sign within the
    /// last `recent` samples that has not been reported yet.
    pub fn query(&mut self) -> Option<Tug> {
        let c = self.config;
        let mut signal: Vec<f32> = self.window.iter().copied().collect();
        if c.subtract_median {
            let level = median(&signal);
            signal.iter_mut().for_each(|v| *v -= level);
        }
        let peaks = peakdet(&signal, c.delta, c.lookahead);
        let first = self.count - signal.len() as u64;
        let recent_from = signal.len().saturating_sub(c.recent);
        let candidates = peaks
            .maxima
            .iter()
            .filter(|p| p.value > 0.0)
            .map(|p| (Side::Left, p))
            .chain(
                peaks
                    .minima
                    .iter()
                    .filter(|p| p.value < 0.0)
                    .map(|p| (Side::Right, p)),
            )
            .filter(|(_, p)| p.index >= recent_from && p.value.abs() >= c.min_peak)
            .filter(|(_, p)| {
                self.reported_up_to
                    .is_none_or(|r| first + p.index as u64 > r + c.refractory as u64)
            });
        let best = if c.first_peak {
            candidates.min_by_key(|(_, p)| p.index)?
        } else {
            candidates.max_by(|a, b| a.1.value.abs().total_cmp(&b.1.value.abs()))?
        };
        let sample = first + best.1.index as u64;
        self.reported_up_to = Some(sample);
        Some(Tug {
            side: best.0,
            sample,
            peak: best.1.value,
        })
    }
}

/// The middle value (the mean of the two middle ones for an even count; 0 when empty).
fn median(values: &[f32]) -> f32 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    let mid = v.len() / 2;
    let (_, &mut upper, _) = v.select_nth_unstable_by(mid, f32::total_cmp);
    if v.len() % 2 == 1 {
        upper
    } else {
        let lower = v[..mid].iter().copied().fold(f32::NEG_INFINITY, f32::max);
        0.5 * (lower + upper)
    }
}

/// Runs the detector over a whole recorded signal: every tug, once.
pub fn detect_all(signal: &[f32], config: TugDetectorConfig) -> Vec<Tug> {
    let mut d = TugDetector::new(config);
    signal.iter().filter_map(|&v| d.push(v)).collect()
}
