//! `planner`: the dynamic-window planner in the stack.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;
use ipc_runtime::{config, logging, HealthReporter, Ipc, RateLoop};
use ipc_types::{pose_status, topics, HealthState, VelocityCommand};
use occupancy_map::OccupancyMap;
use planner::config::PlannerConfig;
use planner::{Goal, Planner, Pose, Status};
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

/// A pose older than this is not driven on.
const POSE_TIMEOUT_S: f64 = 1.0;

fn run(cli: Cli) -> Result<()> {
    let cfg: PlannerConfig = config::load(&cli.config)?;
    let map =
        OccupancyMap::load(&cfg.map).with_context(|| format!("{}: `map`", cli.config.display()))?;
    info!(map = %cfg.map.display(), vx_max = cfg.limits.vx_max_m_s, "map loaded");
    let rate_hz = cfg.rate_hz;
    let mut planner = Planner::new(map, cfg);
    let ipc = Ipc::new(&ipc_runtime::node_name("planner"))?;
    let mut poses = ipc.subscriber(&topics::POSE).context("localisation/pose")?;
    let mut scans = ipc
        .subscriber(&topics::LIDAR_SCAN)
        .context("robot/lidar_scan")?;
    let mut goals = ipc.subscriber(&topics::GOAL).context("intent/goal")?;
    let mut cmd_vel = ipc.publisher(&topics::CMD_VEL).context("planner/cmd_vel")?;
    let mut health = HealthReporter::new(&ipc)?;
    let mut rate = RateLoop::new(rate_hz);
    let start = Instant::now();
    let mut pose: Option<(Pose, f64)> = None;
    let mut last_status = None;
    info!("waiting for localisation/pose, robot/lidar_scan and intent/goal");
    while rate.tick(&ipc) {
        let now = start.elapsed().as_secs_f64();
        while let Some(p) = poses.try_recv()? {
            if ![p.x_m, p.y_m, p.yaw_rad].iter().all(|v| v.is_finite()) {
                health.rejected("localisation/pose with a non-finite value");
            } else if p.status == pose_status::TRACKING {
                let q = Pose {
                    x_m: p.x_m,
                    y_m: p.y_m,
                    yaw_rad: p.yaw_rad,
                };
                pose = Some((q, now));
            }
        }
        while let Some(g) = goals.try_recv()? {
            match Goal::from_msg(&g) {
                Some(goal) => {
                    // Intent repeats its goal every 2 s: only a new one is news.
                    if planner.goal() != Some(goal) {
                        info!(
                            id = goal.id,
                            x = goal.x_m,
                            y = goal.y_m,
                            stop = goal.stop,
                            "goal"
                        );
                    }
                    planner.set_goal(goal);
                }
                None => health.rejected("intent/goal with a non-finite value"),
            }
        }
        let fresh_pose = pose
            .filter(|(_, t)| now - t <= POSE_TIMEOUT_S)
            .map(|(p, _)| p);
        if let Some(scan) = scans.latest()? {
            match fresh_pose {
                Some(p) if scan.count as usize <= scan.ranges_m.len() => {
                    planner.on_scan(&scan, p, now)
                }
                Some(_) => health.rejected("robot/lidar_scan with count beyond its capacity"),
                None => {}
            }
        }
        let (command, status) = match fresh_pose {
            Some(p) => {
                let d = planner.step(p, now);
                (d.command, Some(d.status))
            }
            None => (Default::default(), None),
        };
        let msg = VelocityCommand {
            vx_m_s: command.vx_m_s as f32,
            vy_m_s: command.vy_m_s as f32,
            wz_rad_s: command.wz_rad_s as f32,
            ..Default::default()
        };
        cmd_vel.send(msg)?;
        if status != last_status {
            let name = status.map_or("no pose", Status::name);
            match status {
                Some(Status::Moving | Status::Arrived | Status::Holding | Status::Idle) => {
                    info!(status = name, "planner")
                }
                _ => {
                    warn!(status = name, "planner: commanding zero");
                    health.error(format!("planner: {name}"));
                }
            }
            health.set_state(match status {
                Some(Status::Moving | Status::Arrived | Status::Holding | Status::Idle) => {
                    HealthState::Running
                }
                _ => HealthState::Degraded,
            });
            last_status = status;
        }
        health.maybe_report(&mut rate)?;
    }
    Ok(())
}
