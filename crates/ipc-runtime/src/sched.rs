//! Real-time scheduling for the control path's processes.
//!
//! On a small computer the control loop shares its cores with the planner's, the particle
//! filter's and the recorder's bursts; `nice` makes those yield at the end of a scheduler
//! slice, SCHED_FIFO makes them yield at once. The supervisor applies a service's
//! `realtime_priority` between fork and exec ([`set_realtime`] is a bare syscall, safe
//! there); benchmarks apply the same to their own processes.

use std::io;

/// The scheduler a process runs on, as the kernel reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheduler {
    /// SCHED_OTHER (or BATCH, IDLE): the normal, time-shared scheduler.
    Normal,
    /// SCHED_FIFO at this priority.
    Fifo(u8),
    /// SCHED_RR at this priority.
    RoundRobin(u8),
}

/// Puts the calling thread (and the threads it starts after) on SCHED_FIFO at `priority` (1
/// to 99), a forked child back on the normal scheduler (SCHED_RESET_ON_FORK). Call it first
/// thing in a process, or between fork and exec, for the whole process. Fails with EPERM without
/// CAP_SYS_NICE or an `rtprio` limit at least `priority`. Async-signal-safe.
pub fn set_realtime(priority: u8) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: a syscall on the calling process with a parameter it only reads.
    let rc = unsafe {
        libc::sched_setscheduler(0, libc::SCHED_FIFO | libc::SCHED_RESET_ON_FORK, &param)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// The scheduler of process `pid` (0: the caller); None when it cannot be read (gone).
pub fn scheduler_of(pid: u32) -> Option<Scheduler> {
    let pid = libc::pid_t::try_from(pid).ok()?;
    // SAFETY: syscalls on a pid; `param` is written by the kernel.
    let (policy, priority) = unsafe {
        let policy = libc::sched_getscheduler(pid);
        let mut param = libc::sched_param { sched_priority: 0 };
        if policy < 0 || libc::sched_getparam(pid, &mut param) != 0 {
            return None;
        }
        (policy & !libc::SCHED_RESET_ON_FORK, param.sched_priority)
    };
    let priority = u8::try_from(priority).unwrap_or(0);
    Some(match policy {
        libc::SCHED_FIFO => Scheduler::Fifo(priority),
        libc::SCHED_RR => Scheduler::RoundRobin(priority),
        _ => Scheduler::Normal,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A thread of our own asks, so that the test process's other threads stay as they are.
    #[test]
    fn set_realtime_is_what_the_kernel_reports_or_a_refusal() {
        std::thread::spawn(|| {
            // SAFETY: gettid has no preconditions.
            let tid = unsafe { libc::gettid() } as u32;
            assert_eq!(scheduler_of(tid), Some(Scheduler::Normal));
            match set_realtime(7) {
                Ok(()) => assert_eq!(scheduler_of(tid), Some(Scheduler::Fifo(7))),
                Err(e) => {
                    assert_eq!(e.raw_os_error(), Some(libc::EPERM), "{e}");
                    assert_eq!(scheduler_of(tid), Some(Scheduler::Normal));
                }
            }
        })
        .join()
        .expect("the thread");
    }
}
