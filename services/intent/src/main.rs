//! `intent`: tugs from the force estimate.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use intent::node::{IntentConfig, TugMonitor};
use ipc_runtime::{logging, HealthReporter, Ipc, LoopStats};
use ipc_types::{topics, HealthState};
use tracing::info;

/// Human intent: runs the paper's tug detector (peak detection at 2 Hz over the last 200
/// samples of estimate/force's lateral value) and publishes each tug on intent/tug, LEFT for
/// a positive peak, RIGHT for a negative one. Tugs are logged; choosing goals at decision
/// points comes with the planner.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// The detector's settings (`[tug]`: delta, lookahead, window, recent, every).
    #[arg(long, default_value = "config/intent.toml")]
    config: PathBuf,
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("intent: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let config: IntentConfig = ipc_runtime::config::load(&cli.config)?;
    let mut monitor = TugMonitor::new(config.tug);
    let ipc = Ipc::new(&ipc_runtime::node_name("intent"))?;
    let mut force = ipc
        .subscriber(&topics::FORCE_ESTIMATE)
        .context("estimate/force")?;
    let mut tugs = ipc.publisher(&topics::TUG).context("intent/tug")?;
    let mut health = HealthReporter::new(&ipc)?;
    health.set_state(HealthState::Running);
    let mut stats = LoopStats {
        target_rate_hz: 50.0,
        ..Default::default()
    };
    info!(delta = config.tug.delta, "waiting for estimate/force");
    while ipc.keep_running() {
        if !force.wait(Duration::from_millis(200))? {
            health.maybe_report_stats(stats)?;
            continue;
        }
        while let Some(f) = force.try_recv()? {
            stats.iterations += 1;
            if f.value.iter().any(|v| !v.is_finite()) {
                health.rejected("estimate/force: a non-finite estimate");
                continue;
            }
            if let Some(ev) = monitor.on_force(&f) {
                info!(
                    side = if ev.side == ipc_types::tug::LEFT {
                        "LEFT"
                    } else {
                        "RIGHT"
                    },
                    peak = ev.peak_value,
                    "tug"
                );
                tugs.send(ev)?;
            }
        }
        health.maybe_report_stats(stats)?;
    }
    Ok(())
}
