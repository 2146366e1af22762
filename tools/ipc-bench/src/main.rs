//! `ipc-bench`: one-way latency of a LowState from one process to another, for the
//! transports the stack could use, in one run on the same machine.
//!
//! The parent process sends; a child (this binary, re-executed) receives. Each message
//! carries the sender's CLOCK_MONOTONIC just before the send, which the receiver subtracts
//! from its own (the clock is shared by all processes of a machine), so each sample is a
//! true one-way latency. Messages are spaced (`--interval-us`) so that each measures the
//! wake-up path rather than a queue.

use std::io::{BufRead, BufReader, Write};
use std::net::UdpSocket;
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Parser;
use ipc_runtime::{ipc_config, monotonic_ns, Ipc};
use ipc_types::{topics, Layout, LowState};

/// Measures one-way LowState latency between two processes over iceoryx2 with event
/// wake-up (what the stack uses), iceoryx2 with a busy-polling receiver, and UDP loopback,
/// and prints median and p99 for each and the UDP/iceoryx2 ratio.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Messages per transport (the first 10% are warm-up and not counted).
    #[arg(long, default_value_t = 10_000)]
    messages: usize,
    /// Pause between messages, in microseconds.
    #[arg(long, default_value_t = 200)]
    interval_us: u64,
    /// Transports to run (default: all).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "iceoryx2-event,iceoryx2-busy,udp"
    )]
    transports: Vec<String>,
    /// Internal: run as the receiving process for this transport.
    #[arg(long, hide = true)]
    receiver: Option<String>,
    #[arg(long, hide = true, default_value = "")]
    prefix: String,
    #[arg(long, hide = true, default_value_t = 0)]
    port: u16,
}

const TRANSPORTS: [&str; 3] = ["iceoryx2-event", "iceoryx2-busy", "udp"];

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.receiver {
        Some(t) => receive(&cli, t),
        None => bench(&cli),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ipc-bench: {e:#}");
            ExitCode::FAILURE
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Stats {
    received: usize,
    median_us: f64,
    p99_us: f64,
    max_us: f64,
}

fn percentile(sorted: &[u64], p: f64) -> f64 {
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1] as f64 / 1e3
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
    println!(
        "ipc-bench: {} LowState messages ({} bytes) per transport, {} us apart, sender and receiver in separate processes",
        cli.messages,
        LowState::SCHEMA.size,
        cli.interval_us
    );
    let mut results = Vec::new();
    for t in &cli.transports {
        let s = run_transport(cli, t).with_context(|| format!("transport {t}"))?;
        println!(
            "{t:<16} received {:>6}  one-way latency_us median {:>8.2}  p99 {:>8.2}  max {:>9.2}",
            s.received, s.median_us, s.p99_us, s.max_us
        );
        results.push((t.clone(), s));
    }
    let find = |name: &str| results.iter().find(|(t, _)| t == name).map(|(_, s)| *s);
    if let (Some(udp), Some(ev)) = (find("udp"), find("iceoryx2-event")) {
        println!(
            "ratio udp/iceoryx2-event median={:.2} p99={:.2}",
            udp.median_us / ev.median_us,
            udp.p99_us / ev.p99_us
        );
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
    let interval = Duration::from_micros(cli.interval_us);
    {
        let ipc = Ipc::with_config("bench-sender", &config)?;
        let mut publisher = ipc.publisher(&topics::LOW_STATE)?;
        let udp = UdpSocket::bind("127.0.0.1:0")?;
        // Give the receiver's subscription time to connect before the first send.
        std::thread::sleep(Duration::from_millis(200));
        let mut msg = LowState::default();
        for i in 0..cli.messages {
            msg.tick_us = i as u32;
            if transport == "udp" {
                msg.header.seq = i as u64;
                msg.header.stamp_ns = monotonic_ns();
                udp.send_to(msg.as_bytes(), ("127.0.0.1", port))?;
            } else {
                publisher.send(msg)?; // stamps the header just before the copy
            }
            std::thread::sleep(interval);
        }
        // One last message tells a receiver that lost some to stop.
        let end = Instant::now();
        while end.elapsed() < Duration::from_millis(300) {
            msg.tick_us = u32::MAX;
            if transport == "udp" {
                udp.send_to(msg.as_bytes(), ("127.0.0.1", port))?;
            } else {
                publisher.send(msg)?;
            }
            std::thread::sleep(Duration::from_millis(20));
            if child.try_wait()?.is_some() {
                break;
            }
        }
    }
    let report = lines.next().context("receiver exited without a report")??;
    child.wait()?;
    let _ = ipc_runtime::clean_domain(&config);
    let v: serde_json::Value = serde_json::from_str(&report).context("receiver report")?;
    let get = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    Ok(Stats {
        received: get("received") as usize,
        median_us: get("median_us"),
        p99_us: get("p99_us"),
        max_us: get("max_us"),
    })
}

/// The receiving process: measures, then prints one JSON line.
fn receive(cli: &Cli, transport: &str) -> Result<()> {
    let warmup = (cli.messages / 10) as u32;
    let mut latencies: Vec<u64> = Vec::with_capacity(cli.messages);
    let mut record = |m: &LowState, now: u64| -> bool {
        if m.tick_us == u32::MAX {
            return false;
        }
        if m.tick_us >= warmup {
            latencies.push(now.saturating_sub(m.header.stamp_ns));
        }
        m.tick_us as usize + 1 < cli.messages
    };
    let mut out = std::io::stdout().lock();
    let deadline = Instant::now() + Duration::from_secs(60);
    match transport {
        "udp" => {
            let sock = UdpSocket::bind(("127.0.0.1", cli.port))?;
            sock.set_read_timeout(Some(Duration::from_secs(5)))?;
            writeln!(out, "ready")?;
            out.flush()?;
            let mut buf = [0u8; 1024];
            loop {
                let n = sock.recv(&mut buf)?;
                let now = monotonic_ns();
                let m = LowState::from_bytes(&buf[..n])?;
                if !record(&m, now) || Instant::now() > deadline {
                    break;
                }
            }
        }
        "iceoryx2-event" | "iceoryx2-busy" => {
            let busy = transport == "iceoryx2-busy";
            let config = ipc_config(Some(&cli.prefix))?;
            let ipc = Ipc::with_config("bench-receiver", &config)?;
            let mut sub = ipc.subscriber_with_buffer(&topics::LOW_STATE, 64)?;
            writeln!(out, "ready")?;
            out.flush()?;
            'outer: while Instant::now() < deadline {
                if !busy {
                    sub.wait(Duration::from_millis(100))?;
                }
                while let Some(m) = sub.try_recv()? {
                    let now = monotonic_ns();
                    if !record(&m, now) {
                        break 'outer;
                    }
                }
            }
        }
        other => bail!("unknown transport {other}"),
    }
    latencies.sort_unstable();
    if latencies.is_empty() {
        bail!("no message arrived");
    }
    let report = serde_json::json!({
        "received": latencies.len(),
        "median_us": percentile(&latencies, 50.0),
        "p99_us": percentile(&latencies, 99.0),
        "max_us": *latencies.last().unwrap() as f64 / 1e3,
    });
    writeln!(out, "{report}")?;
    Ok(())
}
