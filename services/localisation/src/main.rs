//! `localisation`: AMCL in the stack. Publishes `localisation/pose` per scan.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;
use ipc_runtime::{config, logging, HealthReporter, Ipc};
use ipc_types::{pose_status, topics, HealthState, Pose2D};
use localisation::config::{LocalisationConfig, PoseFile};
use localisation::{Amcl, OdometryDelta};
use occupancy_map::OccupancyMap;
use tracing::info;

/// Localises the robot on a map_server map from robot/lidar_scan, with odometry from
/// estimate/base_velocity (body frame) and the IMU yaw rate in robot/low_state. Publishes
/// localisation/pose with covariance for every scan. A Pose2D on localisation/initial_pose
/// restarts it at that pose (or globally when its status is 2, LOST), e.g.
///   publish localisation/initial_pose -n 1 --json '{"x_m": 2.5, "y_m": 10.0}'
#[derive(Debug, Parser)]
#[command(version, about, verbatim_doc_comment)]
struct Cli {
    #[arg(long, short, default_value = "config/localisation.toml")]
    config: PathBuf,
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("localisation: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let cfg: LocalisationConfig = config::load(&cli.config)?;
    let map = OccupancyMap::load(&cfg.map)?;
    info!(map = %cfg.map.display(), width = map.width, height = map.height, "map loaded");
    let mut amcl = Amcl::new(map, cfg.amcl);
    let prefix = std::env::var(ipc_runtime::IPC_PREFIX_ENV)
        .unwrap_or_else(|_| ipc_runtime::DEFAULT_PREFIX.into());
    let last_pose = PoseFile::for_prefix(&prefix);
    let resumed = (cfg.resume_within_s > 0.0)
        .then(|| last_pose.load_fresh(cfg.resume_within_s))
        .flatten();
    match (resumed, cfg.initial_pose) {
        (Some([x, y, yaw]), _) => {
            info!(x, y, yaw, file = %last_pose.path().display(), "restarted: resuming from the last pose");
            amcl.init_pose(x, y, yaw)
        }
        (None, Some([x, y, yaw])) => amcl.init_pose(x, y, yaw),
        (None, None) => amcl.init_global(),
    }
    let ipc = Ipc::new(&ipc_runtime::node_name("localisation"))?;
    let mut scans = ipc
        .subscriber(&topics::LIDAR_SCAN)
        .context("robot/lidar_scan")?;
    let mut velocity = ipc
        .subscriber(&topics::BASE_VELOCITY)
        .context("estimate/base_velocity")?;
    let mut state = ipc
        .subscriber(&topics::LOW_STATE)
        .context("robot/low_state")?;
    let mut poses = ipc.publisher(&topics::POSE).context("localisation/pose")?;
    let mut requests = ipc
        .subscriber(&topics::INITIAL_POSE)
        .context("localisation/initial_pose")?;
    let mut health = HealthReporter::new(&ipc)?;
    let mut stats = ipc_runtime::LoopStats {
        target_rate_hz: 10.0,
        ..Default::default()
    };
    let mut window = (std::time::Instant::now(), 0u64);

    let mut v_body = [0.0f64; 2];
    let mut yaw_rate = 0.0f64;
    let mut last_odom_ns: Option<u64> = None;
    while ipc.keep_running() {
        scans.wait(std::time::Duration::from_millis(100))?;
        if let Some(v) = velocity.latest()? {
            if v.velocity_body_m_s.iter().all(|x| x.is_finite()) {
                v_body = [v.velocity_body_m_s[0] as f64, v.velocity_body_m_s[1] as f64];
            } else {
                health.rejected("estimate/base_velocity with a non-finite value");
            }
        }
        if let Some(s) = state.latest()? {
            if s.imu_gyro_rad_s[2].is_finite() {
                yaw_rate = s.imu_gyro_rad_s[2] as f64;
            }
        }
        while let Some(r) = requests.try_recv()? {
            if r.status == pose_status::LOST {
                info!("request: global localisation");
                amcl.init_global();
            } else if [r.x_m, r.y_m, r.yaw_rad].iter().all(|v| v.is_finite()) {
                info!(
                    x = r.x_m,
                    y = r.y_m,
                    yaw = r.yaw_rad,
                    "request: initial pose"
                );
                amcl.init_pose(r.x_m, r.y_m, r.yaw_rad);
            } else {
                health.rejected("localisation/initial_pose with a non-finite value");
            }
        }
        while let Some(scan) = scans.try_recv()? {
            // Dead-reckon from the last scan to this one with the newest velocity and yaw rate.
            let now = scan.header.robot_time_ns();
            if let Some(prev) = last_odom_ns {
                let dt = (now.saturating_sub(prev) as f64 / 1e9).min(0.5);
                amcl.predict(&OdometryDelta {
                    dx_m: v_body[0] * dt,
                    dy_m: v_body[1] * dt,
                    dyaw_rad: yaw_rate * dt,
                });
            }
            last_odom_ns = Some(now);
            amcl.update(&scan);
            stats.iterations += 1;
            window.1 += 1;
            if let Some(e) = amcl.estimate() {
                let status = if e.converged() {
                    pose_status::TRACKING
                } else {
                    pose_status::INITIALISING
                };
                let mut m = Pose2D {
                    x_m: e.x,
                    y_m: e.y,
                    yaw_rad: e.yaw,
                    covariance: e.covariance,
                    particle_count: e.particles as u32,
                    status,
                    ..Default::default()
                };
                m.header.sim_time_ns = scan.header.sim_time_ns;
                poses.send(m)?;
                if e.converged() && cfg.resume_within_s > 0.0 {
                    if let Err(err) = last_pose.save([e.x, e.y, e.yaw]) {
                        health.error(format!("{}: {err}", last_pose.path().display()));
                    }
                }
                health.set_state(if e.converged() {
                    HealthState::Running
                } else {
                    HealthState::Degraded
                });
            }
        }
        let elapsed = window.0.elapsed().as_secs_f64();
        if elapsed >= 0.5 {
            stats.achieved_rate_hz = (window.1 as f64 / elapsed) as f32;
            window = (std::time::Instant::now(), 0);
        }
        health.maybe_report_stats(stats)?;
    }
    // The pose stays: a SIGTERM is also how a stalled process is replaced mid-walk. The
    // supervisor removes it when the stack starts and stops.
    Ok(())
}
