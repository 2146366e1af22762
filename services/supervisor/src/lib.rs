//! The supervisor: starts the stack's processes in order, restarts the ones that die with
//! capped exponential backoff, takes a stalled one (no health for `stall_ms`, or stopped) for
//! dead and replaces it at once, gives up on a crash loop, cleans dead iceoryx2 nodes, and
//! stops everything in reverse order.
//!
//! Children run in their own process group, so a Ctrl-C at the terminal reaches only the
//! supervisor, which then stops them in reverse start order; and each child asks the kernel
//! for SIGTERM should the supervisor die, so no process outlives it.

pub mod config;
pub mod prefix_lock;

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use config::{Policy, RestartPolicy, ServiceConfig, StackConfig};
use tracing::{error, info, warn};

pub use ipc_runtime::NODE_NAME_ENV;
pub use prefix_lock::{PrefixLock, PrefixLockError};

/// Why a supervisor could not be built from its config.
#[derive(Debug, thiserror::Error)]
pub enum SupervisorError {
    #[error("service `{service}`: binary {reason}")]
    Binary { service: String, reason: String },
}

/// Where a service stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServiceState {
    Running,
    /// Exited; restarts at the instant.
    Backoff(Instant),
    /// Exited and its policy says not to restart.
    Exited,
    /// Crash loop: more than `max_restarts` exits within `window_s`.
    GaveUp,
    Stopped,
}

impl ServiceState {
    fn label(&self) -> &'static str {
        match self {
            ServiceState::Running => "running",
            ServiceState::Backoff(_) => "backoff",
            ServiceState::Exited => "exited",
            ServiceState::GaveUp => "GAVE UP",
            ServiceState::Stopped => "stopped",
        }
    }
}

/// One supervised process.
pub struct Service {
    pub config: ServiceConfig,
    pub binary: PathBuf,
    pub policy: RestartPolicy,
    pub state: ServiceState,
    child: Option<Child>,
    started: Option<Instant>,
    pub restarts: u32,
    exits: VecDeque<Instant>,
    consecutive_failures: u32,
    pub last_exit: Option<String>,
    /// The exit code of a service whose exit ends the stack, once it has exited.
    pub ended_stack: Option<i32>,
    /// When the current process last reported health.
    last_health: Option<Instant>,
    /// Since when the current process has been seen stopped (SIGSTOP, a debugger).
    stopped_since: Option<Instant>,
    /// The current process was killed for stalling: restart it without backoff.
    killed_for_stall: bool,
    /// Processes killed for stalling, over the supervisor's life.
    pub stalls: u32,
    /// The process asked for real-time scheduling and did not get it; said once.
    realtime_refused_said: bool,
}

impl Service {
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(|c| c.id())
    }
}

/// What a change of state was, for the log and the status table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    Started {
        name: String,
        pid: u32,
    },
    Exited {
        name: String,
        how: String,
    },
    GaveUp {
        name: String,
        exits: usize,
    },
    StartFailed {
        name: String,
        reason: String,
    },
    /// Taken for dead and SIGKILLed: `why` says what was seen.
    Stalled {
        name: String,
        pid: u32,
        why: String,
    },
}

fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(sig)) => format!("killed by signal {sig}"),
        _ => "unknown exit".into(),
    }
}

/// Computes the backoff before restart number `failures` (1-based).
pub fn backoff(policy: &RestartPolicy, failures: u32) -> Duration {
    let exp = failures.saturating_sub(1).min(30);
    let ms = policy
        .initial_backoff_ms
        .saturating_mul(1u64 << exp)
        .min(policy.max_backoff_ms);
    Duration::from_millis(ms)
}

pub struct Supervisor {
    pub services: Vec<Service>,
    ipc_prefix: String,
    grace: Duration,
}

impl Supervisor {
    /// Builds the supervisor for the enabled services that pass `filter` (by name).
    pub fn new(
        config: &StackConfig,
        ipc_prefix: String,
        filter: impl Fn(&str) -> bool,
    ) -> Result<Self, SupervisorError> {
        let mut services = Vec::new();
        for s in config
            .services
            .iter()
            .filter(|s| s.enabled && filter(&s.name))
        {
            let binary =
                config::resolve_binary(&s.binary).map_err(|reason| SupervisorError::Binary {
                    service: s.name.clone(),
                    reason,
                })?;
            services.push(Service {
                config: s.clone(),
                binary,
                policy: s.restart_policy(&config.restart),
                state: ServiceState::Stopped,
                child: None,
                started: None,
                restarts: 0,
                ended_stack: None,
                last_health: None,
                stopped_since: None,
                killed_for_stall: false,
                realtime_refused_said: false,
                stalls: 0,
                exits: VecDeque::new(),
                consecutive_failures: 0,
                last_exit: None,
            });
        }
        Ok(Self {
            services,
            ipc_prefix,
            grace: Duration::from_millis(config.stack.shutdown_grace_ms),
        })
    }

    fn spawn(&mut self, i: usize) -> Event {
        let s = &mut self.services[i];
        let mut cmd = Command::new(&s.binary);
        if let Some(ms) = s.policy.health_period_ms() {
            cmd.env(ipc_runtime::HEALTH_PERIOD_ENV, ms.to_string());
        }
        cmd.args(&s.config.args)
            .envs(&s.config.env)
            .env(ipc_runtime::IPC_PREFIX_ENV, &self.ipc_prefix)
            .env(NODE_NAME_ENV, &s.config.name)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let nice = s.config.nice;
        let realtime_priority = s.config.realtime_priority;
        // SAFETY: only async-signal-safe calls between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                libc::setpgid(0, 0);
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                if nice != 0 && libc::setpriority(libc::PRIO_PROCESS, 0, nice) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                if realtime_priority > 0 {
                    // A refusal (no CAP_SYS_NICE, no rtprio limit) leaves the process on the
                    // normal scheduler; the supervisor reads back what it got and says so.
                    let _ = ipc_runtime::sched::set_realtime(realtime_priority);
                }
                Ok(())
            });
        }
        match cmd.spawn() {
            Ok(mut child) => {
                let name = s.config.name.clone();
                if realtime_priority > 0 && !s.realtime_refused_said {
                    let got = ipc_runtime::sched::scheduler_of(child.id());
                    if got != Some(ipc_runtime::sched::Scheduler::Fifo(realtime_priority)) {
                        s.realtime_refused_said = true;
                        warn!(
                            service = %name,
                            "asked for SCHED_FIFO priority {realtime_priority} and did not get it (it needs CAP_SYS_NICE or an rtprio limit, `ulimit -r`); running on the normal scheduler"
                        );
                    }
                }
                if let Some(out) = child.stdout.take() {
                    forward_lines(name.clone(), out, false);
                }
                if let Some(err) = child.stderr.take() {
                    forward_lines(name.clone(), err, true);
                }
                let pid = child.id();
                s.child = Some(child);
                s.started = Some(Instant::now());
                s.state = ServiceState::Running;
                s.last_health = None;
                s.stopped_since = None;
                s.killed_for_stall = false;
                Event::Started { name, pid }
            }
            Err(e) => {
                s.state = ServiceState::Exited;
                Event::StartFailed {
                    name: s.config.name.clone(),
                    reason: format!("{}: {e}", s.binary.display()),
                }
            }
        }
    }

    /// Starts every service in order.
    pub fn start_all(&mut self) -> Vec<Event> {
        (0..self.services.len()).map(|i| self.spawn(i)).collect()
    }

    /// Starts the services in order; after one with a `ready_timeout_ms`, `ready(pid,
    /// timeout)` is asked to wait for its first health report before the next starts (it
    /// returns false to stop starting: a signal came). Returns the events and whether every
    /// service was started.
    pub fn start_in_order(
        &mut self,
        mut ready: impl FnMut(u32, Duration) -> bool,
    ) -> (Vec<Event>, bool) {
        let mut events = Vec::new();
        for i in 0..self.services.len() {
            events.push(self.spawn(i));
            let wait = Duration::from_millis(self.services[i].config.ready_timeout_ms);
            if let (false, Some(pid)) = (wait.is_zero(), self.services[i].pid()) {
                if !ready(pid, wait) {
                    return (events, false);
                }
            }
        }
        (events, true)
    }

    /// One supervision cycle: reaps exits, schedules and performs restarts. Returns what changed.
    pub fn poll(&mut self) -> Vec<Event> {
        let now = Instant::now();
        let mut events = self.kill_stalled(now);
        for i in 0..self.services.len() {
            let s = &mut self.services[i];
            match s.state {
                ServiceState::Running => {
                    let Some(child) = s.child.as_mut() else {
                        continue;
                    };
                    let status = match child.try_wait() {
                        Ok(Some(status)) => status,
                        Ok(None) => continue,
                        Err(e) => {
                            warn!(service = %s.config.name, error = %e, "cannot query child");
                            continue;
                        }
                    };
                    s.child = None;
                    let how = match (s.killed_for_stall, s.last_exit.take()) {
                        (true, Some(stall)) => format!("{} ({stall})", describe(status)),
                        _ => describe(status),
                    };
                    s.last_exit = Some(how.clone());
                    events.push(Event::Exited {
                        name: s.config.name.clone(),
                        how,
                    });
                    let ran_for = s.started.map(|t| now - t).unwrap_or_default();
                    let window = Duration::from_secs_f64(s.policy.window_s);
                    if ran_for >= window {
                        s.consecutive_failures = 0;
                    }
                    s.exits.push_back(now);
                    while s.exits.front().is_some_and(|t| now - *t > window) {
                        s.exits.pop_front();
                    }
                    if s.config.ends_stack {
                        s.state = ServiceState::Exited;
                        s.ended_stack = Some(status.code().unwrap_or(1));
                        continue;
                    }
                    let restart = match s.policy.policy {
                        Policy::Always => true,
                        Policy::OnFailure => !status.success(),
                        Policy::Never => false,
                    };
                    if !restart {
                        s.state = ServiceState::Exited;
                    } else if s.exits.len() > s.policy.max_restarts as usize {
                        s.state = ServiceState::GaveUp;
                        events.push(Event::GaveUp {
                            name: s.config.name.clone(),
                            exits: s.exits.len(),
                        });
                    } else if s.killed_for_stall {
                        // Killed by us for stalling: what it drove waits for its successor.
                        s.state = ServiceState::Backoff(now);
                    } else {
                        s.consecutive_failures += 1;
                        s.state =
                            ServiceState::Backoff(now + backoff(&s.policy, s.consecutive_failures));
                    }
                }
                ServiceState::Backoff(at) if now >= at => {
                    s.restarts += 1;
                    events.push(self.spawn(i));
                }
                _ => {}
            }
        }
        events
    }

    /// A health report from `pid` arrived at `at` (the supervisor reads `system/health`).
    pub fn on_health(&mut self, pid: u32, at: Instant) {
        if let Some(s) = self
            .services
            .iter_mut()
            .find(|s| s.state == ServiceState::Running && s.pid() == Some(pid))
        {
            s.last_health = Some(at);
        }
    }

    /// SIGKILLs every running service that has been silent or stopped for its `stall_ms`; the
    /// next [`Supervisor::poll`] reaps it and restarts it without backoff.
    fn kill_stalled(&mut self, now: Instant) -> Vec<Event> {
        let mut events = Vec::new();
        for s in &mut self.services {
            let (ServiceState::Running, Some(pid), false) = (s.state, s.pid(), s.killed_for_stall)
            else {
                continue;
            };
            if s.policy.stall_ms == 0 {
                continue;
            }
            let window = Duration::from_millis(s.policy.stall_ms);
            if ipc_runtime::procfs::stat(pid).is_some_and(|s| s.is_stopped()) {
                s.stopped_since.get_or_insert(now);
            } else {
                s.stopped_since = None;
            }
            let why = if let Some(since) = s.stopped_since.filter(|t| now - *t >= window) {
                format!("stopped for {} ms", (now - since).as_millis())
            } else if let Some(last) = s.last_health.filter(|t| now - *t >= window) {
                format!("no health for {} ms", (now - last).as_millis())
            } else {
                continue;
            };
            // SAFETY: signalling our own child, which we have not reaped yet. SIGKILL also
            // ends a stopped process.
            unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
            s.killed_for_stall = true;
            s.stalls += 1;
            s.last_exit = Some(format!("stalled: {why}"));
            events.push(Event::Stalled {
                name: s.config.name.clone(),
                pid,
                why,
            });
        }
        events
    }

    /// The service whose exit ended the stack, and its exit code.
    pub fn ended_by(&self) -> Option<(&str, i32)> {
        self.services
            .iter()
            .find_map(|s| s.ended_stack.map(|c| (s.config.name.as_str(), c)))
    }

    /// Stops every running service in reverse start order: SIGTERM, then SIGKILL after the
    /// grace period.
    pub fn stop_all(&mut self) {
        for s in self.services.iter_mut().rev() {
            let Some(mut child) = s.child.take() else {
                s.state = ServiceState::Stopped;
                continue;
            };
            let pid = child.id() as libc::pid_t;
            // SAFETY: signalling our own child, which we have not reaped yet.
            unsafe { libc::kill(pid, libc::SIGTERM) };
            let deadline = Instant::now() + self.grace;
            let status = loop {
                match child.try_wait() {
                    Ok(Some(st)) => break Some(st),
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(10))
                    }
                    _ => break None,
                }
            };
            match status {
                Some(st) => info!(service = %s.config.name, "stopped ({})", describe(st)),
                None => {
                    warn!(service = %s.config.name, "did not stop within {:?}: SIGKILL", self.grace);
                    let _ = child.kill();
                    let _ = child.wait();
                }
            }
            s.state = ServiceState::Stopped;
        }
    }

    /// A fixed-width table of every service, for the log.
    pub fn status_table(&self) -> String {
        let now = Instant::now();
        let mut out = format!(
            "{:<20} {:<9} {:>8} {:>8} {:>9}  last exit\n",
            "service", "state", "pid", "restarts", "uptime_s"
        );
        for s in &self.services {
            let uptime = match (s.state, s.started) {
                (ServiceState::Running, Some(t)) => format!("{:.1}", (now - t).as_secs_f64()),
                _ => "-".into(),
            };
            let pid = s.pid().map(|p| p.to_string()).unwrap_or_else(|| "-".into());
            out.push_str(&format!(
                "{:<20} {:<9} {:>8} {:>8} {:>9}  {}\n",
                s.config.name,
                s.state.label(),
                pid,
                s.restarts,
                uptime,
                s.last_exit.as_deref().unwrap_or("-")
            ));
        }
        out
    }

    /// Services that crash-looped.
    pub fn given_up(&self) -> Vec<&str> {
        self.services
            .iter()
            .filter(|s| s.state == ServiceState::GaveUp)
            .map(|s| s.config.name.as_str())
            .collect()
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        // Never leave children behind, even on an error path.
        if self.services.iter().any(|s| s.child.is_some()) {
            self.stop_all();
        }
    }
}

/// Forwards a child's output line by line, prefixed with its name, so the stack's logs
/// read as one stream.
fn forward_lines(name: String, pipe: impl std::io::Read + Send + 'static, to_stderr: bool) {
    std::thread::spawn(move || {
        for line in BufReader::new(pipe).lines() {
            let Ok(line) = line else { break };
            if to_stderr {
                let _ = writeln!(std::io::stderr().lock(), "{name:>14} | {line}");
            } else {
                let _ = writeln!(std::io::stdout().lock(), "{name:>14} | {line}");
            }
        }
    });
}

/// Logs an event at the level it deserves.
pub fn log_event(e: &Event) {
    match e {
        Event::Started { name, pid } => info!(service = %name, pid, "started"),
        Event::Exited { name, how } => warn!(service = %name, "exited: {how}"),
        Event::GaveUp { name, exits } => {
            error!(service = %name, "CRASH LOOP: exited {exits} times within its window; not restarting it again")
        }
        Event::StartFailed { name, reason } => error!(service = %name, "cannot start: {reason}"),
        Event::Stalled { name, pid, why } => {
            error!(service = %name, pid, "STALLED ({why}): killed, restarting it now")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_and_caps() {
        let p = RestartPolicy {
            initial_backoff_ms: 100,
            max_backoff_ms: 1000,
            ..Default::default()
        };
        let ms: Vec<u128> = (1..=6).map(|n| backoff(&p, n).as_millis()).collect();
        assert_eq!(ms, vec![100, 200, 400, 800, 1000, 1000]);
        assert_eq!(backoff(&p, 200).as_millis(), 1000);
    }
}
