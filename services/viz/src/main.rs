//! `viz`: the live view. Serves the stack to Foxglove over a WebSocket (ws://HOST:PORT from
//! config/viz.toml); see docs/live-view.md.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use ipc_runtime::{logging, HealthReporter, Ipc, LoopStats};
use ipc_types::{topics, HealthState};
use occupancy_map::decisions::DecisionMap;
use occupancy_map::OccupancyMap;
use robot_model::RobotModel;
use tracing::{info, warn};
use viz::config::VizConfig;
use viz::node::VizNode;
use viz::scene::{PathStyle, WallClock};

/// The live view: a Foxglove WebSocket server with the map, the robot's frames (map -> odom
/// -> base -> every link) and body, the lidar scan, the localisation's pose and its
/// covariance, the decision points and the current goal, the person on the leash (in
/// simulation), the force estimate beside the tug detector's threshold, the velocity
/// command, each tug and goal as a log line, and every process's health. Open Foxglove and
/// connect to ws://HOST:PORT (docs/live-view.md; a layout in config/foxglove/).
#[derive(Debug, Parser)]
#[command(version, about, verbatim_doc_comment)]
struct Cli {
    #[arg(long, default_value = "config/viz.toml")]
    config: PathBuf,
    /// Show this map_server map, with the decision points beside it, instead of the config's
    /// `map` and `decisions` (the stack's `[stack] map`).
    #[arg(long)]
    map: Option<PathBuf>,
    /// The port to serve on, instead of the config's.
    #[arg(long)]
    port: Option<u16>,
    /// Let clients publish the operator's hand on the leash (simulation only): tugs on
    /// /operator/tug, a manual velocity on /operator/cmd_vel. As `operator_leash = true` in
    /// the config; never on the robot.
    #[arg(long)]
    operator_leash: bool,
    /// Serve this recording (recordings/*.mcap) instead of the live stack, with Foxglove's
    /// playback controls: play, pause, speed, seek. What `replay FILE --foxglove` runs.
    #[arg(long, value_name = "FILE", conflicts_with = "operator_leash")]
    replay: Option<PathBuf>,
    /// With --replay: the speed to start at (2: twice as fast).
    #[arg(long, default_value_t = 1.0, requires = "replay")]
    rate: f32,
    /// Keep a picture of the view in this SVG file, redrawn every --snapshot-every-s: the
    /// map, scan, particles, route, trajectory, decision points, goal, robot and person from
    /// above, with the last log lines (for a machine without Foxglove, and the docs).
    #[arg(long, value_name = "FILE.svg")]
    snapshot: Option<PathBuf>,
    #[arg(long, default_value_t = 2.0, requires = "snapshot")]
    snapshot_every_s: f64,
    /// The picture's width around the robot (m).
    #[arg(long, default_value_t = 14.0, requires = "snapshot")]
    snapshot_span_m: f64,
}

/// `--snapshot`: the picture, redrawn on a period, written whole (a reader never sees half).
struct Snapshot {
    path: PathBuf,
    every: Duration,
    span_m: f64,
    last: Option<std::time::Instant>,
}

impl Snapshot {
    fn from_cli(cli: &Cli) -> Result<Option<Self>> {
        let Some(path) = &cli.snapshot else {
            return Ok(None);
        };
        if !(cli.snapshot_every_s > 0.0 && cli.snapshot_every_s.is_finite()) {
            anyhow::bail!("--snapshot-every-s must be positive");
        }
        if !(cli.snapshot_span_m > 0.5 && cli.snapshot_span_m < 1e4) {
            anyhow::bail!("--snapshot-span-m must be between 0.5 and 10000 m");
        }
        Ok(Some(Self {
            path: path.clone(),
            every: Duration::from_secs_f64(cli.snapshot_every_s),
            span_m: cli.snapshot_span_m,
            last: None,
        }))
    }

    /// Redraws when due; a failure is returned for the caller to report, not fatal.
    fn maybe_write(&mut self, node: &VizNode) -> Result<bool> {
        if self.last.is_some_and(|t| t.elapsed() < self.every) {
            return Ok(false);
        }
        self.last = Some(std::time::Instant::now());
        let Some(picture) = node.picture() else {
            return Ok(false);
        };
        let svg = picture.svg(1200, 860, self.span_m)?;
        let tmp = self.path.with_extension("svg.tmp");
        std::fs::write(&tmp, svg)
            .and_then(|()| std::fs::rename(&tmp, &self.path))
            .with_context(|| format!("writing {}", self.path.display()))?;
        Ok(true)
    }
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("viz: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let mut config: VizConfig = ipc_runtime::config::load(&cli.config)?;
    config.operator_leash |= cli.operator_leash;
    if let Some(map) = cli.map.clone() {
        if !ipc_runtime::config::same_file(&map, &config.map) {
            config.decisions = None;
        }
        config.map = map;
    }
    let what = |key: &str| format!("{}: `{key}`", cli.config.display());
    let map = OccupancyMap::load(&config.map).with_context(|| what("map"))?;
    let decisions_path = config
        .decisions
        .clone()
        .unwrap_or_else(|| DecisionMap::path_beside(&config.map));
    let decisions = match (config.decisions.is_some(), decisions_path.exists()) {
        (false, false) => None,
        _ => Some(DecisionMap::load(&decisions_path, &map).with_context(|| what("decisions"))?),
    };
    let model = RobotModel::from_urdf_file(&config.urdf).with_context(|| what("urdf"))?;
    let port = cli.port.unwrap_or(config.port);

    let mut node = VizNode::new(&config, &map, decisions, model, WallClock::now());
    let mut snapshot = Snapshot::from_cli(&cli)?;
    if snapshot.is_some() {
        node.keep_picture();
    }
    if let Some(file) = &cli.replay {
        return replay(&config, port, node, file, cli.rate, snapshot);
    }
    let listener = node.listener();
    let mut builder = node
        .ctx
        .websocket_server()
        .name("seeing-eye")
        .bind(config.host.clone(), port);
    if listener.accepts_clients() {
        warn!(
            "the operator's leash is on: clients may tug ({}) and drive ({}); never on the robot",
            viz::operator::topics::TUG,
            viz::operator::topics::CMD_VEL
        );
        builder = builder
            .capabilities([foxglove::websocket::Capability::ClientPublish])
            .supported_encodings(["json"]);
    }
    // A port already taken (another stack's view on this machine) leaves this stack without
    // a view, not without a process: it says so on system/health and keeps the topics read.
    let server = match builder.listener(listener).start_blocking() {
        Ok(server) => {
            info!(
                "serving the live view on ws://{}:{}: open Foxglove and connect to it",
                config.host,
                server.port()
            );
            Ok(server)
        }
        Err(e) => {
            let why = format!(
                "cannot serve on {}:{port} ({e}); is another stack's view running? Set `port` in {} or pass --port",
                config.host,
                cli.config.display()
            );
            warn!("{why}: the live view is off");
            Err(why)
        }
    };
    let ipc = Ipc::new(&ipc_runtime::node_name("viz"))?;
    let mut low_state = ipc.subscriber(&topics::LOW_STATE)?;
    let mut velocity = ipc.subscriber(&topics::BASE_VELOCITY)?;
    let mut poses = ipc.subscriber(&topics::POSE)?;
    let mut scans = ipc.subscriber(&topics::LIDAR_SCAN)?;
    let mut goals = ipc.subscriber(&topics::GOAL)?;
    let mut truth = ipc.subscriber(&topics::SIM_TRUTH)?;
    let mut force = ipc.subscriber(&topics::FORCE_ESTIMATE)?;
    let mut cmd_vel = ipc.subscriber(&topics::CMD_VEL)?;
    let mut tugs = ipc.subscriber(&topics::TUG)?;
    let mut health_in = ipc.subscriber(&topics::HEALTH)?;
    let mut particles = ipc.subscriber(&topics::PARTICLES)?;
    let mut route = ipc.subscriber(&topics::ROUTE)?;
    let mut trajectory = ipc.subscriber(&topics::TRAJECTORY)?;
    // Only with the operator's leash on: on the robot nothing here publishes commands.
    let mut operator = if config.operator_leash {
        Some(ipc.publisher(&topics::OPERATOR)?)
    } else {
        None
    };
    let mut health = HealthReporter::new(&ipc)?;
    match &server {
        Ok(_) => health.set_state(HealthState::Running),
        Err(why) => {
            health.set_state(HealthState::Degraded);
            health.error(why.clone());
        }
    }
    let mut stats = LoopStats {
        target_rate_hz: 100.0,
        ..Default::default()
    };
    let mut rejected_seen = 0;
    while ipc.keep_running() {
        low_state.wait(Duration::from_millis(10))?;
        stats.iterations += 1;
        while let Some(v) = velocity.try_recv()? {
            node.on_velocity(&v);
        }
        if let Some(s) = low_state.latest()? {
            node.on_low_state(&s);
        }
        while let Some(p) = poses.try_recv()? {
            node.on_pose(&p);
        }
        while let Some(s) = scans.try_recv()? {
            node.on_scan(&s);
        }
        while let Some(g) = goals.try_recv()? {
            node.on_goal(&g);
        }
        if let Some(t) = truth.latest()? {
            node.on_truth(&t);
        }
        while let Some(f) = force.try_recv()? {
            node.on_force(&f);
        }
        if let Some(c) = cmd_vel.latest()? {
            node.on_cmd_vel(&c);
        }
        while let Some(t) = tugs.try_recv()? {
            node.on_tug(&t);
        }
        while let Some(h) = health_in.try_recv()? {
            node.on_health(&h);
        }
        if let Some(c) = particles.latest()? {
            node.on_particles(&c);
        }
        while let Some(r) = route.try_recv()? {
            node.on_path(&r, PathStyle::Route);
        }
        if let Some(t) = trajectory.latest()? {
            node.on_path(&t, PathStyle::Trajectory);
        }
        if let Some(publisher) = operator.as_mut() {
            for command in node.operator_commands() {
                match command {
                    Ok(mut c) => {
                        // For the log line's time; send stamps the copy it sends again.
                        c.header.stamp_ns = ipc_runtime::monotonic_ns();
                        c.header.wall_time_ns = ipc_runtime::wall_time_ns();
                        publisher.send(c)?;
                        node.on_operator_command(&c);
                    }
                    Err(refused) => {
                        warn!("operator: {refused}");
                        health.rejected("an operator command it could not read");
                    }
                }
            }
        }
        if let Some(s) = snapshot.as_mut() {
            if let Err(e) = s.maybe_write(&node) {
                health.error(format!("{e:#}"));
            }
        }
        for _ in rejected_seen..node.rejected {
            health.rejected("a non-finite message");
        }
        rejected_seen = node.rejected;
        health.maybe_report_stats(stats)?;
    }
    if let Ok(server) = server {
        server.stop().wait_blocking();
    }
    Ok(())
}

/// `--replay`: the recording fed to the same node at its recorded timing, the server
/// answering Foxglove's playback controls.
fn replay(
    config: &VizConfig,
    port: u16,
    mut node: VizNode,
    file: &std::path::Path,
    rate: f32,
    mut snapshot: Option<Snapshot>,
) -> Result<()> {
    use viz::playback::{feed, Player, Recording};
    ipc_runtime::catch_termination_signals();
    let recording = Recording::read(file)?;
    for (topic, why) in &recording.skipped {
        warn!(topic = %topic, "left out: {why}");
    }
    let (start_ns, end_ns) = (recording.start_ns(), recording.end_ns());
    info!(
        file = %file.display(),
        messages = recording.messages.len(),
        seconds = (end_ns - start_ns) as f64 / 1e9,
        "replaying"
    );
    let player = std::sync::Arc::new(std::sync::Mutex::new(Player::new(
        start_ns,
        end_ns,
        rate,
        std::time::Instant::now(),
    )));
    let server = node
        .ctx
        .websocket_server()
        .name("seeing-eye replay")
        .bind(config.host.clone(), port)
        .capabilities([foxglove::websocket::Capability::Time])
        .playback_time_range(start_ns, end_ns)
        .listener(node.listener().with_playback(player.clone()))
        .start_blocking()
        .with_context(|| format!("cannot serve on {}:{port}", config.host))?;
    info!(
        "serving {} on ws://{}:{}: open Foxglove and connect to it",
        file.display(),
        config.host,
        server.port()
    );
    let mut next = 0;
    let mut undecodable = 0u64;
    let mut last_time_sent: Option<std::time::Instant> = None;
    while !ipc_runtime::termination_signalled() {
        let now = std::time::Instant::now();
        let (media_ns, seek, status) = {
            let mut p = player.lock().unwrap_or_else(|e| e.into_inner());
            (p.media_ns(now), p.take_seek(), p.status)
        };
        if let Some(t) = seek {
            next = recording.index_at(t);
        }
        while next < recording.messages.len() && recording.messages[next].log_time_ns <= media_ns {
            if !feed(&mut node, &recording.messages[next]) {
                undecodable += 1;
            }
            next += 1;
        }
        if status == foxglove::websocket::PlaybackStatus::Playing
            && next >= recording.messages.len()
        {
            let state = player.lock().unwrap_or_else(|e| e.into_inner()).end(now);
            server.broadcast_playback_state(state);
            info!("the end of the recording: Play in Foxglove starts it over");
        }
        if let Some(s) = snapshot.as_mut() {
            if let Err(e) = s.maybe_write(&node) {
                warn!("{e:#}");
            }
        }
        if last_time_sent.is_none_or(|t| now.duration_since(t).as_millis() >= 50) {
            server.broadcast_time(media_ns);
            last_time_sent = Some(now);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    if undecodable > 0 {
        warn!(
            undecodable,
            "messages whose bytes did not decode were left out"
        );
    }
    server.stop().wait_blocking();
    Ok(())
}
