//! The paced wake-up: how a subscriber of a fixed-rate topic sees each sample within a
//! microsecond or two of its publication without burning a core.
//!
//! iceoryx2's event wake-up (a unix datagram socket per listener in 0.10: `strace` shows a
//! `setsockopt(SO_RCVTIMEO)`, a blocking `recvfrom`, and four `fcntl` and one more `recvfrom`
//! to drain, per sample) costs what any kernel wake-up of a sleeping process costs: 10 to 25
//! us on the machines this was measured on, no better than a blocking UDP socket. A busy
//! poll sees a sample in about 1 us but burns a core per subscriber.
//!
//! The control topics are fixed-rate (500 Hz): a state every 2 ms, each command a fixed time
//! after its state. So the waiter learns the period from the publishers' own stamps (the
//! header's `stamp_ns`, CLOCK_MONOTONIC, taken just before the send), sleeps on a high-
//! resolution timer until just before the next sample is due, and polls the shared memory
//! for the last few tens of microseconds. The kernel's wake-up latency then falls before the
//! sample rather than after it. How early it wakes (the lead) adapts to how late this
//! process's sleeps end and to how much the arrivals jitter; when arrivals are not regular
//! (a paused simulation, several publishers, a burst), it has no lock and waits on the event
//! as before. Either way a sample that arrives is never missed: past its polling window the
//! waiter falls back to the event.

use std::time::Duration;

use crate::monotonic_ns;

/// Settings of the paced wake-up (defaults are what the benchmarks ran).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PacedConfig {
    /// Intervals within this fraction of the learnt period count as regular.
    pub tolerance: f64,
    /// Regular intervals in a row before the waiter trusts its prediction.
    pub lock_after: u32,
    /// Bounds on how early before the predicted arrival it starts polling (us).
    pub lead_min_us: f64,
    pub lead_max_us: f64,
    /// The longest it polls past the predicted arrival before waiting on the event (us).
    pub poll_after_max_us: f64,
    /// Samples per trial of each mode: the waiter waits on the event for `event_epoch`
    /// samples (its latency the reference), then paced for `paced_epoch`, and keeps paced
    /// only while it is faster at the 98th percentile and polls less than `max_polling`
    /// of the time.
    pub event_epoch: u32,
    pub paced_epoch: u32,
    pub max_polling: f64,
    /// How much more a paced epoch may make the thread wait for a core per sample than the
    /// event epoch did (us, beyond half as much again).
    pub max_queued_us: f64,
}

impl Default for PacedConfig {
    fn default() -> Self {
        Self {
            tolerance: 0.2,
            lock_after: 8,
            lead_min_us: 15.0,
            lead_max_us: 400.0,
            poll_after_max_us: 150.0,
            event_epoch: 256,
            paced_epoch: 256,
            max_polling: 0.05,
            max_queued_us: 10.0,
        }
    }
}

/// The period and phase of a stream, from the stamps of its samples.
#[derive(Debug, Clone, Default)]
pub struct ArrivalClock {
    last_stamp_ns: Option<u64>,
    period_ns: Option<f64>,
    /// Mean absolute deviation of regular intervals from the period (ns).
    jitter_ns: f64,
    regular_in_a_row: u32,
    /// Intervals of 2 to 4 periods in a row.
    multiples_in_a_row: u32,
    /// An irregular interval, which becomes the period if the next one agrees.
    candidate_ns: Option<f64>,
    /// The publisher's slot of the last sample: its stamp less how late it came (ns).
    slot_ns: Option<f64>,
    /// Samples in a row that fell on no slot of the grid.
    off_grid_in_a_row: u32,
    /// Whether the previous sample fell on the slot after the one before it.
    previous_on_slot: bool,
    /// The first on-grid stamp since the period was learnt, and the slots since it.
    anchor: Option<(f64, f64)>,
}

impl ArrivalClock {
    /// Takes one sample's publish stamp (CLOCK_MONOTONIC ns), in the order received.
    /// Returns how late the sample came after its slot (ns) when it fell on the grid.
    pub fn observe(&mut self, stamp_ns: u64, config: &PacedConfig) -> Option<f64> {
        let Some(last) = self.last_stamp_ns.replace(stamp_ns) else {
            self.slot_ns = Some(stamp_ns as f64);
            return None;
        };
        let Some(interval) = stamp_ns.checked_sub(last).map(|d| d as f64) else {
            // A stamp from the past: another publisher, or a restart. Start again.
            self.reset_keep_last(stamp_ns);
            return None;
        };
        if interval <= 0.0 {
            return None; // a repeat, or two publishers in step: nothing learnt
        }
        let (Some(period), Some(slot)) = (self.period_ns, self.slot_ns) else {
            self.period_ns = Some(interval);
            self.slot_ns = Some(stamp_ns as f64);
            return None;
        };
        let t = stamp_ns as f64;
        // Which of the publisher's slots this sample belongs to, and how far off it is.
        let k = ((t - slot) / period).round().max(1.0);
        let late = t - (slot + k * period);
        let on_grid = late.abs() <= config.tolerance * period && k <= 4.0;
        if !on_grid {
            // Off the grid: one such sample (a cycle the hypervisor stretched) leaves the
            // lock; two in a row, or a pause, mean the stream changed. Two irregular
            // intervals that agree with each other make a new period.
            self.off_grid_in_a_row += 1;
            let agrees = self
                .candidate_ns
                .is_some_and(|c| (interval - c).abs() <= config.tolerance * c);
            if agrees {
                self.relearn(interval, stamp_ns);
            } else {
                self.candidate_ns = Some(interval);
                if self.off_grid_in_a_row >= 2 || interval > 4.0 * period {
                    self.regular_in_a_row = 0;
                    self.multiples_in_a_row = 0;
                    self.slot_ns = Some(t);
                    self.anchor = None;
                }
            }
            self.previous_on_slot = false;
            return None;
        }
        self.off_grid_in_a_row = 0;
        self.candidate_ns = None;
        // Over many slots the stamps' span gives the period to a fraction of a microsecond
        // (each stamp's delay after its slot is at most a few hundred us, divided by the
        // slots between): the neighbours' intervals below only start it.
        let slots = match self.anchor {
            None => {
                self.anchor = Some((t, 0.0));
                0.0
            }
            Some((t0, n)) => {
                let slots = n + k;
                self.anchor = Some((t0, slots));
                if slots >= 32.0 {
                    self.period_ns = Some((t - t0) / slots);
                }
                slots
            }
        };
        if k == 1.0 {
            if slots < 32.0
                && self.previous_on_slot
                && (interval - period).abs() <= config.tolerance * period
            {
                // Intervals between neighbouring samples are unbiased (each sample's delay
                // after its slot is drawn alike): they, not the grid, give the period.
                self.period_ns = Some(period + 0.05 * (interval - period));
                self.jitter_ns += 0.05 * ((interval - period).abs() - self.jitter_ns);
            }
            self.regular_in_a_row = self.regular_in_a_row.saturating_add(1);
            self.multiples_in_a_row = 0;
        } else {
            // A lost sample, or a cycle the publisher skipped: the phase holds. Several in a
            // row mean the stream is slower than learnt: learn it again.
            self.multiples_in_a_row += 1;
            if self.multiples_in_a_row >= 3 {
                self.relearn(interval, stamp_ns);
                return None;
            }
        }
        self.previous_on_slot = k == 1.0;
        // A fixed-rate loop publishes at its deadline plus how late its own sleep ended,
        // never before: the grid follows the earliest samples at once and creeps toward
        // later ones, so it sits at the slots, not at the mean.
        let grid = slot + k * period;
        self.slot_ns = Some(if late < 0.0 { t } else { grid + 0.1 * late });
        Some(late.max(0.0))
    }

    fn relearn(&mut self, period_ns: f64, stamp_ns: u64) {
        self.period_ns = Some(period_ns);
        self.slot_ns = Some(stamp_ns as f64);
        self.jitter_ns = 0.0;
        self.regular_in_a_row = 0;
        self.multiples_in_a_row = 0;
        self.off_grid_in_a_row = 0;
        self.candidate_ns = None;
        self.previous_on_slot = false;
        self.anchor = None;
    }

    fn reset_keep_last(&mut self, stamp_ns: u64) {
        *self = Self {
            last_stamp_ns: Some(stamp_ns),
            ..Self::default()
        };
    }

    /// Whether the stream has been regular long enough to predict.
    pub fn locked(&self, config: &PacedConfig) -> bool {
        self.regular_in_a_row >= config.lock_after
    }

    pub fn period_ns(&self) -> Option<f64> {
        self.period_ns
    }

    pub fn jitter_ns(&self) -> f64 {
        self.jitter_ns
    }

    /// The slot after the last sample's (ns).
    pub fn slot_after_last_ns(&self) -> Option<f64> {
        Some(self.slot_ns? + self.period_ns?)
    }

    /// The next slot of the publisher whose polling window (until `after_ns` past it) has not
    /// ended by `now_ns`.
    pub fn next_arrival_ns(&self, now_ns: u64, after_ns: f64) -> Option<u64> {
        let (last, period) = (self.slot_ns?, self.period_ns?);
        if period <= 0.0 {
            return None;
        }
        let mut k = 1.0;
        let behind = now_ns as f64 - after_ns - last;
        if behind > period {
            k = (behind / period).floor() + 1.0;
        }
        Some((last + k * period) as u64)
    }
}

/// What the paced waiter did, for the benchmarks and the process's health.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WakeStats {
    /// Waits that found the sample by polling.
    pub polled: u64,
    /// Waits that found a sample already there on waking from the timer (woke too late).
    pub late_wake: u64,
    /// Waits that fell back to the event (no lock, or the sample missed its window).
    pub event: u64,
    /// Time spent polling (ns).
    pub polling_ns: u64,
    /// Paced epochs begun, and those that ended back on the event (slower, or over budget).
    pub paced_trials: u64,
    pub paced_refused: u64,
    /// Waits that ended without a sample (timeout, or a wake-up with nothing there).
    pub empty: u64,
    /// Samples scored for their mode's epoch (the first after each successful wait).
    pub scored: u64,
}

/// The recent values of a quantity and a high quantile of them: one outlier (a sleep the
/// hypervisor stretched to 3 ms) moves it for as long as it is among the recent values,
/// not for hundreds of cycles as a decaying maximum would.
#[derive(Debug, Clone)]
pub struct RecentQuantile {
    values: Vec<f64>,
    sorted: Vec<f64>,
    next: usize,
    cached: f64,
    since_update: usize,
    quantile: f64,
}

impl RecentQuantile {
    const LEN: usize = 128;
    /// How often (values) the quantile is recomputed: a sort of 128 values.
    const EVERY: usize = 16;

    pub fn new(quantile: f64, initial: f64) -> Self {
        Self {
            values: Vec::with_capacity(Self::LEN),
            sorted: Vec::with_capacity(Self::LEN),
            next: 0,
            cached: initial,
            since_update: 0,
            quantile,
        }
    }

    pub fn push(&mut self, v: f64) {
        if self.values.len() < Self::LEN {
            self.values.push(v);
        } else {
            self.values[self.next] = v;
        }
        self.next = (self.next + 1) % Self::LEN;
        self.since_update += 1;
        if self.since_update >= Self::EVERY || self.values.len() <= Self::EVERY {
            self.since_update = 0;
            // A kept buffer: this runs on the receive path, so no allocation there.
            self.sorted.clear();
            self.sorted.extend_from_slice(&self.values);
            self.sorted.sort_unstable_by(f64::total_cmp);
            let rank = ((self.sorted.len() - 1) as f64 * self.quantile).round() as usize;
            self.cached = self.sorted[rank];
        }
    }

    pub fn value(&self) -> f64 {
        self.cached
    }
}

/// Which way the waiter waits now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// On the event, measuring its latency as the reference.
    Event,
    /// Timer, then polling.
    Paced,
}

/// The wake-up state of one subscriber on the paced path.
///
/// Polling pays only where the core is there when the sample comes. On the 2-core machine
/// with the whole stack running, locomotion's timer wake-ups ended 300 us late, its polling
/// took 15% of a core and the state-to-command p99 rose from 0.3 ms (event) to 1.4 ms
/// (`ipc-bench --control-loop`). So the waiter measures both: it waits on the event for an
/// epoch, then paced for one, and stays paced only while that is faster at the 98th
/// percentile and within its polling budget; otherwise it goes back to the event and tries
/// again after the next event epoch.
#[derive(Debug, Clone)]
pub struct PacedWaiter {
    pub config: PacedConfig,
    pub clock: ArrivalClock,
    /// How late this thread's timer sleeps end (ns).
    oversleep: RecentQuantile,
    /// How late samples come after their publisher's slot (ns).
    delay: RecentQuantile,
    pub stats: WakeStats,
    /// The slot the last wait expected (diagnostics).
    pub last_due_ns: u64,
    mode: Mode,
    /// Samples seen in this mode's epoch, when it began, and its polling then (ns).
    epoch: (u32, u64, u64),
    /// Latency from publish to the wait's return, this epoch (ns).
    epoch_latency: RecentQuantile,
    /// The last event epoch's 98th percentile (ns).
    event_p98_ns: Option<f64>,
    /// When the last successful wait returned (ns), for the next sample's latency.
    found_at: Option<u64>,
    /// This thread's run-queue wait at the epoch's start (ns, /proc/thread-self/schedstat),
    /// and per sample in the last event epoch and the last epoch.
    epoch_queued_ns: Option<u64>,
    event_queued_ns: Option<f64>,
    last_queued_us: Option<f64>,
    /// How many event epochs long the next event epoch is.
    backoff: u32,
}

impl PacedWaiter {
    pub fn new(config: PacedConfig) -> Self {
        set_fine_timer_slack();
        Self {
            config,
            clock: ArrivalClock::default(),
            oversleep: RecentQuantile::new(0.98, 20_000.0),
            delay: RecentQuantile::new(0.98, 0.0),
            stats: WakeStats::default(),
            last_due_ns: 0,
            mode: Mode::Event,
            epoch: (0, monotonic_ns(), 0),
            epoch_latency: RecentQuantile::new(0.98, 0.0),
            event_p98_ns: None,
            found_at: None,
            epoch_queued_ns: run_queue_wait_ns(),
            event_queued_ns: None,
            last_queued_us: None,
            backoff: 1,
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Takes a received sample's publish stamp: learns the stream's clock and how late
    /// samples come after their slots, scores the mode, and changes it at an epoch's end.
    pub fn observe(&mut self, stamp_ns: u64) {
        if let Some(late) = self.clock.observe(stamp_ns, &self.config) {
            self.delay.push(late);
        }
        let Some(at) = self.found_at.take() else {
            return; // not the first sample after a wait (a backlog)
        };
        self.epoch_latency.push(at.saturating_sub(stamp_ns) as f64);
        self.epoch.0 += 1;
        self.stats.scored += 1;
        let length = match self.mode {
            Mode::Event => self.config.event_epoch.saturating_mul(self.backoff),
            Mode::Paced => self.config.paced_epoch,
        };
        if self.epoch.0 < length {
            return;
        }
        let now = monotonic_ns();
        let p98 = self.epoch_latency.value();
        let polling = (self.stats.polling_ns - self.epoch.2) as f64
            / (now.saturating_sub(self.epoch.1)).max(1) as f64;
        let queued = run_queue_wait_ns();
        let queued_per_sample = match (queued, self.epoch_queued_ns) {
            (Some(b), Some(a)) => Some(b.saturating_sub(a) as f64 / self.epoch.0.max(1) as f64),
            _ => None,
        };
        self.mode = match self.mode {
            Mode::Event => {
                self.event_p98_ns = Some(p98);
                self.event_queued_ns = queued_per_sample;
                self.stats.paced_trials += 1;
                Mode::Paced
            }
            Mode::Paced => {
                let faster = self.event_p98_ns.is_none_or(|e| p98 < e);
                // Polling that makes this thread wait for a core more than it did on the
                // event takes the core from the loop's own work: its compute then waits.
                let crowded = match (queued_per_sample, self.event_queued_ns) {
                    (Some(p), Some(e)) => p > 1.5 * e + self.config.max_queued_us * 1e3,
                    _ => false,
                };
                if faster && !crowded && polling <= self.config.max_polling {
                    self.backoff = 1;
                    Mode::Paced
                } else {
                    // Each refusal doubles the next event epoch (to 64 of them, half a
                    // minute at 500 Hz): a crowded machine is rarely tried, and each trial
                    // costs the control loop.
                    self.stats.paced_refused += 1;
                    self.backoff = (self.backoff * 2).min(64);
                    Mode::Event
                }
            }
        };
        self.last_queued_us = queued_per_sample.map(|q| q / 1e3);
        self.epoch = (0, now, self.stats.polling_ns);
        self.epoch_queued_ns = queued;
        self.epoch_latency = RecentQuantile::new(0.98, 0.0);
    }

    /// The waiter's state in one line: period, lock, lead and window (us).
    pub fn describe(&self) -> String {
        format!(
            "mode={:?} epoch={} event_p98_us={:.1} queued_per_sample_us={:?} period_us={:.1} locked={} lead_us={:.1} poll_after_us={:.1} oversleep_us={:.1} delay_us={:.1}",
            self.mode,
            self.epoch.0,
            self.event_p98_ns.unwrap_or(f64::NAN) / 1e3,
            self.last_queued_us.map(|q| (q * 10.0).round() / 10.0),
            self.clock.period_ns().unwrap_or(f64::NAN) / 1e3,
            self.clock.locked(&self.config),
            self.lead_ns() / 1e3,
            self.poll_after_ns() / 1e3,
            self.oversleep.value() / 1e3,
            self.delay.value() / 1e3,
        )
    }

    /// How early before a predicted arrival polling starts (ns).
    pub fn lead_ns(&self) -> f64 {
        let c = &self.config;
        (self.oversleep.value() + 5_000.0).clamp(c.lead_min_us * 1e3, c.lead_max_us * 1e3)
    }

    /// How long past the slot polling goes on before the event takes over (ns).
    fn poll_after_ns(&self) -> f64 {
        (self.delay.value() + 10_000.0).min(self.config.poll_after_max_us * 1e3)
    }

    /// Waits up to `timeout` for `has_sample` to say yes: timer sleep, then polling, when the
    /// clock is locked; otherwise (and past the polling window) `event_wait`, which must
    /// return when a publisher signals or its timeout passes. True when a sample is there.
    pub fn wait(
        &mut self,
        timeout: Duration,
        has_sample: impl FnMut() -> bool,
        event_wait: impl FnMut(Duration),
    ) -> bool {
        let found = self.wait_inner(timeout, has_sample, event_wait);
        if found {
            self.found_at = Some(monotonic_ns());
        } else {
            self.stats.empty += 1;
        }
        found
    }

    fn wait_inner(
        &mut self,
        timeout: Duration,
        mut has_sample: impl FnMut() -> bool,
        mut event_wait: impl FnMut(Duration),
    ) -> bool {
        let start = monotonic_ns();
        let deadline = start.saturating_add(timeout.as_nanos().min(u64::MAX as u128) as u64);
        if self.mode == Mode::Paced && self.clock.locked(&self.config) {
            let after = self.poll_after_ns();
            // Only the slot after the last sample's: when that one's window passed empty,
            // its sample is late (or lost), and sleeping to the slot after it would leave
            // a late sample unseen for a period; the event catches it instead.
            let next = self.clock.next_arrival_ns(start, after);
            let missed = next
                .zip(self.clock.slot_after_last_ns())
                .is_some_and(|(due, first)| {
                    due as f64 > first + 0.5 * self.clock.period_ns().unwrap_or(0.0)
                });
            if let Some(due) = next.filter(|_| !missed) {
                self.last_due_ns = due;
                let poll_from = due.saturating_sub(self.lead_ns() as u64).min(deadline);
                let now = monotonic_ns();
                if poll_from > now {
                    std::thread::sleep(Duration::from_nanos(poll_from - now));
                    let woke = monotonic_ns();
                    self.oversleep.push(woke.saturating_sub(poll_from) as f64);
                    if has_sample() {
                        self.stats.late_wake += 1;
                        return true;
                    }
                }
                let poll_until = (due + after as u64).min(deadline);
                let polling_from = monotonic_ns();
                loop {
                    if has_sample() {
                        self.stats.polled += 1;
                        self.stats.polling_ns += monotonic_ns() - polling_from;
                        return true;
                    }
                    let now = monotonic_ns();
                    if now >= poll_until {
                        self.stats.polling_ns += now - polling_from;
                        // Preempted between the look and the clock: one more look.
                        if has_sample() {
                            self.stats.polled += 1;
                            return true;
                        }
                        break;
                    }
                    // Not sched_yield: a yield hands the core to whatever is runnable for
                    // up to a time slice, and it counts as waiting for a core, which the
                    // epochs use to tell a crowded machine.
                    std::hint::spin_loop();
                }
            }
        }
        self.stats.event += 1;
        // A wake-up can be a notification left from a sample found by polling: wait again
        // (a few times at most) rather than report no sample, since the next wait would
        // sleep until the next slot while this late sample sat there.
        for _ in 0..3 {
            if has_sample() {
                return true;
            }
            let now = monotonic_ns();
            if now >= deadline {
                return false;
            }
            event_wait(Duration::from_nanos(deadline - now));
        }
        has_sample()
    }
}

/// How long this thread has waited on a run queue for a core, in total (ns): the second
/// field of /proc/thread-self/schedstat. None where the kernel does not keep it.
fn run_queue_wait_ns() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    text.split_whitespace().nth(1)?.parse().ok()
}

/// Timer sleeps of this thread end within about a microsecond of when they were asked for,
/// instead of the default 50 us of slack the kernel may add to batch wake-ups. The paced
/// waiter needs it to wake just before a sample, and [`RateLoop`](crate::RateLoop) sets it
/// so that a fixed-rate publisher keeps its slots (its jitter is the waiter's margin).
pub fn set_fine_timer_slack() {
    // SAFETY: prctl(PR_SET_TIMERSLACK) takes a value and changes only this thread's slack.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1000 as libc::c_ulong, 0, 0, 0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(clock: &mut ArrivalClock, stamps: impl IntoIterator<Item = u64>) {
        let c = PacedConfig::default();
        for s in stamps {
            clock.observe(s, &c);
        }
    }

    #[test]
    fn a_regular_stream_locks_and_predicts_the_next_stamp() {
        let c = PacedConfig::default();
        let mut clock = ArrivalClock::default();
        // 500 Hz with +-10 us of jitter.
        let stamps: Vec<u64> = (0..40)
            .map(|i| 1_000_000_000 + i * 2_000_000 + if i % 2 == 0 { 10_000 } else { 0 })
            .collect();
        feed(&mut clock, stamps.iter().copied().take(5));
        assert!(!clock.locked(&c), "locked after 4 intervals");
        feed(&mut clock, stamps.iter().copied().skip(5));
        assert!(clock.locked(&c));
        let period = clock.period_ns().unwrap();
        assert!((period - 2e6).abs() < 20_000.0, "period {period}");
        let last = *stamps.last().unwrap();
        let next = clock.next_arrival_ns(last + 100_000, 20_000.0).unwrap();
        assert!(next.abs_diff(last + 2_000_000) < 30_000, "next {next}");
    }

    #[test]
    fn a_missed_sample_keeps_the_lock_and_a_pause_loses_it() {
        let c = PacedConfig::default();
        let mut clock = ArrivalClock::default();
        feed(&mut clock, (0..20).map(|i| i * 2_000_000));
        assert!(clock.locked(&c));
        // One sample lost: the next comes two periods later.
        feed(&mut clock, [42_000_000]);
        assert!(clock.locked(&c), "a lost sample is not irregular");
        // The publisher pauses for 50 ms: the lock goes, the period stays, and the lock
        // comes back after as many regular intervals as it took the first time.
        feed(&mut clock, [92_000_000]);
        assert!(!clock.locked(&c));
        let period = clock.period_ns().unwrap();
        assert!((period - 2e6).abs() < 1e3, "period {period}");
        feed(&mut clock, (1..=7).map(|i| 92_000_000 + i * 2_000_000));
        assert!(!clock.locked(&c));
        feed(&mut clock, [92_000_000 + 8 * 2_000_000]);
        assert!(clock.locked(&c));
    }

    #[test]
    fn a_late_cycle_and_the_early_one_after_it_do_not_halve_the_period() {
        let c = PacedConfig::default();
        let mut clock = ArrivalClock::default();
        feed(&mut clock, (0..20).map(|i| i * 2_000_000));
        // One cycle 1 ms late, the next on its slot: intervals of 3 and 1 ms.
        feed(&mut clock, [41_000_000]);
        assert!(clock.locked(&c), "one stretched cycle lost the lock");
        feed(&mut clock, [42_000_000]);
        feed(&mut clock, (22..40).map(|i| i * 2_000_000));
        let period = clock.period_ns().unwrap();
        assert!((period - 2e6).abs() < 1e3, "period {period}");
        assert!(clock.locked(&c));
    }

    #[test]
    fn a_stream_that_slows_down_is_learnt_again() {
        let c = PacedConfig::default();
        let mut clock = ArrivalClock::default();
        feed(&mut clock, (0..20).map(|i| i * 2_000_000));
        // From 500 Hz to 250 Hz.
        feed(&mut clock, (1..30).map(|i| 38_000_000 + i * 4_000_000));
        let period = clock.period_ns().unwrap();
        assert!((period - 4e6).abs() < 1e4, "period {period}");
        assert!(clock.locked(&c));
    }

    #[test]
    fn an_irregular_stream_never_locks() {
        let c = PacedConfig::default();
        let mut clock = ArrivalClock::default();
        let mut t = 0u64;
        for i in 0..200u64 {
            // Intervals of 1, 1.5 and 2.25 ms in turn: each off the last one's grid.
            t += [1_000_000, 1_500_000, 2_250_000][i as usize % 3];
            clock.observe(t, &c);
            assert!(!clock.locked(&c), "locked at sample {i}");
        }
    }

    #[test]
    fn the_prediction_skips_arrivals_whose_window_has_passed() {
        let mut clock = ArrivalClock::default();
        feed(&mut clock, (0..20).map(|i| i * 2_000_000));
        let last = 38_000_000;
        // 5.1 ms after the last stamp, with a 50 us window: 40 and 42 ms are gone.
        let next = clock
            .next_arrival_ns(last + 5_100_000, 50_000.0)
            .expect("prediction");
        assert_eq!(next, last + 6_000_000);
    }

    #[test]
    fn a_stamp_from_the_past_starts_again() {
        let c = PacedConfig::default();
        let mut clock = ArrivalClock::default();
        feed(&mut clock, (0..20).map(|i| 100_000_000 + i * 2_000_000));
        assert!(clock.locked(&c));
        clock.observe(1_000, &c);
        assert!(!clock.locked(&c));
        assert_eq!(clock.period_ns(), None);
    }

    #[test]
    fn without_a_lock_the_waiter_waits_on_the_event() {
        let mut w = PacedWaiter::new(PacedConfig::default());
        let event_waits = std::cell::Cell::new(0);
        let got = w.wait(
            Duration::from_millis(1),
            || event_waits.get() > 0,
            |_| event_waits.set(event_waits.get() + 1),
        );
        assert!(got);
        assert_eq!(event_waits.get(), 1);
        assert_eq!(w.stats.event, 1);
        assert_eq!(w.stats.polled, 0);
    }

    /// A waiter in `mode`, locked on a 500 Hz stream whose next sample is due 300 us from
    /// now; and when that is (CLOCK_MONOTONIC ns).
    fn locked_on_a_stream(mode: Mode) -> (PacedWaiter, u64) {
        let mut w = PacedWaiter::new(PacedConfig::default());
        w.mode = mode;
        let first = monotonic_ns() - 20 * 2_000_000 + 300_000;
        for i in 0..20 {
            w.clock.observe(first + i * 2_000_000, &w.config);
        }
        (w, first + 20 * 2_000_000)
    }

    #[test]
    fn a_locked_waiter_finds_a_sample_by_polling_without_the_event() {
        // A stream whose next sample is due 300 us from now.
        let (mut w, due) = locked_on_a_stream(Mode::Paced);
        let got = w.wait(
            Duration::from_millis(100),
            || monotonic_ns() >= due,
            |_| panic!("the event was waited on"),
        );
        assert!(got);
        assert_eq!(w.stats.polled + w.stats.late_wake, 1);
        assert_eq!(w.stats.event, 0);
    }

    #[test]
    fn a_sample_that_misses_its_window_is_still_waited_for() {
        let (mut w, _) = locked_on_a_stream(Mode::Paced);
        let signalled = std::cell::Cell::new(false);
        let got = w.wait(
            Duration::from_millis(100),
            || signalled.get(),
            |_| signalled.set(true),
        );
        assert!(got, "the event's sample was not taken");
        assert_eq!(w.stats.event, 1);
    }

    /// Feeds `n` samples, each found `latency_ns` after its stamp, 2 ms apart from `t0`.
    fn found_after(w: &mut PacedWaiter, t0: u64, n: u64, latency_ns: u64) -> u64 {
        for i in 0..n {
            let stamp = t0 + i * 2_000_000;
            w.found_at = Some(stamp + latency_ns);
            w.observe(stamp);
        }
        t0 + n * 2_000_000
    }

    fn short_epochs() -> PacedConfig {
        PacedConfig {
            event_epoch: 8,
            paced_epoch: 8,
            ..PacedConfig::default()
        }
    }

    #[test]
    fn the_waiter_keeps_paced_only_while_it_beats_the_event() {
        let mut w = PacedWaiter::new(short_epochs());
        assert_eq!(w.mode(), Mode::Event, "starts on the event, to measure it");
        let t = found_after(&mut w, 1_000_000_000, 8, 30_000);
        assert_eq!(w.mode(), Mode::Paced, "tries paced after an event epoch");
        let t = found_after(&mut w, t, 8, 5_000);
        assert_eq!(
            w.mode(),
            Mode::Paced,
            "paced at 5 us beats the event's 30 us"
        );
        let t = found_after(&mut w, t, 8, 100_000);
        assert_eq!(
            w.mode(),
            Mode::Event,
            "paced at 100 us lost to the event's 30 us"
        );
        assert_eq!(w.stats.paced_refused, 1);
        assert_eq!(w.stats.paced_trials, 1);
        // After a refusal the event epoch is twice as long before the next trial.
        let t = found_after(&mut w, t, 8, 30_000);
        assert_eq!(w.mode(), Mode::Event, "tried again after one epoch");
        found_after(&mut w, t, 8, 30_000);
        assert_eq!(w.mode(), Mode::Paced);
        assert_eq!(w.stats.paced_trials, 2);
    }

    #[test]
    fn paced_over_its_polling_budget_goes_back_to_the_event() {
        let mut w = PacedWaiter::new(short_epochs());
        let t = found_after(&mut w, 1_000_000_000, 8, 30_000);
        assert_eq!(w.mode(), Mode::Paced);
        // Faster, but polling all the time since the epoch began.
        w.stats.polling_ns += 10_000_000_000;
        found_after(&mut w, t, 8, 5_000);
        assert_eq!(w.mode(), Mode::Event);
    }

    #[test]
    fn on_the_event_the_waiter_never_polls() {
        let (mut w, _) = locked_on_a_stream(Mode::Event);
        assert!(w.clock.locked(&w.config));
        let waited = std::cell::Cell::new(false);
        assert!(w.wait(
            Duration::from_millis(10),
            || waited.get(),
            |_| waited.set(true)
        ));
        assert_eq!(w.stats.polled + w.stats.late_wake, 0);
        assert_eq!(w.stats.event, 1);
    }
}
