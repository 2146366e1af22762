//! `force-estimator`: the paper's force estimate at 50 Hz from the robot's own sensors.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use force_estimator::{manifest::Manifest, Estimator, ForceCnn};
use ipc_runtime::{logging, HealthReporter, Ipc, LoopStats};
use ipc_types::{topics, HealthState, VelocityCommand};
use robot_model::RobotModel;
use tracing::{info, warn};

/// Estimates the push on the trunk (the leash's tug) at 50 Hz from robot/low_state, the last
/// robot/low_cmd and planner/cmd_vel, with the paper's 1-D CNN over the last 25 states;
/// publishes estimate/force (body frame, m/s of push velocity: +y is a tug to the left).
/// The estimate is marked valid once 25 states are in.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// The trained weights (`train force-estimator` writes them, with a manifest beside).
    #[arg(long, default_value = "config/models/force_estimator.safetensors")]
    weights: PathBuf,
    /// The robot description (its default pose is the state's reference).
    #[arg(long, default_value = "config/robots/a1.urdf")]
    urdf: PathBuf,
    /// Without planner/cmd_vel for this long, the state's command is zero (as locomotion's).
    #[arg(long, default_value_t = 500)]
    command_timeout_ms: u64,
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("force-estimator: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let model = RobotModel::from_urdf_file(&cli.urdf)?;
    let bytes = std::fs::read(&cli.weights)
        .with_context(|| format!("reading {}", cli.weights.display()))?;
    let cnn =
        ForceCnn::from_safetensors(&bytes).with_context(|| format!("{}", cli.weights.display()))?;
    let manifest_path = cli.weights.with_extension("json");
    match Manifest::load(&manifest_path) {
        Ok(m) => info!(
            weights = %cli.weights.display(),
            validation_loss = m.validation_loss,
            seed = m.seed,
            "loaded the force estimator"
        ),
        Err(e) => warn!("no readable manifest beside the weights: {e}"),
    }
    let mut est = Estimator::new(cnn, model.default_pose);
    let ipc = Ipc::new(&ipc_runtime::node_name("force-estimator"))?;
    let mut state = ipc
        .subscriber(&topics::LOW_STATE)
        .context("robot/low_state")?;
    let mut low_cmd = ipc.subscriber(&topics::LOW_CMD).context("robot/low_cmd")?;
    let mut cmd_vel = ipc
        .subscriber(&topics::CMD_VEL)
        .context("planner/cmd_vel")?;
    let mut out = ipc
        .publisher(&topics::FORCE_ESTIMATE)
        .context("estimate/force")?;
    let mut health = HealthReporter::new(&ipc)?;
    let mut stats = LoopStats {
        target_rate_hz: 50.0,
        ..Default::default()
    };
    let mut window = (std::time::Instant::now(), 0u64);
    let mut last_stamp: Option<u64> = None;
    let mut command: Option<(VelocityCommand, u64)> = None;
    let timeout_ns = cli.command_timeout_ms * 1_000_000;
    info!("waiting for robot/low_state");
    while ipc.keep_running() {
        if !state.wait(Duration::from_millis(100))? {
            // Waiting for input is not a stall: keep the supervisor's heartbeat.
            health.maybe_report_stats(stats)?;
            continue;
        }
        while let Some(c) = low_cmd.try_recv()? {
            est.on_low_cmd(&c);
        }
        let Some(s) = state.latest()? else { continue };
        while let Some(c) = cmd_vel.try_recv()? {
            if [c.vx_m_s, c.vy_m_s, c.wz_rad_s]
                .iter()
                .all(|v| v.is_finite())
            {
                command = Some((c, s.header.robot_time_ns()));
            } else {
                health.rejected("planner/cmd_vel: a non-finite command");
            }
        }
        let now = s.header.robot_time_ns();
        let cmd = command
            .filter(|(_, t)| now.saturating_sub(*t) <= timeout_ns)
            .map(|(c, _)| c)
            .unwrap_or_default();
        let dt = last_stamp
            .map(|t| (now.saturating_sub(t) as f64 / 1e9).clamp(1e-4, 0.1))
            .unwrap_or(0.002);
        last_stamp = Some(now);
        let rejected_before = est.rejected_inputs;
        if let Some(f) = est.on_low_state(&s, &cmd, dt) {
            out.send(f)?;
            stats.iterations += 1;
            window.1 += 1;
            let want = if f.valid == 1 {
                HealthState::Running
            } else {
                HealthState::Starting
            };
            if health.state() != want {
                health.set_state(want);
            }
        }
        if est.rejected_inputs != rejected_before {
            health.rejected("robot/low_state: a non-finite state (history restarted)");
        }
        let elapsed = window.0.elapsed().as_secs_f64();
        if elapsed >= 1.0 {
            stats.achieved_rate_hz = (window.1 as f64 / elapsed) as f32;
            window = (std::time::Instant::now(), 0);
        }
        health.maybe_report_stats(stats)?;
    }
    Ok(())
}
