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
        crate::wake::set_fine_timer_slack();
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
    pub fn tick_with(&mut self, sleep: impl FnMut(Duration) -> bool) -> bool {
        self.tick_at(Instant::now(), sleep)
    }

    /// As [`tick_with`](Self::tick_with), the cycle's work having ended at `now`: the
    /// schedule's arithmetic on a clock the caller gives, so tests need not race the real one.
    pub fn tick_at(&mut self, now: Instant, mut sleep: impl FnMut(Duration) -> bool) -> bool {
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
        // On a given clock: a real one under load (CI beside a training) overran the third
        // cycle too.
        let ms = Duration::from_millis(1);
        let mut rl = RateLoop::new(1000.0);
        let t0 = Instant::now();
        let mut slept = Vec::new();
        let mut record = |d| {
            slept.push(d);
            true
        };
        assert!(rl.tick_at(t0, &mut record));
        // A body that takes 5 periods: one overrun, the missed slots skipped.
        assert!(rl.tick_at(t0 + 5 * ms, &mut record));
        assert_eq!(rl.stats().overruns, 1);
        // Afterwards the loop is back on schedule: the next tick sleeps to its slot, it does
        // not burst.
        assert!(rl.tick_at(t0 + 6 * ms + Duration::from_micros(200), &mut record));
        assert_eq!(rl.stats().overruns, 1);
        assert_eq!(rl.stats().iterations, 3);
        assert_eq!(slept, [ms, Duration::from_micros(800)]);
    }

    #[test]
    fn keeps_time_on_the_real_clock() {
        let mut rl = RateLoop::new(1000.0);
        let start = Instant::now();
        for _ in 0..20 {
            assert!(rl.tick_with(|d| {
                std::thread::sleep(d);
                true
            }));
        }
        // 19 periods at least (the first tick does not wait); no upper bound on a shared
        // machine.
        assert!(
            start.elapsed() >= Duration::from_millis(19),
            "{:?}",
            start.elapsed()
        );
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
