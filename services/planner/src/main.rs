//! `planner`: the dynamic-window planner in the stack.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;
use ipc_runtime::{config, logging, HealthReporter, Ipc, RateLoop};
use ipc_types::{topics, HealthState};
use occupancy_map::OccupancyMap;
use planner::config::PlannerConfig;
use planner::node::PlannerNode;
use planner::{Planner, Status};
use tracing::{info, warn};

/// Local planning: at 20 Hz, turns intent/goal, localisation/pose and robot/lidar_scan into
/// planner/cmd_vel with a dynamic-window planner (vx, vy, wz within velocity and acceleration
/// limits, trajectories rolled 1.7 s ahead, none that would hit something before the robot
/// could stop). It commands zero while it has no goal, no tracked pose (1 s), no fresh scan,
/// no route, or no safe way, and says which in system/health.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Map, limits, weights and footprint (see the file's comments).
    #[arg(long, short, default_value = "config/planner.toml")]
    config: PathBuf,
    /// Plan on this map_server map instead of the config's `map` (the stack's `[stack] map`).
    #[arg(long)]
    map: Option<PathBuf>,
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("planner: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let mut cfg: PlannerConfig = config::load(&cli.config)?;
    let source = match cli.map {
        Some(map) => {
            cfg.map = map;
            "--map".to_string()
        }
        None => format!("{}: `map`", cli.config.display()),
    };
    let map = OccupancyMap::load(&cfg.map).context(source)?;
    info!(map = %cfg.map.display(), vx_max = cfg.limits.vx_max_m_s, "map loaded");
    let rate_hz = cfg.rate_hz;
    let mut node = PlannerNode::new(Planner::new(map, cfg));
    let ipc = Ipc::new(&ipc_runtime::node_name("planner"))?;
    let mut poses = ipc.subscriber(&topics::POSE).context("localisation/pose")?;
    let mut scans = ipc
        .subscriber(&topics::LIDAR_SCAN)
        .context("robot/lidar_scan")?;
    let mut goals = ipc.subscriber(&topics::GOAL).context("intent/goal")?;
    let mut cues = ipc.subscriber(&topics::CUE).context("intent/cue")?;
    let mut operator = ipc
        .subscriber(&topics::OPERATOR)
        .context("operator/command")?;
    let mut cmd_vel = ipc.publisher(&topics::CMD_VEL).context("planner/cmd_vel")?;
    let mut route = ipc.publisher(&topics::ROUTE).context("planner/route")?;
    let mut trajectory = ipc
        .publisher(&topics::TRAJECTORY)
        .context("planner/trajectory")?;
    let mut health = HealthReporter::new(&ipc)?;
    let mut rate = RateLoop::new(rate_hz);
    let start = Instant::now();
    let mut last_status = None;
    info!("waiting for localisation/pose, robot/lidar_scan and intent/goal");
    while rate.tick(&ipc) {
        let now = start.elapsed().as_secs_f64();
        while let Some(p) = poses.try_recv()? {
            if let Err(r) = node.on_pose(&p, now) {
                health.rejected(r.0);
            }
        }
        while let Some(g) = goals.try_recv()? {
            match node.on_goal(&g) {
                Ok(Some(goal)) => info!(
                    id = goal.id,
                    x = goal.x_m,
                    y = goal.y_m,
                    stop = goal.stop,
                    "goal"
                ),
                Ok(None) => {}
                Err(r) => health.rejected(r.0),
            }
        }
        while let Some(c) = cues.try_recv()? {
            let before = node.planner.speed_scale();
            match node.on_cue(&c) {
                Ok(()) if node.planner.speed_scale() != before => info!(
                    cue = ipc_types::cue::name(c.cue),
                    speed_scale = node.planner.speed_scale(),
                    "the handler's speed cue"
                ),
                Ok(()) => {}
                Err(r) => health.rejected(r.0),
            }
        }
        while let Some(c) = operator.try_recv()? {
            if let Err(r) = node.on_operator(&c, now) {
                health.rejected(r.0);
            }
        }
        if let Some(scan) = scans.latest()? {
            if let Err(r) = node.on_scan(&scan, now) {
                health.rejected(r.0);
            }
        }
        let (msg, status) = node.step(now);
        cmd_vel.send(msg)?;
        if let Some(r) = node.new_route() {
            route.send(r)?;
        }
        trajectory.send(node.trajectory())?;
        if status != last_status {
            let name = status.map_or("no pose", Status::name);
            let running = status.is_some_and(Status::is_running);
            if running {
                info!(status = name, "planner");
            } else {
                warn!(status = name, "planner: commanding zero");
                health.error(format!("planner: {name}"));
            }
            health.set_state(if running {
                HealthState::Running
            } else {
                HealthState::Degraded
            });
            last_status = status;
        }
        health.maybe_report(&mut rate)?;
    }
    Ok(())
}
