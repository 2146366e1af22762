//! The stack's clocks: CLOCK_MONOTONIC in nanoseconds, comparable across processes on a
//! machine, for everything timed; CLOCK_REALTIME for what people read.

fn clock_ns(clock: libc::clockid_t) -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid pointer to a timespec; both clocks always exist on Linux.
    unsafe { libc::clock_gettime(clock, &mut ts) };
    ts.tv_sec as i64 * 1_000_000_000 + ts.tv_nsec as i64
}

/// Nanoseconds of CLOCK_MONOTONIC, the clock of every message header's `stamp_ns`.
pub fn monotonic_ns() -> u64 {
    clock_ns(libc::CLOCK_MONOTONIC) as u64
}

/// Nanoseconds since the Unix epoch (CLOCK_REALTIME): a header's `wall_time_ns`, MCAP log
/// times. It may jump (NTP, a person setting the clock): never time anything with it.
pub fn wall_time_ns() -> i64 {
    clock_ns(libc::CLOCK_REALTIME)
}
