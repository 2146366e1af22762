//! `record`: every topic of the running stack into MCAP files; `record info FILE`.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use ipc_runtime::discovery::TopicVisitor;
use ipc_runtime::{logging, wall_time_ns, Ipc};
use ipc_types::{Layout, Message, Topic};
use record::Recorder;
use tracing::{info, warn};

/// Records every topic of the running stack, including ones that appear later, into MCAP
/// files (zstd chunks): raw bytes for exact replay, and a decoded JSON twin Foxglove opens.
/// Chunks are flushed every second; Ctrl-C or SIGTERM closes the file with its summary.
#[derive(Debug, Parser)]
#[command(version, about, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Folder for the recordings.
    #[arg(long, default_value = "recordings")]
    output: PathBuf,
    /// Only these topics (comma-separated; default: all).
    #[arg(long, value_delimiter = ',')]
    topics: Vec<String>,
    /// Chunk flush interval: the most a killed recorder loses.
    #[arg(long, default_value_t = 1000)]
    flush_ms: u64,
    /// Start a new file after this many megabytes (0: never).
    #[arg(long, default_value_t = 0)]
    split_mb: u64,
    /// Start a new file after this many seconds (0: never).
    #[arg(long, default_value_t = 0)]
    split_s: u64,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// What a recording holds: topics, types, counts, rates, drops, duration. Reads files whose
    /// writer was killed too, up to their last complete chunk.
    Info { file: PathBuf },
    /// One topic of a recording as JSON lines: `{"log_time_ns": ..., "message": {...}}`,
    /// decoded through the message's schema (for plots and for comparing, say,
    /// localisation/pose with sim/truth after a walk).
    Export {
        file: PathBuf,
        #[arg(long)]
        topic: String,
    },
}

fn main() -> ExitCode {
    logging::init(None);
    let cli = Cli::parse();
    let result = match &cli.command {
        Some(Command::Info { file }) => info_cmd(file),
        Some(Command::Export { file, topic }) => export_cmd(file, topic),
        None => run(&cli),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("record: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn export_cmd(file: &Path, topic: &str) -> Result<()> {
    use std::io::Write;
    let info = ipc_types::topics::by_name(topic)
        .with_context(|| format!("no topic `{topic}` in the stack (see `tail --list`)"))?;
    let bytes = std::fs::read(file).with_context(|| format!("cannot read {}", file.display()))?;
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .with_context(|| file.display().to_string())?;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    let mut n = 0u64;
    for m in stream {
        let Ok(m) = m else { break };
        if m.channel.topic != topic {
            continue;
        }
        let value = info
            .schema
            .decode(&m.data)
            .with_context(|| format!("{}: a {topic} message", file.display()))?;
        writeln!(
            out,
            "{}",
            serde_json::json!({"log_time_ns": m.log_time, "message": value})
        )?;
        n += 1;
    }
    out.flush()?;
    eprintln!("{n} messages on {topic}");
    Ok(())
}

fn info_cmd(file: &Path) -> Result<()> {
    let bytes = std::fs::read(file).with_context(|| format!("cannot read {}", file.display()))?;
    let info = record::read_info(&bytes);
    println!(
        "{}: {}",
        file.display(),
        if info.complete {
            "complete"
        } else {
            "incomplete (writer did not close it): read up to the last complete chunk"
        }
    );
    println!(
        "{:<26} {:<34} {:>8} {:>9} {:>10} {:>6}",
        "topic", "type", "messages", "rate_hz", "duration_s", "drops"
    );
    for (topic, (ty, n, first, last)) in &info.topics {
        let dur = last.saturating_sub(*first) as f64 / 1e9;
        let rate = if dur > 0.0 {
            (*n as f64 - 1.0) / dur
        } else {
            0.0
        };
        let drops = info.drops.get(topic).cloned().unwrap_or_else(|| "?".into());
        println!("{topic:<26} {ty:<34} {n:>8} {rate:>9.1} {dur:>10.2} {drops:>6}");
    }
    if let Some(e) = info.error {
        println!("stopped reading at: {e}");
    }
    Ok(())
}

type Drain = Box<dyn FnMut(&mut Vec<Vec<u8>>) -> Result<()>>;

/// Most messages waiting for the writer (about 0.3 GB of 1.5 KB messages, at the stack's
/// ~2,000 messages/s some 100 s of a stalled disk); beyond it messages are dropped, counted
/// and show as sequence gaps in the file.
const MAX_QUEUED: usize = 200_000;

/// Per topic: type, messages, losses, publishers (what the file's summary says).
type Summary = std::collections::BTreeMap<String, record::TopicSummary>;

/// What the IPC side hands the writer thread.
enum ToWriter {
    Topic(String, &'static ipc_types::Schema),
    Message(String, Vec<u8>, u64),
}

/// Moves whatever arrived on every topic to the writer, stamped with the wall-clock time it
/// was taken (the MCAP log time: Foxglove and every MCAP reader show it as a date).
fn drain_all(
    drains: &mut HashMap<String, (Drain, &'static ipc_types::Schema)>,
    writer: &Writer,
    buf: &mut Vec<Vec<u8>>,
) -> Result<()> {
    for (topic, (drain, _)) in drains.iter_mut() {
        buf.clear();
        drain(buf)?;
        let now = wall_time_ns().max(0) as u64;
        for bytes in buf.drain(..) {
            writer.send(ToWriter::Message(topic.clone(), bytes, now))?;
        }
    }
    Ok(())
}

/// The file side, on a thread of its own: a disk that stalls (seen: a build linking beside
/// the stack held the recorder's writes for half a second, and the IPC buffers of the 500 Hz
/// topics, 256 samples, overflowed) delays the file, not the draining.
struct Writer {
    tx: Option<std::sync::mpsc::Sender<ToWriter>>,
    queued: std::sync::Arc<std::sync::atomic::AtomicUsize>,
    dropped: u64,
    thread: Option<std::thread::JoinHandle<Result<(PathBuf, Summary)>>>,
}

impl Writer {
    fn start(cli: &Cli) -> Result<Self> {
        let (tx, rx) = std::sync::mpsc::channel::<ToWriter>();
        let queued = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let dir = cli.output.clone();
        let (flush_ms, split_mb, split_s) = (cli.flush_ms, cli.split_mb, cli.split_s);
        let mut part = 0;
        let (mut rec, mut path) = new_file(&dir, part)?;
        info!(file = %path.display(), "recording");
        let count = queued.clone();
        let thread = std::thread::Builder::new()
            .name("record-writer".into())
            .spawn(move || -> Result<(PathBuf, Summary)> {
                let mut topics: Vec<(String, &'static ipc_types::Schema)> = Vec::new();
                let mut last_flush = Instant::now();
                let mut file_start = Instant::now();
                let flush_every = Duration::from_millis(flush_ms);
                loop {
                    let wait = flush_every.saturating_sub(last_flush.elapsed());
                    match rx.recv_timeout(wait) {
                        Ok(ToWriter::Topic(topic, schema)) => {
                            rec.add_topic(&topic, schema)?;
                            topics.push((topic, schema));
                        }
                        Ok(ToWriter::Message(topic, bytes, at_ns)) => {
                            count.fetch_sub(1, std::sync::atomic::Ordering::Relaxed);
                            let gap = rec.record(&topic, &bytes, at_ns)?;
                            if gap > 0 {
                                warn!(topic = %topic, missing = gap, "messages lost before this one (sequence gap)");
                            }
                        }
                        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
                    }
                    if last_flush.elapsed() < flush_every {
                        continue;
                    }
                    last_flush = Instant::now();
                    rec.flush()?;
                    let size_mb = std::fs::metadata(&path)
                        .map(|m| m.len() / 1_000_000)
                        .unwrap_or(0);
                    let split = (split_mb > 0 && size_mb >= split_mb)
                        || (split_s > 0 && file_start.elapsed().as_secs() >= split_s);
                    if split {
                        // The next file starts before this one closes: no message falls
                        // between them.
                        part += 1;
                        let (next, next_path) = new_file(&dir, part)?;
                        let done = std::mem::replace(&mut rec, next);
                        for (topic, schema) in &topics {
                            rec.add_topic(topic, schema)?;
                        }
                        done.finish()?;
                        info!(closed = %path.display(), next = %next_path.display(), "split");
                        path = next_path;
                        file_start = Instant::now();
                    }
                }
                let summary = rec.finish()?;
                Ok((path, summary))
            })
            .context("starting the writer thread")?;
        Ok(Writer {
            tx: Some(tx),
            queued,
            dropped: 0,
            thread: Some(thread),
        })
    }

    fn send(&self, m: ToWriter) -> Result<()> {
        let tx = self.tx.as_ref().context("the writer has stopped")?;
        if matches!(m, ToWriter::Message(..)) {
            self.queued
                .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        tx.send(m)
            .map_err(|_| anyhow::anyhow!("the writer thread has stopped"))
    }

    /// Messages waiting for the disk.
    fn backlog(&self) -> usize {
        self.queued.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Closes the file once everything sent is written; the writer's own error if it failed.
    fn finish(mut self) -> Result<(PathBuf, Summary)> {
        drop(self.tx.take());
        self.thread
            .take()
            .context("no writer thread")?
            .join()
            .map_err(|_| anyhow::anyhow!("the writer thread panicked"))?
    }
}

struct Open<'a>(&'a Ipc);

impl TopicVisitor for Open<'_> {
    type Output = Result<(Drain, &'static ipc_types::Schema)>;
    fn visit<M: Message>(self, topic: Topic<M>) -> Self::Output {
        let mut sub = self.0.subscriber_with_buffer(&topic, usize::MAX)?;
        let drain: Drain = Box::new(move |out| {
            while let Some(m) = sub.try_recv()? {
                out.push(m.as_bytes().to_vec());
            }
            Ok(())
        });
        Ok((drain, <M as Layout>::SCHEMA))
    }
}

fn new_file(dir: &Path, part: u32) -> Result<(Recorder<BufWriter<File>>, PathBuf)> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let path = dir.join(format!(
        "stack-{secs}-{}-{part:03}.mcap",
        std::process::id()
    ));
    let file = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
    Ok((Recorder::new(BufWriter::new(file))?, path))
}

fn run(cli: &Cli) -> Result<()> {
    let ipc = Ipc::new(&ipc_runtime::node_name(&format!(
        "record-{}",
        std::process::id()
    )))?;
    let mut writer = Writer::start(cli)?;
    let mut drains: HashMap<String, (Drain, &'static ipc_types::Schema)> = HashMap::new();
    // The stack's own topics are subscribed at once, so that nothing published after the
    // recorder started is missed; others are found by discovery every half second.
    for t in ipc_types::topics::all() {
        if !cli.topics.is_empty() && !cli.topics.iter().any(|n| n == t.name) {
            continue;
        }
        if let Ok(Ok((drain, schema))) =
            ipc_runtime::discovery::with_topic(&ipc, t.name, Open(&ipc))
        {
            writer.send(ToWriter::Topic(t.name.to_string(), schema))?;
            drains.insert(t.name.to_string(), (drain, schema));
        }
    }
    // Reported once every stack topic is subscribed: the supervisor starts the services after
    // this one only then (`ready_timeout_ms` in the stack config), so their first messages
    // are heard; and the stall watch covers the recorder like any service.
    let mut health = ipc_runtime::HealthReporter::new(&ipc)?;
    health.set_state(ipc_types::HealthState::Running);
    let mut cycles = 0u64;
    let mut last_discovery = Instant::now();
    let mut buf = Vec::new();
    let mut held_back = Vec::new();
    while ipc.sleep(Duration::from_millis(10)) {
        cycles += 1;
        health.maybe_report_stats(ipc_runtime::LoopStats {
            iterations: cycles,
            target_rate_hz: 100.0,
            ..Default::default()
        })?;
        if last_discovery.elapsed() >= Duration::from_millis(500) {
            last_discovery = Instant::now();
            for t in ipc_runtime::discovery::discover(&ipc)? {
                if drains.contains_key(&t.name)
                    || (!cli.topics.is_empty() && !cli.topics.contains(&t.name))
                {
                    continue;
                }
                match ipc_runtime::discovery::with_topic(&ipc, &t.name, Open(&ipc)) {
                    Ok(Ok((drain, schema))) => {
                        writer.send(ToWriter::Topic(t.name.clone(), schema))?;
                        info!(topic = %t.name, type_name = schema.type_name, "recording topic");
                        drains.insert(t.name.clone(), (drain, schema));
                    }
                    Ok(Err(e)) => warn!(topic = %t.name, "cannot record: {e:#}"),
                    Err(e) => warn!(topic = %t.name, "cannot record: {e}"),
                }
            }
        }
        if writer.backlog() >= MAX_QUEUED {
            // The disk has not kept up for a long while: what arrives now is dropped (the
            // file shows the gaps), the samples taken out of shared memory so that the
            // publishers' buffers do not fill.
            for (drain, _) in drains.values_mut() {
                held_back.clear();
                drain(&mut held_back)?;
                writer.dropped += held_back.len() as u64;
            }
            if writer.dropped.is_power_of_two() {
                warn!(
                    dropped = writer.dropped,
                    "the disk is not keeping up: messages dropped"
                );
                health.error(format!(
                    "{} messages dropped: the disk is not keeping up",
                    writer.dropped
                ));
            }
            continue;
        }
        drain_all(&mut drains, &writer, &mut buf)?;
    }
    // What arrived since the last cycle.
    drain_all(&mut drains, &writer, &mut buf)?;
    let (path, summary) = writer.finish()?;
    println!("record: {} closed", path.display());
    for (topic, s) in summary.into_iter().filter(|(_, s)| s.messages > 0) {
        println!(
            "  {topic:<26} {:<34} {:>8} messages  {:>4} dropped  {} publisher(s)",
            s.type_name, s.messages, s.lost, s.publishers
        );
    }
    Ok(())
}
