//! `tail`: what flows on the stack's topics, like `ros2 topic list/echo/hz`.

use std::io::Write;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use clap::Parser;
use ipc_runtime::discovery::{discover, sample_rates, with_topic, TopicVisitor};
use ipc_runtime::{logging, Ipc};
use ipc_types::{Message, Topic};
use tail::{percentile, render_text};

/// Shows the topics of a running stack and what flows on them.
///
///   tail --list                    topics, types, publishers, subscribers, rates
///   tail robot/low_state           each message, field by field, with units
///   tail robot/low_state --json    one JSON object per message (for jq)
///   tail robot/low_state --hz      rate, sequence gaps and latency, once a second
///
/// The stack instance is chosen by SEEING_EYE_IPC_PREFIX, as for every process.
#[derive(Debug, Parser)]
#[command(version, about, verbatim_doc_comment)]
struct Cli {
    /// The topic, e.g. robot/low_state.
    #[arg(required_unless_present = "list")]
    topic: Option<String>,
    /// List every topic with its type, publishers, subscribers and rate.
    #[arg(long, conflicts_with_all = ["json", "hz"])]
    list: bool,
    /// Print each message as one line of JSON.
    #[arg(long)]
    json: bool,
    /// Print the rate, gaps (from header sequence numbers) and latency (from header stamps).
    #[arg(long, conflicts_with = "json")]
    hz: bool,
    /// Stop after N messages (with --hz: N reports).
    #[arg(long, short = 'n')]
    count: Option<u64>,
    /// Seconds over which --list samples rates and --hz reports.
    #[arg(long, default_value_t = 1.0)]
    window_s: f64,
    /// Give up with exit code 1 when nothing arrived for this many seconds.
    #[arg(long)]
    timeout_s: Option<f64>,
}

fn main() -> ExitCode {
    logging::init(None);
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("tail: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    if !(cli.window_s > 0.0 && cli.window_s.is_finite()) {
        bail!("--window-s must be a positive number of seconds");
    }
    let ipc = Ipc::new(&ipc_runtime::node_name(&format!(
        "tail-{}",
        std::process::id()
    )))?;
    if cli.list {
        let mut topics = discover(&ipc)?;
        sample_rates(&ipc, &mut topics, Duration::from_secs_f64(cli.window_s))?;
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "{:<26} {:<34} {:>5} {:>5} {:>9}",
            "topic", "type", "pubs", "subs", "rate_hz"
        )?;
        for t in &topics {
            // Our own tail subscriber is not part of what the stack has.
            let subs = t.subscribers.saturating_sub(1);
            let rate = t
                .rate_hz
                .map(|r| format!("{r:.1}"))
                .unwrap_or_else(|| "?".into());
            writeln!(
                out,
                "{:<26} {:<34} {:>5} {:>5} {:>9}",
                t.name, t.type_name, t.publishers, subs, rate
            )?;
        }
        return Ok(ExitCode::SUCCESS);
    }
    let topic = cli
        .topic
        .clone()
        .expect("clap requires a topic without --list");
    with_topic(
        &ipc,
        &topic,
        Echo {
            ipc: &ipc,
            cli: &cli,
        },
    )?
}

struct Echo<'a> {
    ipc: &'a Ipc,
    cli: &'a Cli,
}

impl TopicVisitor for Echo<'_> {
    type Output = Result<ExitCode>;

    fn visit<M: Message>(self, topic: Topic<M>) -> Self::Output {
        let Echo { ipc, cli } = self;
        let mut sub = ipc.subscriber_with_buffer(&topic, usize::MAX)?;
        let window = Duration::from_secs_f64(cli.window_s);
        let timeout = cli.timeout_s.map(Duration::from_secs_f64);
        let mut last_message = Instant::now();
        let mut printed = 0u64;
        let mut window_start = Instant::now();
        let mut latencies_us: Vec<f64> = Vec::new();
        let mut window_lost_base = 0u64;
        let mut out = std::io::stdout().lock();
        while ipc.keep_running() {
            if cli.count.is_some_and(|n| printed >= n) {
                break;
            }
            sub.wait(Duration::from_millis(100))?;
            while let Some(m) = sub.try_recv()? {
                last_message = Instant::now();
                if cli.hz {
                    let now = ipc_runtime::monotonic_ns();
                    latencies_us.push(now.saturating_sub(m.header().stamp_ns) as f64 / 1e3);
                    continue;
                }
                if cli.count.is_some_and(|n| printed >= n) {
                    break;
                }
                let value = M::SCHEMA.decode(m.as_bytes())?;
                if cli.json {
                    writeln!(out, "{value}")?;
                } else {
                    let h = m.header();
                    let age_ms =
                        ipc_runtime::monotonic_ns().saturating_sub(h.stamp_ns) as f64 / 1e6;
                    let mut text = format!(
                        "--- {} {} seq={} pid={} age={age_ms:.2}ms\n",
                        topic.name,
                        M::SCHEMA.name,
                        h.seq,
                        h.publisher_pid()
                    );
                    render_text(M::SCHEMA, &value, 2, &mut text);
                    write!(out, "{text}")?;
                }
                out.flush()?;
                printed += 1;
            }
            if cli.hz && window_start.elapsed() >= window {
                let secs = window_start.elapsed().as_secs_f64();
                latencies_us.sort_by(f64::total_cmp);
                let lost = sub.lost() - window_lost_base;
                writeln!(
                    out,
                    "{}: rate {:.1} Hz  msgs {}  lost {}  publishers {}  latency_us median {:.1} p99 {:.1} max {:.1}",
                    topic.name,
                    latencies_us.len() as f64 / secs,
                    latencies_us.len(),
                    lost,
                    sub.tracker().publishers(),
                    percentile(&latencies_us, 50.0),
                    percentile(&latencies_us, 99.0),
                    latencies_us.last().copied().unwrap_or(f64::NAN),
                )?;
                out.flush()?;
                latencies_us.clear();
                window_lost_base = sub.lost();
                window_start = Instant::now();
                printed += 1;
            }
            if timeout.is_some_and(|t| last_message.elapsed() > t) {
                eprintln!(
                    "tail: nothing on {} for {:.1} s",
                    topic.name,
                    last_message.elapsed().as_secs_f64()
                );
                return Ok(ExitCode::FAILURE);
            }
        }
        Ok(ExitCode::SUCCESS)
    }
}
