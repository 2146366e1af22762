//! `ipc-bench`: one-way latency of a LowState from one process to another, for the
//! transports the stack could use, in one run on the same machine.
//!
//! The parent process sends; a child (this binary, re-executed) receives. Each message
//! carries the sender's CLOCK_MONOTONIC just before the send, which the receiver subtracts
//! from its own (the clock is shared by all processes of a machine), so each sample is a
//! true one-way latency. Messages go out at a fixed rate (`--interval-us`, 2 ms: the control
//! loop's 500 Hz) on absolute deadlines, as the simulation's loop sends its states, so that
//! each measures the wake-up path rather than a queue, and the receiver's CPU share is the
//! one it would have on the control path.
//!
//! `--control-loop` measures the stack's own control path instead: `control_loop.rs`.

use std::io::{BufRead, BufReader, Write};
use std::net::UdpSocket;
use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Parser;
use ipc_runtime::{ipc_config, monotonic_ns, Ipc, RateLoop};
use ipc_types::{topics, Layout, LowState, WakeUp};

mod control_loop;

/// Measures one-way LowState latency between two processes: iceoryx2 with the event
/// wake-up, with the paced wake-up (timer, then polling: what the stack's control topics
/// use), with a busy-polling receiver, UDP loopback and a unix datagram socket; prints
/// median, p99 and max for each, the receiver's CPU share, and the UDP/stack ratio.
/// With --control-loop: the stack's control path through the real `sim` and `locomotion`.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Messages per transport (the first 10% are warm-up and not counted).
    #[arg(long, default_value_t = 5_000)]
    messages: usize,
    /// Period of the sender, in microseconds (2000: the control loop's 500 Hz).
    #[arg(long, default_value_t = 2000)]
    interval_us: u64,
    /// Transports to run (default: all).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "iceoryx2-event,iceoryx2-paced,iceoryx2-busy,udp,uds"
    )]
    transports: Vec<String>,
    /// Repeat the whole set this many times (each run prints its own ratio line).
    #[arg(long, default_value_t = 1)]
    runs: usize,
    /// SCHED_FIFO priority of the sender and of every receiver but the busy poller (a
    /// real-time process that never sleeps is throttled by the kernel and starves its core),
    /// as the stack's config gives its control path (`realtime_priority`, config/sim.toml);
    /// 0: the normal scheduler. Without CAP_SYS_NICE or an rtprio limit the bench says so and
    /// runs on the normal scheduler.
    #[arg(long, default_value_t = 80)]
    realtime_priority: u8,
    /// Measure the control path through the real binaries instead (control_loop.rs): the
    /// time from a LowState's publish by `sim` to the arrival of the LowCmd `locomotion`
    /// computed from it, per controller, with the rest of the stack running and without.
    #[arg(long)]
    control_loop: bool,
    #[command(flatten)]
    control: control_loop::ControlLoopArgs,
    /// Internal: run as the receiving process for this transport.
    #[arg(long, hide = true)]
    receiver: Option<String>,
    #[arg(long, hide = true, default_value = "")]
    prefix: String,
    #[arg(long, hide = true, default_value_t = 0)]
    port: u16,
}

const TRANSPORTS: [&str; 5] = [
    "iceoryx2-event",
    "iceoryx2-paced",
    "iceoryx2-busy",
    "udp",
    "uds",
];

/// The transport of the stack's control path: `Ipc::control_subscriber`, the paced wake-up
/// (which locomotion's robot/low_state subscriber uses).
fn stack_transport() -> &'static str {
    "iceoryx2-paced"
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match (&cli.receiver, cli.control_loop) {
        (Some(t), _) => receive(&cli, t),
        (None, true) => control_loop::run(&cli.control, cli.realtime_priority),
        (None, false) => bench(&cli),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ipc-bench: {e:#}");
            ExitCode::FAILURE
        }
    }
}

#[derive(Debug, Clone)]
struct Stats {
    received: usize,
    median_us: f64,
    p99_us: f64,
    max_us: f64,
    /// The receiving process's CPU time over the measured messages, % of one core.
    cpu_pct: f64,
    /// The paced wake-up's counts, where it ran.
    wake: Option<String>,
}

/// The p-th percentile of sorted nanoseconds, in microseconds.
pub(crate) fn percentile(sorted: &[u64], p: f64) -> f64 {
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1] as f64 / 1e3
}

/// This process's user and system CPU time, in seconds.
pub(crate) fn own_cpu_s() -> f64 {
    // SAFETY: getrusage writes the struct it is given and nothing else.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

fn bench(cli: &Cli) -> Result<()> {
    for t in &cli.transports {
        if !TRANSPORTS.contains(&t.as_str()) {
            bail!("unknown transport `{t}` (known: {})", TRANSPORTS.join(", "));
        }
    }
    if cli.messages < 20 {
        bail!("--messages must be at least 20");
    }
    if cli.interval_us == 0 {
        bail!("--interval-us must be at least 1");
    }
    let stack = stack_transport();
    let scheduler = realtime(cli.realtime_priority);
    println!(
        "ipc-bench: {} LowState messages ({} bytes) per transport at {:.0} Hz, sender and receiver in separate processes on the {scheduler} (the busy poller on the normal one); the stack's path: {stack}",
        cli.messages,
        LowState::SCHEMA.size,
        1e6 / cli.interval_us as f64
    );
    for run in 1..=cli.runs.max(1) {
        if cli.runs > 1 {
            println!("run {run} of {}", cli.runs);
        }
        let mut results = Vec::new();
        for t in &cli.transports {
            let s = run_transport(cli, t).with_context(|| format!("transport {t}"))?;
            println!(
                "{t:<16} received {:>6}  one-way latency_us median {:>8.2}  p99 {:>8.2}  max {:>9.2}  receiver_cpu_pct {:>6.2}",
                s.received, s.median_us, s.p99_us, s.max_us, s.cpu_pct
            );
            if let Some(w) = &s.wake {
                println!("{:<16} wake-ups {w}", "");
            }
            results.push((t.clone(), s));
        }
        let find = |name: &str| {
            results
                .iter()
                .find(|(t, _)| t == name)
                .map(|(_, s)| s.clone())
        };
        if let (Some(udp), Some(ev)) = (find("udp"), find("iceoryx2-event")) {
            println!(
                "ratio udp/iceoryx2-event median={:.2} p99={:.2}",
                udp.median_us / ev.median_us,
                udp.p99_us / ev.p99_us
            );
        }
        if let (Some(udp), Some(st)) = (find("udp"), find(stack)) {
            println!(
                "ratio udp/stack median={:.2} p99={:.2} stack_cpu_pct={:.2}",
                udp.median_us / st.median_us,
                udp.p99_us / st.p99_us,
                st.cpu_pct
            );
        }
    }
    Ok(())
}

fn run_transport(cli: &Cli, transport: &str) -> Result<Stats> {
    let prefix = format!("se_bench_{}_", std::process::id());
    let port = {
        // Let the kernel pick a free port for the receiver.
        let probe = UdpSocket::bind("127.0.0.1:0")?;
        probe.local_addr()?.port()
    };
    let socket_path = uds_path(&prefix);
    let mut child = Command::new(std::env::current_exe()?)
        .args([
            "--receiver",
            transport,
            "--prefix",
            &prefix,
            "--port",
            &port.to_string(),
        ])
        .args(["--messages", &cli.messages.to_string()])
        .args(["--realtime-priority", &cli.realtime_priority.to_string()])
        .stdout(Stdio::piped())
        .stdin(Stdio::null())
        .spawn()
        .context("cannot start the receiving process")?;
    let mut lines = BufReader::new(child.stdout.take().context("child stdout")?).lines();
    let ready = lines
        .next()
        .context("receiver exited before it was ready")??;
    if ready != "ready" {
        bail!("receiver said `{ready}`");
    }
    let config = ipc_config(Some(&prefix))?;
    {
        let ipc = Ipc::with_config("bench-sender", &config)?;
        let mut publisher = ipc.publisher(&topics::LOW_STATE)?;
        let udp = UdpSocket::bind("127.0.0.1:0")?;
        let uds = UnixDatagram::unbound()?;
        // Give the receiver's subscription time to connect before the first send.
        std::thread::sleep(Duration::from_millis(200));
        let mut msg = LowState::default();
        let mut send = |msg: &mut LowState, i: usize| -> Result<()> {
            match transport {
                "udp" | "uds" => {
                    msg.header.seq = i as u64;
                    msg.header.stamp_ns = monotonic_ns();
                    if transport == "udp" {
                        udp.send_to(msg.as_bytes(), ("127.0.0.1", port))?;
                    } else {
                        uds.send_to(msg.as_bytes(), &socket_path)?;
                    }
                }
                _ => publisher.send(*msg)?, // stamps the header just before the copy
            }
            Ok(())
        };
        // The simulation's loop: fixed slots on absolute deadlines (and its timer slack).
        let mut rate = RateLoop::new(1e6 / cli.interval_us as f64);
        for i in 0..cli.messages {
            rate.tick_with(|d| {
                std::thread::sleep(d);
                true
            });
            msg.tick_us = i as u32;
            send(&mut msg, i)?;
        }
        // One last message tells a receiver that lost some to stop.
        let end = Instant::now();
        while end.elapsed() < Duration::from_millis(300) {
            msg.tick_us = u32::MAX;
            // A receiver that already stopped refuses it (unix sockets say so): fine.
            let _ = send(&mut msg, cli.messages);
            std::thread::sleep(Duration::from_millis(20));
            if child.try_wait()?.is_some() {
                break;
            }
        }
    }
    let report = lines.next().context("receiver exited without a report")??;
    child.wait()?;
    let _ = ipc_runtime::clean_domain(&config);
    let _ = std::fs::remove_file(&socket_path);
    let v: serde_json::Value = serde_json::from_str(&report).context("receiver report")?;
    let get = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    Ok(Stats {
        received: get("received") as usize,
        median_us: get("median_us"),
        p99_us: get("p99_us"),
        max_us: get("max_us"),
        cpu_pct: get("cpu_pct"),
        wake: v
            .get("wake")
            .filter(|w| !w.is_null())
            .map(|w| w.to_string()),
    })
}

/// Puts the calling thread on SCHED_FIFO at `priority` (0: leaves it as it is) and says what
/// it runs on.
pub(crate) fn realtime(priority: u8) -> String {
    if priority == 0 {
        return "normal scheduler".into();
    }
    match ipc_runtime::sched::set_realtime(priority) {
        Ok(()) => format!("SCHED_FIFO {priority}"),
        Err(e) => format!("normal scheduler (SCHED_FIFO {priority} refused: {e})"),
    }
}

/// Where the unix datagram receiver of a run binds.
fn uds_path(prefix: &str) -> PathBuf {
    std::env::temp_dir().join(format!("{prefix}uds.sock"))
}

/// The receiving process: measures, then prints one JSON line.
fn receive(cli: &Cli, transport: &str) -> Result<()> {
    if let Some(cpu) = std::env::var("IPC_BENCH_RECEIVER_CPU")
        .ok()
        .and_then(|c| c.parse::<usize>().ok())
    {
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
        }
    }
    if transport != "iceoryx2-busy" {
        // The parent said what it got; a refusal here is the same refusal.
        let _ = realtime(cli.realtime_priority);
    }
    let warmup = (cli.messages / 10) as u32;
    let mut latencies: Vec<u64> = Vec::with_capacity(cli.messages);
    // CPU time and clock at the first counted message and at the last.
    let mut window: Option<(f64, Instant)> = None;
    let mut record = |m: &LowState, now: u64| -> bool {
        if m.tick_us == u32::MAX {
            return false;
        }
        if m.tick_us >= warmup {
            latencies.push(now.saturating_sub(m.header.stamp_ns));
            window.get_or_insert_with(|| (own_cpu_s(), Instant::now()));
        }
        m.tick_us as usize + 1 < cli.messages
    };
    let mut out = std::io::stdout().lock();
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut wake = None;
    match transport {
        "udp" | "uds" => {
            // Both block in recv: one loop over whichever socket.
            let recv: Box<dyn Fn(&mut [u8]) -> std::io::Result<usize>> = if transport == "udp" {
                let sock = UdpSocket::bind(("127.0.0.1", cli.port))?;
                sock.set_read_timeout(Some(Duration::from_secs(5)))?;
                Box::new(move |buf| sock.recv(buf))
            } else {
                let path = uds_path(&cli.prefix);
                let _ = std::fs::remove_file(&path);
                let sock = UnixDatagram::bind(&path)?;
                sock.set_read_timeout(Some(Duration::from_secs(5)))?;
                Box::new(move |buf| sock.recv(buf))
            };
            writeln!(out, "ready")?;
            out.flush()?;
            let mut buf = [0u8; 1024];
            loop {
                let n = recv(&mut buf)?;
                let now = monotonic_ns();
                let m = LowState::from_bytes(&buf[..n])?;
                if !record(&m, now) || Instant::now() > deadline {
                    break;
                }
            }
        }
        "iceoryx2-event" | "iceoryx2-paced" | "iceoryx2-busy" => {
            let busy = transport == "iceoryx2-busy";
            let config = ipc_config(Some(&cli.prefix))?;
            let ipc = Ipc::with_config("bench-receiver", &config)?;
            let mut sub = ipc.subscriber_with_buffer(&topics::LOW_STATE, 64)?;
            let debug = std::env::var_os("IPC_BENCH_DEBUG").is_some();
            let mut by_path: [Vec<u64>; 4] = Default::default();
            sub.set_wake(if transport == "iceoryx2-paced" {
                WakeUp::Paced
            } else {
                WakeUp::Event
            });
            writeln!(out, "ready")?;
            out.flush()?;
            'outer: while Instant::now() < deadline {
                let before = sub.wake_stats();
                if !busy {
                    sub.wait(Duration::from_millis(100))?;
                }
                let path = match (before, sub.wake_stats()) {
                    (Some(a), Some(b)) if b.polled > a.polled => 0,
                    (Some(a), Some(b)) if b.late_wake > a.late_wake => 1,
                    (Some(a), Some(b)) if b.event > a.event => 2,
                    _ => 3,
                };
                while let Some(m) = sub.try_recv()? {
                    let now = monotonic_ns();
                    if debug {
                        by_path[path].push(now.saturating_sub(m.header.stamp_ns));
                        if path == 2 {
                            eprintln!(
                                "event: stamp-due_us={:.1} {:?}",
                                (m.header.stamp_ns as f64 - sub.wake_due_ns() as f64) / 1e3,
                                sub.wake_state()
                            );
                        }
                    }
                    if !record(&m, now) {
                        break 'outer;
                    }
                    if debug && m.tick_us % 250 == 0 {
                        eprintln!("{} {:?}", m.tick_us, sub.wake_state());
                    }
                }
            }
            if debug {
                for (name, v) in ["polled", "late_wake", "event", "none"]
                    .iter()
                    .zip(by_path.iter_mut())
                {
                    v.sort_unstable();
                    if !v.is_empty() {
                        eprintln!(
                            "{name}: n={} median_us={:.1} p99_us={:.1}",
                            v.len(),
                            percentile(v, 50.0),
                            percentile(v, 99.0)
                        );
                    }
                }
            }
            wake = sub.wake_stats().map(|w| {
                serde_json::json!({"polled": w.polled, "late_wake": w.late_wake, "event": w.event,
                    "empty": w.empty, "scored": w.scored, "paced_trials": w.paced_trials, "paced_refused": w.paced_refused,
                    "polling_ms": w.polling_ns as f64 / 1e6})
            });
        }
        other => bail!("unknown transport {other}"),
    }
    let cpu_pct = window
        .map(|(cpu0, t0)| 100.0 * (own_cpu_s() - cpu0) / t0.elapsed().as_secs_f64().max(1e-9))
        .unwrap_or(f64::NAN);
    latencies.sort_unstable();
    if latencies.is_empty() {
        bail!("no message arrived");
    }
    let report = serde_json::json!({
        "cpu_pct": cpu_pct,
        "wake": wake,
        "received": latencies.len(),
        "median_us": percentile(&latencies, 50.0),
        "p99_us": percentile(&latencies, 99.0),
        "max_us": *latencies.last().unwrap() as f64 / 1e3,
    });
    writeln!(out, "{report}")?;
    Ok(())
}
