//! `locomotion`: walks the robot on planner/cmd_vel.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use ipc_runtime::{logging, HealthReporter, Ipc, LoopStats};
use ipc_types::{topics, BaseVelocity, HealthState};
use locomotion::node::{LocomotionNode, Phase};
use robot_model::RobotModel;
use tracing::{info, warn};

/// Walks the A1 (or its simulation) with the model-based trotting controller: one command
/// per robot/low_state, robot/low_cmd out, estimate/base_velocity published. Stands up from
/// the measured pose with a ramp at start, stands when planner/cmd_vel is silent for 0.5 s,
/// runs with a zero force estimate (and says so in its health) when estimate/force is
/// silent, clamps commands to the controller's limits, and never sends a non-finite value.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// The robot description.
    #[arg(long, default_value = "config/robots/a1.urdf")]
    urdf: PathBuf,
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("locomotion: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let model = RobotModel::from_urdf_file(&cli.urdf)?;
    let mut node = LocomotionNode::new(&model);
    let ipc = Ipc::new(&ipc_runtime::node_name("locomotion"))?;
    let mut state = ipc
        .subscriber(&topics::LOW_STATE)
        .context("robot/low_state")?;
    let mut cmd_vel = ipc
        .subscriber(&topics::CMD_VEL)
        .context("planner/cmd_vel")?;
    let mut force = ipc
        .subscriber(&topics::FORCE_ESTIMATE)
        .context("estimate/force")?;
    let mut low_cmd = ipc.publisher(&topics::LOW_CMD).context("robot/low_cmd")?;
    let mut velocity = ipc
        .publisher(&topics::BASE_VELOCITY)
        .context("estimate/base_velocity")?;
    let mut health = HealthReporter::new(&ipc)?;
    let mut stats = LoopStats {
        target_rate_hz: 500.0,
        ..Default::default()
    };
    let mut window = (Instant::now(), 0u64);
    let mut last_stamp: Option<u64> = None;
    let mut phase = node.phase();
    let mut silent = true;
    info!(urdf = %cli.urdf.display(), "waiting for robot/low_state");
    while ipc.keep_running() {
        if !state.wait(Duration::from_millis(100))? {
            continue;
        }
        while let Some(c) = cmd_vel.try_recv()? {
            node.on_command(&c);
        }
        while let Some(f) = force.try_recv()? {
            node.on_force(&f);
        }
        let Some(s) = state.latest()? else { continue };
        let dt = last_stamp
            .map(|t| (s.header.stamp_ns.saturating_sub(t) as f64 / 1e9).clamp(1e-4, 0.02))
            .unwrap_or(0.002);
        last_stamp = Some(s.header.stamp_ns);
        let out = node.step(&s, dt);
        low_cmd.send(out)?;
        let v = node.base_velocity();
        let mut bv = BaseVelocity {
            velocity_body_m_s: v.map(|x| x as f32),
            source: 1,
            ..Default::default()
        };
        bv.header.sim_time_ns = s.header.sim_time_ns;
        velocity.send(bv)?;
        stats.iterations += 1;
        window.1 += 1;
        if node.phase() != phase {
            phase = node.phase();
            info!("{:?}", phase);
        }
        if node.force_silent() != silent {
            silent = node.force_silent();
            if silent {
                warn!("estimate/force is silent: running with a zero force estimate");
            } else {
                info!("estimate/force is back");
            }
        }
        let (state_now, why) = match (phase, silent) {
            (Phase::StandingUp, _) => (HealthState::Starting, "standing up"),
            (_, true) => (
                HealthState::Degraded,
                "force estimator silent: zero force estimate",
            ),
            _ => (HealthState::Running, ""),
        };
        if health.state() != state_now {
            health.set_state(state_now);
            if !why.is_empty() {
                health.error(why);
            }
        }
        let elapsed = window.0.elapsed().as_secs_f64();
        if elapsed >= 0.5 {
            stats.achieved_rate_hz = (window.1 as f64 / elapsed) as f32;
            window = (Instant::now(), 0);
        }
        health.maybe_report_stats(stats)?;
    }
    Ok(())
}
