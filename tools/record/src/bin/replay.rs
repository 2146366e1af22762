//! `replay`: a recording's raw channels back onto the topics, at the recorded timing.

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Parser;
use ipc_runtime::discovery::TopicVisitor;
use ipc_runtime::{logging, Ipc};
use ipc_types::{Message, Topic};
use tracing::info;

/// Publishes a recording's raw channels back onto their topics, byte for byte (headers
/// included), at the recorded timing scaled by --rate, so a recording can stand in for the
/// simulation or the robot. With --foxglove, serves it to Foxglove instead, as the live view
/// serves a running stack (ws://127.0.0.1:8765), with play, pause, speed and seek.
#[derive(Debug, Parser)]
#[command(version, about, verbatim_doc_comment)]
struct Cli {
    file: PathBuf,
    /// Serve the recording to Foxglove (the `viz` process's server and drawing, run as
    /// `viz --replay FILE`) instead of publishing it on the topics.
    #[arg(long)]
    foxglove: bool,
    /// With --foxglove: the live view's config (map, decision points, URDF, address).
    #[arg(long, default_value = "config/viz.toml", requires = "foxglove")]
    viz_config: PathBuf,
    /// With --foxglove: the port, instead of the config's.
    #[arg(long, requires = "foxglove")]
    port: Option<u16>,
    /// Playback speed (2: twice as fast).
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// Start over at the end.
    #[arg(long = "loop")]
    repeat: bool,
    /// Only these topics (comma-separated; default: all).
    #[arg(long, value_delimiter = ',')]
    topics: Vec<String>,
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("replay: {e:#}");
            ExitCode::FAILURE
        }
    }
}

type Send = Box<dyn FnMut(&[u8]) -> Result<()>>;

struct Open<'a>(&'a Ipc);

impl TopicVisitor for Open<'_> {
    type Output = Result<Send>;
    fn visit<M: Message>(self, topic: Topic<M>) -> Self::Output {
        let mut publisher = self.0.publisher(&topic)?;
        Ok(Box::new(move |bytes| {
            let m = M::from_bytes(bytes)?;
            publisher.send_raw(m)?;
            Ok(())
        }))
    }
}

/// `--foxglove`: becomes `viz --replay FILE`, the binary beside this one.
fn serve_to_foxglove(cli: &Cli) -> Result<()> {
    use std::os::unix::process::CommandExt;
    let viz = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|dir| dir.join("viz")))
        .filter(|p| p.is_file())
        .context(
            "replay --foxglove runs the live view's binary, `viz`, from beside `replay`: \
             build it (cargo build --release -p viz)",
        )?;
    let mut command = std::process::Command::new(&viz);
    command
        .arg("--config")
        .arg(&cli.viz_config)
        .arg("--replay")
        .arg(&cli.file)
        .arg("--rate")
        .arg(cli.rate.to_string());
    if let Some(port) = cli.port {
        command.arg("--port").arg(port.to_string());
    }
    Err(command.exec()).with_context(|| format!("cannot run {}", viz.display()))
}

fn run(cli: Cli) -> Result<()> {
    if !(cli.rate > 0.0 && cli.rate.is_finite()) {
        bail!("--rate must be positive");
    }
    if cli.foxglove {
        if cli.repeat || !cli.topics.is_empty() {
            bail!(
                "--foxglove serves the whole recording once: Foxglove's controls seek and repeat"
            );
        }
        return serve_to_foxglove(&cli);
    }
    let bytes =
        std::fs::read(&cli.file).with_context(|| format!("cannot read {}", cli.file.display()))?;
    let mut messages = Vec::new();
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .with_context(|| format!("{} is not an MCAP file", cli.file.display()))?;
    for m in stream {
        let Ok(m) = m else { break }; // a killed writer's file: replay what is there
        if m.channel.message_encoding != record::RAW_ENCODING
            || (!cli.topics.is_empty() && !cli.topics.contains(&m.channel.topic))
        {
            continue;
        }
        messages.push((m.channel.topic.clone(), m.log_time, m.data.into_owned()));
    }
    if messages.is_empty() {
        bail!("{}: no recorded messages to replay", cli.file.display());
    }
    let ipc = Ipc::new(&ipc_runtime::node_name(&format!(
        "replay-{}",
        std::process::id()
    )))?;
    let mut senders: HashMap<String, Send> = HashMap::new();
    for (topic, _, _) in &messages {
        if !senders.contains_key(topic) {
            senders.insert(
                topic.clone(),
                ipc_runtime::discovery::with_topic(&ipc, topic, Open(&ipc))??,
            );
        }
    }
    // Give subscribers a moment to connect to the new publishers.
    ipc.sleep(Duration::from_millis(300));
    info!(file = %cli.file.display(), messages = messages.len(), topics = senders.len(), "replaying");
    let t0 = messages[0].1;
    loop {
        let start = Instant::now();
        for (topic, log_time, data) in &messages {
            let due = Duration::from_secs_f64(log_time.saturating_sub(t0) as f64 / 1e9 / cli.rate);
            let now = start.elapsed();
            if due > now && !ipc.sleep(due - now) {
                return Ok(());
            }
            if let Some(send) = senders.get_mut(topic) {
                send(data)?;
            }
        }
        if !cli.repeat || !ipc.keep_running() {
            break;
        }
    }
    ipc.sleep(Duration::from_millis(200));
    Ok(())
}
