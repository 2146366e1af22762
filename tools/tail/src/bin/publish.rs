//! `publish`: put messages on a topic from the command line, like `ros2 topic pub`.

use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Parser;
use ipc_runtime::discovery::{with_topic, TopicVisitor};
use ipc_runtime::{logging, HealthReporter, Ipc, RateLoop};
use ipc_types::{HealthState, Message, Topic};
use tracing::info;

/// Publishes a message on a topic at a fixed rate. Fields not given are zero; the header is
/// stamped for each message.
///
///   publish planner/cmd_vel --rate-hz 20 --json '{"vx_m_s": 0.3}'
///   publish intent/goal --count 1 --json '{"x_m": 4.0, "y_m": 1.5, "goal_id": 1}'
#[derive(Debug, Parser)]
#[command(version, about, verbatim_doc_comment)]
struct Cli {
    /// The topic, e.g. planner/cmd_vel.
    topic: String,
    /// Message fields as a JSON object (names as `tail TOPIC --json` prints them).
    #[arg(long, default_value = "{}")]
    json: String,
    /// Messages per second.
    #[arg(long, default_value_t = 10.0)]
    rate_hz: f64,
    /// Stop after N messages (default: until Ctrl-C).
    #[arg(long, short = 'n')]
    count: Option<u64>,
}

fn main() -> ExitCode {
    logging::init(None);
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("publish: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    if !(cli.rate_hz > 0.0 && cli.rate_hz <= 10_000.0) {
        bail!("--rate-hz must be in (0, 10000], got {}", cli.rate_hz);
    }
    let fields: serde_json::Value =
        serde_json::from_str(&cli.json).context("--json is not valid JSON")?;
    let ipc = Ipc::new(&ipc_runtime::node_name(&format!(
        "publish-{}",
        std::process::id()
    )))?;
    with_topic(
        &ipc,
        &cli.topic,
        Publish {
            ipc: &ipc,
            cli: &cli,
            fields,
        },
    )?
}

struct Publish<'a> {
    ipc: &'a Ipc,
    cli: &'a Cli,
    fields: serde_json::Value,
}

impl TopicVisitor for Publish<'_> {
    type Output = Result<()>;
    fn visit<M: Message>(self, topic: Topic<M>) -> Result<()> {
        let mut bytes = M::default().as_bytes().to_vec();
        M::SCHEMA
            .encode(&self.fields, &mut bytes)
            .context("--json")?;
        let msg = M::from_bytes(&bytes)?;
        let mut publisher = self.ipc.publisher(&topic)?;
        let mut health = HealthReporter::new(self.ipc)?;
        health.set_state(HealthState::Running);
        let mut rate = RateLoop::new(self.cli.rate_hz);
        info!(
            topic = topic.name,
            rate_hz = self.cli.rate_hz,
            "publishing {}",
            M::SCHEMA.name
        );
        while rate.tick(self.ipc) {
            if self.cli.count.is_some_and(|n| publisher.next_seq() >= n) {
                break;
            }
            publisher.send(msg)?;
            health.maybe_report(&mut rate)?;
        }
        Ok(())
    }
}
