//! The process's own `Health`, published on `system/health` about twice a second, or as
//! often as the supervisor asks (`SEEING_EYE_HEALTH_PERIOD_MS`): it is also the heartbeat by
//! which the supervisor tells a stalled process from a live one.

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

/// Environment variable in which the supervisor sets a child's health period (ms).
pub const HEALTH_PERIOD_ENV: &str = "SEEING_EYE_HEALTH_PERIOD_MS";

/// The health period from `value` (the environment's), within 10 ms to 60 s, else the default.
pub fn health_period(value: Option<&str>) -> Duration {
    match value.map(|v| v.trim().parse::<u64>()) {
        None => HealthReporter::DEFAULT_PERIOD,
        Some(Ok(ms)) if (10..=60_000).contains(&ms) => Duration::from_millis(ms),
        Some(_) => {
            tracing::warn!(
                value = value.unwrap_or_default(),
                "{HEALTH_PERIOD_ENV} must be 10 to 60000 ms: using the default {:?}",
                HealthReporter::DEFAULT_PERIOD
            );
            HealthReporter::DEFAULT_PERIOD
        }
    }
}

impl HealthReporter {
    pub const DEFAULT_PERIOD: Duration = Duration::from_millis(500);

    pub fn new(ipc: &Ipc) -> Result<Self, IpcError> {
        Ok(Self {
            publisher: ipc.publisher(&topics::HEALTH)?,
            node: FixedStr::new(ipc.name()),
            period: health_period(std::env::var(HEALTH_PERIOD_ENV).ok().as_deref()),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_period_comes_from_the_environment_within_bounds() {
        assert_eq!(health_period(None), HealthReporter::DEFAULT_PERIOD);
        assert_eq!(health_period(Some("50")), Duration::from_millis(50));
        assert_eq!(health_period(Some(" 2000 ")), Duration::from_secs(2));
        for bad in ["0", "9", "60001", "-5", "fast", ""] {
            assert_eq!(
                health_period(Some(bad)),
                HealthReporter::DEFAULT_PERIOD,
                "{bad}"
            );
        }
    }
}

/// An input a node refused (a non-finite value, a count beyond its capacity), with the line
/// the process reports to `system/health` (`HealthReporter::rejected`) as it counts it. The
/// nodes return it so that the process and the evaluations that drive them refuse the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rejected(pub &'static str);

impl std::fmt::Display for Rejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}
