//! `hardware-a1`: the Unitree A1 in the stack, over its own UDP protocol.

use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use hardware_a1::bridge::Bridge;
use hardware_a1::config::HardwareConfig;
use hardware_a1::safety::{GateState, JointLimits};
use ipc_runtime::{config, logging, HealthReporter, Ipc, RateLoop};
use ipc_types::{topics, HealthState};
use robot_model::RobotModel;
use tracing::{info, warn};

/// Speaks the A1's low-level UDP protocol at 500 Hz: publishes robot/low_state from the
/// robot's packets and sends robot/low_cmd to it through the safety gate (stand-up ramp,
/// 20 ms command watchdog: hold, then damping; joint, torque and power limits; NaN
/// rejection; tilt cut-off). Until the robot has reported its pose only damping is sent.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Hardware config (TOML). SEEING_EYE_A1_ROBOT_ADDR and SEEING_EYE_A1_LOCAL_ADDR override
    /// its addresses.
    #[arg(long, short, default_value = "config/hardware/a1.toml")]
    config: PathBuf,
    /// Talk to the robot but send damping only: for checking the link and the readings.
    #[arg(long)]
    dry_run: bool,
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hardware-a1: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let mut cfg: HardwareConfig = config::load(&cli.config)?;
    cfg.apply_env().map_err(anyhow::Error::msg)?;
    let model = RobotModel::from_urdf_file(&cfg.robot_urdf)?;
    let mut bridge = Bridge::new(
        cfg.safety,
        JointLimits::from_model(&model),
        cli.dry_run,
        cfg.foot_force_scale,
    );
    let socket = UdpSocket::bind(cfg.local_addr)
        .with_context(|| format!("cannot bind {}", cfg.local_addr))?;
    socket.set_nonblocking(true)?;
    if cfg.robot_addr.ip().is_unspecified() {
        bail!("robot_addr {} is not an address to send to", cfg.robot_addr);
    }
    let ipc = Ipc::new(&ipc_runtime::node_name("hardware-a1"))?;
    let mut low_state = ipc
        .publisher(&topics::LOW_STATE)
        .context("robot/low_state")?;
    let mut low_cmd = ipc.subscriber(&topics::LOW_CMD).context("robot/low_cmd")?;
    let mut health = HealthReporter::new(&ipc)?;
    info!(robot = %cfg.robot_addr, local = %socket.local_addr()?, rate_hz = cfg.rate_hz, dry_run = cli.dry_run, lidar = ?cfg.lidar, "talking to the A1");

    let start = Instant::now();
    let dt = 1.0 / cfg.rate_hz;
    let mut rate = RateLoop::new(cfg.rate_hz);
    let mut buf = [0u8; 2048];
    let mut last_state = bridge.gate.state();
    let mut seen = (0u64, 0u64);
    let mut foreign = 0u64;
    while rate.tick(&ipc) {
        let now = start.elapsed().as_secs_f64();
        loop {
            match socket.recv_from(&mut buf) {
                Ok((n, from)) => {
                    if from != cfg.robot_addr {
                        // Only the robot speaks for the robot: another port on its address
                        // counts as a stranger too.
                        foreign += 1;
                        health
                            .rejected(format!("state packet from {from}, not the robot: dropped"));
                        if foreign.is_power_of_two() {
                            warn!(%from, count = foreign, "packet from an address that is not the robot: dropped");
                        }
                        continue;
                    }
                    match bridge.on_state_packet(&buf[..n]) {
                        Ok(m) => low_state.send(m)?,
                        Err(e) => health.rejected(format!("LowState packet dropped: {e}")),
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(e) => {
                    health.error(format!("UDP receive: {e}"));
                    break;
                }
            }
        }
        while let Some(cmd) = low_cmd.try_recv()? {
            if !bridge.on_command(&cmd, now) {
                health.rejected("robot/low_cmd with a non-finite value or negative gain: not sent");
            }
        }
        if let Some(packet) = bridge.command_packet(now, dt) {
            if let Err(e) = socket.send_to(&packet, cfg.robot_addr) {
                health.error(format!("UDP send: {e}"));
            }
        }
        let state = bridge.gate.state();
        if state != last_state {
            match state {
                GateState::Running | GateState::Ramping => info!("{}", state.name()),
                _ => warn!("{}", state.name()),
            }
            last_state = state;
        }
        let c = bridge.gate.counters;
        if (c.torque_guard, c.power_guard) != seen {
            warn!(
                torque_guard = c.torque_guard,
                power_guard = c.power_guard,
                clamped = c.clamped_targets,
                "guards limited commands"
            );
            seen = (c.torque_guard, c.power_guard);
        }
        health.set_state(if state == GateState::Running {
            HealthState::Running
        } else {
            HealthState::Degraded
        });
        health.maybe_report(&mut rate)?;
    }
    info!(counters = ?bridge.counters, gate = ?bridge.gate.counters, "stopping");
    Ok(())
}
