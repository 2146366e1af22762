//! The process's own `Health`, published on `system/health` about twice a second.

use std::time::{Duration, Instant};

use ipc_types::{topics, FixedStr, Health, HealthState};

use crate::{Ipc, IpcError, LoopStats, Publisher, RateLoop};

/// Publishes this process's Health at most every `period`.
pub struct HealthReporter {
    publisher: Publisher<Health>,
    node: FixedStr<32>,
    period: Duration,
    last: Option<Instant>,
    state: HealthState,
    errors: u64,
    rejected_inputs: u64,
    last_error: String,
}

impl HealthReporter {
    pub const DEFAULT_PERIOD: Duration = Duration::from_millis(500);

    pub fn new(ipc: &Ipc) -> Result<Self, IpcError> {
        Ok(Self {
            publisher: ipc.publisher(&topics::HEALTH)?,
            node: FixedStr::new(ipc.name()),
            period: Self::DEFAULT_PERIOD,
            last: None,
            state: HealthState::Starting,
            errors: 0,
            rejected_inputs: 0,
            last_error: String::new(),
        })
    }

    pub fn set_state(&mut self, state: HealthState) {
        self.state = state;
    }

    pub fn state(&self) -> HealthState {
        self.state
    }

    /// Counts an error and keeps its text for the next report.
    pub fn error(&mut self, what: impl Into<String>) {
        self.errors += 1;
        self.last_error = what.into();
    }

    /// Counts a rejected input (NaN, out of range, malformed packet).
    pub fn rejected(&mut self, what: impl Into<String>) {
        self.rejected_inputs += 1;
        self.last_error = what.into();
    }

    /// Publishes if a period has passed since the last report, with the loop's achieved
    /// rate over that period.
    pub fn maybe_report(&mut self, rate: &mut RateLoop) -> Result<bool, IpcError> {
        if self.last.is_some_and(|t| t.elapsed() < self.period) {
            return Ok(false);
        }
        self.report(rate.take_rate())?;
        Ok(true)
    }

    /// For event-driven processes without a [`RateLoop`]: publishes `stats` if a period has
    /// passed since the last report.
    pub fn maybe_report_stats(&mut self, stats: LoopStats) -> Result<bool, IpcError> {
        if self.last.is_some_and(|t| t.elapsed() < self.period) {
            return Ok(false);
        }
        self.report(stats)?;
        Ok(true)
    }

    /// Publishes now.
    pub fn report(&mut self, stats: LoopStats) -> Result<(), IpcError> {
        self.last = Some(Instant::now());
        let msg = Health {
            node: self.node,
            pid: std::process::id(),
            state: self.state as u8,
            loop_rate_hz: stats.achieved_rate_hz,
            target_rate_hz: stats.target_rate_hz,
            iterations: stats.iterations,
            overruns: stats.overruns,
            errors: self.errors,
            rejected_inputs: self.rejected_inputs,
            last_error: FixedStr::new(&self.last_error),
            ..Default::default()
        };
        self.publisher.send(msg)
    }
}
