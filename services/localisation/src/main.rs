//! `localisation`: AMCL in the stack. Publishes `localisation/pose` per scan.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;
use ipc_runtime::{config, logging, HealthReporter, Ipc};
use ipc_types::{topics, HealthState};
use localisation::config::{LocalisationConfig, PoseFile};
use localisation::node::{LocalisationNode, Restart};
use localisation::Amcl;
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
    /// Localise on this map_server map instead of the config's `map` (the stack's
    /// `[stack] map`). The config's `initial_pose` is a pose on its own map: on another one
    /// the filter starts globally.
    #[arg(long)]
    map: Option<PathBuf>,
    /// Start the filter at this pose (X,Y,YAW in m, m, rad on the map) instead of the
    /// config's `initial_pose` (a resumed pose still wins).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    initial_pose: Option<Vec<f64>>,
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
    let mut cfg: LocalisationConfig = config::load(&cli.config)?;
    if let Some(map) = cli.map {
        if !config::same_file(&map, &cfg.map) {
            if cfg.initial_pose.take().is_some() {
                tracing::warn!(
                    config_map = %cfg.map.display(), map = %map.display(),
                    "the config's initial_pose is on its own map, not this one: localising globally"
                );
            }
            cfg.map = map;
        }
    }
    if let Some(p) = &cli.initial_pose {
        anyhow::ensure!(
            p.len() == 3 && p.iter().all(|v| v.is_finite()),
            "--initial-pose: {p:?} must be three finite numbers"
        );
        cfg.initial_pose = Some([p[0], p[1], p[2]]);
    }
    let map = OccupancyMap::load(&cfg.map)?;
    info!(map = %cfg.map.display(), width = map.width, height = map.height, "map loaded");
    let mut node = LocalisationNode::new(Amcl::new(map, cfg.amcl));
    let prefix = std::env::var(ipc_runtime::IPC_PREFIX_ENV)
        .unwrap_or_else(|_| ipc_runtime::DEFAULT_PREFIX.into());
    let last_pose = PoseFile::for_prefix(&prefix);
    let resumed = (cfg.resume_within_s > 0.0)
        .then(|| last_pose.load_fresh(cfg.resume_within_s))
        .flatten();
    match (resumed, cfg.initial_pose) {
        (Some([x, y, yaw]), _) => {
            info!(x, y, yaw, file = %last_pose.path().display(), "restarted: resuming from the last pose");
            node.amcl.init_pose(x, y, yaw)
        }
        (None, Some([x, y, yaw])) => node.amcl.init_pose(x, y, yaw),
        (None, None) => node.amcl.init_global(),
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
    let mut particles = ipc
        .publisher(&topics::PARTICLES)
        .context("localisation/particles")?;
    // The cloud is for watching: 5 Hz is enough, and keeps the recorder's share small.
    let mut last_cloud: Option<std::time::Instant> = None;
    let mut requests = ipc
        .subscriber(&topics::INITIAL_POSE)
        .context("localisation/initial_pose")?;
    let mut health = HealthReporter::new(&ipc)?;
    let mut stats = ipc_runtime::LoopStats {
        target_rate_hz: 10.0,
        ..Default::default()
    };
    let mut window = (std::time::Instant::now(), 0u64);
    while ipc.keep_running() {
        scans.wait(std::time::Duration::from_millis(100))?;
        if let Some(v) = velocity.latest()? {
            if let Err(r) = node.on_base_velocity(&v) {
                health.rejected(r.0);
            }
        }
        if let Some(s) = state.latest()? {
            node.on_low_state(&s);
        }
        while let Some(r) = requests.try_recv()? {
            match node.on_initial_pose(&r) {
                Ok(Restart::Global) => info!("request: global localisation"),
                Ok(Restart::At(p)) => {
                    info!(
                        x = p.x_m,
                        y = p.y_m,
                        yaw = p.yaw_rad,
                        "request: initial pose"
                    )
                }
                Err(r) => health.rejected(r.0),
            }
        }
        while let Some(scan) = scans.try_recv()? {
            stats.iterations += 1;
            window.1 += 1;
            let Some((pose, e)) = node.on_scan(&scan) else {
                continue;
            };
            poses.send(pose)?;
            if last_cloud.is_none_or(|t| t.elapsed() >= std::time::Duration::from_millis(200)) {
                let mut cloud = node.particle_cloud();
                cloud.header.sim_time_ns = scan.header.sim_time_ns;
                particles.send(cloud)?;
                last_cloud = Some(std::time::Instant::now());
            }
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
