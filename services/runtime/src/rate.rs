//! A fixed-rate loop that says when it falls behind.

use std::time::{Duration, Instant};

use crate::Ipc;

/// Counts of a [`RateLoop`] since it started, and its rate over the last report window.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoopStats {
    pub iterations: u64,
    /// Cycles whose work ended after the next deadline.
    pub overruns: u64,
    pub target_rate_hz: f32,
    /// Achieved rate since the last call to [`RateLoop::take_rate`].
    pub achieved_rate_hz: f32,
}

/// Runs a body at a fixed period. Deadlines advance by whole periods from the start, so
/// jitter does not accumulate; after an overrun the schedule skips the missed cycles
/// instead of bursting to catch up.
pub struct RateLoop {
    period: Duration,
    next: Instant,
    stats: LoopStats,
    window_start: Instant,
    window_iterations: u64,
}

impl RateLoop {
    /// # Panics
    /// If `rate_hz` is not a positive finite number (configs validate rates before this).
    pub fn new(rate_hz: f64) -> Self {
        assert!(
            rate_hz.is_finite() && rate_hz > 0.0,
            "rate must be positive, got {rate_hz}"
        );
        let now = Instant::now();
        Self {
            period: Duration::from_secs_f64(1.0 / rate_hz),
            next: now,
            stats: LoopStats {
                target_rate_hz: rate_hz as f32,
                ..Default::default()
            },
            window_start: now,
            window_iterations: 0,
        }
    }

    pub fn period(&self) -> Duration {
        self.period
    }

    /// Waits for the next cycle. Returns false when SIGINT/SIGTERM arrived: end the loop.
    pub fn tick(&mut self, ipc: &Ipc) -> bool {
        self.tick_with(|d| ipc.sleep(d))
    }

    /// As [`tick`](Self::tick) with a caller-supplied sleep (returning false to stop); for
    /// loops without a node and for tests.
    pub fn tick_with(&mut self, mut sleep: impl FnMut(Duration) -> bool) -> bool {
        let now = Instant::now();
        if self.stats.iterations > 0 {
            if now > self.next + self.period {
                // The body ran past the deadline it was due by: skip to the next slot.
                self.stats.overruns += 1;
                let behind = (now - self.next).as_nanos() / self.period.as_nanos().max(1);
                self.next += self.period * behind as u32;
            }
            self.next += self.period;
        } else {
            self.next = now;
        }
        let now = Instant::now();
        if self.next > now && !sleep(self.next - now) {
            return false;
        }
        self.stats.iterations += 1;
        self.window_iterations += 1;
        true
    }

    pub fn stats(&self) -> LoopStats {
        self.stats
    }

    /// The achieved rate since the previous call, and restarts the window.
    pub fn take_rate(&mut self) -> LoopStats {
        let now = Instant::now();
        let dt = (now - self.window_start).as_secs_f64();
        if dt > 0.0 {
            self.stats.achieved_rate_hz = (self.window_iterations as f64 / dt) as f32;
        }
        self.window_start = now;
        self.window_iterations = 0;
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_overruns_and_skips_missed_cycles() {
        let mut rl = RateLoop::new(1000.0);
        let mut slept = Vec::new();
        assert!(rl.tick_with(|d| {
            slept.push(d);
            true
        }));
        // A body that takes 5 periods.
        std::thread::sleep(Duration::from_millis(5));
        assert!(rl.tick_with(|d| {
            std::thread::sleep(d);
            true
        }));
        assert_eq!(rl.stats().overruns, 1);
        // Afterwards the loop is back on schedule: the next tick sleeps, it does not burst.
        let mut waited = Duration::ZERO;
        assert!(rl.tick_with(|d| {
            waited = d;
            std::thread::sleep(d);
            true
        }));
        assert!(
            waited > Duration::ZERO && waited <= Duration::from_micros(1100),
            "{waited:?}"
        );
        assert_eq!(rl.stats().overruns, 1);
        assert_eq!(rl.stats().iterations, 3);
    }

    #[test]
    fn stops_when_sleep_says_so() {
        let mut rl = RateLoop::new(100.0);
        assert!(rl.tick_with(|_| true));
        assert!(!rl.tick_with(|_| false));
    }

    #[test]
    fn measures_achieved_rate() {
        let mut rl = RateLoop::new(200.0);
        rl.take_rate();
        for _ in 0..20 {
            rl.tick_with(|d| {
                std::thread::sleep(d);
                true
            });
        }
        let s = rl.take_rate();
        // Generous: the machine is shared, and this only checks the arithmetic is in Hz.
        assert!(
            s.achieved_rate_hz > 50.0 && s.achieved_rate_hz < 400.0,
            "{s:?}"
        );
    }
}
