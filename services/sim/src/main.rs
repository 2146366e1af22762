//! `sim`: the simulated A1 in place of the robot. Publishes `robot/low_state` every physics
//! step and `sim/truth`, consumes `robot/low_cmd`, in real time.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;
use ipc_runtime::{config, logging, HealthReporter, Ipc, RateLoop};
use ipc_types::{topics, HealthState};
use occupancy_map::OccupancyMap;
use robot_model::RobotModel;
use sim::config::SimConfig;
use sim::node::SimNode;
use sim::scenario::Scenario;
use sim::watchdog::CommandState;
use tracing::{info, warn};

/// Simulates the Unitree A1 in real time and speaks the stack's robot topics, so every other
/// process runs as it would on the robot: robot/low_state (every physics step),
/// robot/lidar_scan, sim/truth, and robot/low_cmd applied through the motor-level PD law. Without commands the motors
/// hold the start pose; when commands stop they hold the last targets, then damp.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Simulation config (TOML).
    #[arg(long, short, default_value = "config/sim/sim.toml")]
    config: PathBuf,
    /// Walk on this named condition's robot (drawn from the config's seed) instead of the
    /// config's physics, `[actuator]` and `[sensor_errors]`: `ideal` for the simulation the
    /// shipped learned policy was trained on, `hard` for a drawn robot (`eval --help` lists
    /// them all).
    #[arg(long, value_enum)]
    condition: Option<sim::Condition>,
    /// Walk this scenario instead of the config's `scenario`.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// The stack's map (`[stack] map`): refused unless the scenario walks on it.
    #[arg(long)]
    map: Option<PathBuf>,
}

fn main() -> ExitCode {
    logging::init(None);
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sim: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let mut cfg: SimConfig = config::load(&cli.config)?;
    if let Some(s) = &cli.scenario {
        cfg.scenario = Some(s.clone());
    }
    if let Some(c) = cli.condition {
        info!(
            condition = c.name(),
            "the robot of a named condition: {}",
            c.describe()
        );
        let trial = c.trial(cfg.seed);
        cfg = cfg.with_trial(&trial);
    }
    let model = RobotModel::from_urdf_file(&cfg.robot_urdf)?;
    let scenario = match &cfg.scenario {
        Some(path) => Scenario::load(path)?,
        None => Scenario::empty(),
    };
    if let Some(map) = &cli.map {
        scenario
            .check_walks_on(map)
            .map_err(|e| anyhow::anyhow!("{}: `scenario`: {e}", cli.config.display()))?;
    }
    let map = scenario
        .map_path()
        .map(|p| OccupancyMap::load(&p))
        .transpose()?;
    let dt = cfg.physics.dt_s;
    info!(scenario = %scenario.source.display(), map = ?scenario.map_path(), obstacles = scenario.obstacles.len(), "world");
    let route = match (scenario.decisions_path(), map.as_ref()) {
        (Some(path), Some(m)) => {
            let d = occupancy_map::decisions::DecisionMap::load(&path, m)?;
            scenario
                .turn_script(&d)
                .map_err(|e| anyhow::anyhow!("{}: {e}", scenario.source.display()))?
        }
        (Some(path), None) => anyhow::bail!(
            "{}: route: the decision points ({}) need the scenario's map",
            scenario.source.display(),
            path.display()
        ),
        _ => None,
    };
    let mut node = SimNode::new(&model, cfg, scenario, map.as_ref());
    if let (Some(person), Some(route)) = (node.person.as_mut(), route) {
        info!(
            turns = route.turns.len(),
            "the person chooses at decision points"
        );
        person.route = Some(route);
    }
    let ipc = Ipc::new(&ipc_runtime::node_name("sim"))?;
    let mut low_state = ipc
        .publisher(&topics::LOW_STATE)
        .context("robot/low_state")?;
    let mut truth = ipc.publisher(&topics::SIM_TRUTH).context("sim/truth")?;
    let mut lidar = ipc
        .publisher(&topics::LIDAR_SCAN)
        .context("robot/lidar_scan")?;
    let mut low_cmd = ipc.subscriber(&topics::LOW_CMD).context("robot/low_cmd")?;
    let mut operator = ipc
        .subscriber(&topics::OPERATOR)
        .context("operator/command")?;
    let mut operator_has_leash = false;
    let mut health = HealthReporter::new(&ipc)?;
    info!(urdf = %model.source.display(), mass_kg = model.total_mass_kg(), dt_s = dt, "simulating");

    let mut rate = RateLoop::new(1.0 / dt);
    let mut last_state = node.command_state();
    while rate.tick(&ipc) {
        while let Some(cmd) = low_cmd.try_recv()? {
            if !node.handle_command(&cmd) {
                health.rejected(
                    "robot/low_cmd with a non-finite value or negative gain: not applied",
                );
            }
        }
        while let Some(c) = operator.try_recv()? {
            match node.operator_tug(&c) {
                Ok(true) => {
                    if !operator_has_leash {
                        info!("the operator has the leash: the scenario's scripted turns are off");
                        operator_has_leash = true;
                    }
                    info!(
                        side = if c.kind == ipc_types::operator::TUG_LEFT {
                            "left"
                        } else {
                            "right"
                        },
                        force_n = c.tug_force_n,
                        "the operator tugs"
                    );
                }
                Ok(false) => {}
                Err(r) => health.rejected(r.0),
            }
        }
        let out = node.step();
        if let Some(m) = out.low_state {
            low_state.send(m)?;
        }
        if let Some(m) = out.truth {
            truth.send(m)?;
        }
        if let Some(m) = out.lidar {
            lidar.send(m)?;
        }
        let state = node.command_state();
        if state != last_state {
            match state {
                CommandState::Holding | CommandState::Damping => {
                    warn!("commands stopped: {}", state.name())
                }
                _ => info!("{}", state.name()),
            }
            last_state = state;
        }
        health.set_state(match state {
            CommandState::Commanded => HealthState::Running,
            _ => HealthState::Degraded,
        });
        health.maybe_report(&mut rate)?;
    }
    let dt_ms = dt * 1e3;
    if let (Some(p50), Some(p99)) = (
        node.latency.percentile_steps(50.0),
        node.latency.percentile_steps(99.0),
    ) {
        // The figure behind sim::condition::NOMINAL_LATENCY_MS: from the state's sample to
        // the step that applies the answer, through the processes.
        info!(
            commands = node.latency.total(),
            mean_ms = node.latency.mean_steps() * dt_ms,
            median_ms = p50 as f64 * dt_ms,
            p99_ms = p99 as f64 * dt_ms,
            "state-to-command latency (applied from the start of a step: add one step for the hold until the next)"
        );
    }
    info!(
        sim_time_s = node.robot.time_s(),
        rejected = node.rejected_commands,
        "stopping"
    );
    Ok(())
}
