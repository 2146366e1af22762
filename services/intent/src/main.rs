//! `intent`: tugs from the force estimate, and the guide's route over the decision points.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use intent::guide::Guide;
use intent::node::{IntentConfig, IntentNode, TugMonitor};
use ipc_runtime::{logging, HealthReporter, Ipc, LoopStats};
use ipc_types::{topics, tug, HealthState};
use occupancy_map::decisions::DecisionMap;
use occupancy_map::OccupancyMap;
use tracing::{info, warn};

/// Human intent: runs the paper's tug detector (peak detection at 2 Hz over the last 200
/// samples of estimate/force's lateral value; a positive peak is LEFT, a negative one RIGHT)
/// and, with a map and its decision points, the guide: it walks to the next decision point,
/// takes a tug near it to choose the exit by the direction the robot came from (no tug:
/// straight on, or wait where there is no straight on), and publishes each next goal on
/// intent/goal. Every tug goes out on intent/tug as acted on, refused (a wall or a blocked
/// way: the person is not led there; the reason also goes to system/health) or logged (far
/// from a decision point).
#[derive(Debug, Parser)]
#[command(version, about, verbatim_doc_comment)]
struct Cli {
    /// `[tug]` detector settings, `map`, `decisions` and `[guide]` (see the file).
    #[arg(long, default_value = "config/intent.toml")]
    config: PathBuf,
    /// Guide on this map_server map, with the decision points beside it
    /// (`NAME.decisions.yaml`), instead of the config's `map` and `decisions` (the stack's
    /// `[stack] map`).
    #[arg(long)]
    map: Option<PathBuf>,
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

/// The current goal is sent again this often, for a planner that restarted.
const GOAL_REPEAT: Duration = Duration::from_secs(2);
/// The walk is saved this often (and on every new goal), for an intent that replaces this one.
const SAVE_EVERY: Duration = Duration::from_secs(1);

fn side_name(code: u8) -> &'static str {
    if code == tug::LEFT {
        "LEFT"
    } else {
        "RIGHT"
    }
}

fn run(cli: Cli) -> Result<()> {
    let mut config: IntentConfig = ipc_runtime::config::load(&cli.config)?;
    if let Some(map) = cli.map {
        let same = config
            .map
            .as_deref()
            .is_some_and(|m| ipc_runtime::config::same_file(m, &map));
        if !same {
            // The config's decision points belong to its own map.
            config.decisions = None;
        }
        config.map = Some(map);
    }
    let monitor = TugMonitor::new(config.tug);
    let saved = ipc_runtime::StateFile::for_this_stack("intent");
    let guide = match &config.map {
        Some(map_path) => {
            let map = OccupancyMap::load(map_path)
                .with_context(|| format!("{}: `map`", cli.config.display()))?;
            let path = config
                .decisions
                .clone()
                .unwrap_or_else(|| DecisionMap::path_beside(map_path));
            let decisions = DecisionMap::load(&path, &map)
                .with_context(|| format!("{}: `decisions`", cli.config.display()))?;
            info!(decisions = %path.display(), points = decisions.points.len(), "decision points loaded");
            let mut guide = Guide::new(map, decisions, config.guide);
            let resumed = (config.resume_within_s > 0.0)
                .then(|| saved.load_fresh(config.resume_within_s))
                .flatten();
            if let Some(text) = resumed {
                match guide.resume(&text) {
                    Ok(()) => {
                        info!(file = %saved.path.display(), phase = ?guide.phase(), "restarted: resuming the walk")
                    }
                    Err(e) => {
                        warn!(file = %saved.path.display(), "cannot resume from the saved walk ({e}): starting afresh")
                    }
                }
            }
            Some(guide)
        }
        None => {
            info!("no map: tugs are logged, not acted on");
            None
        }
    };
    let ipc = Ipc::new(&ipc_runtime::node_name("intent"))?;
    let mut force = ipc
        .subscriber(&topics::FORCE_ESTIMATE)
        .context("estimate/force")?;
    let mut poses = ipc.subscriber(&topics::POSE).context("localisation/pose")?;
    let mut scans = ipc
        .subscriber(&topics::LIDAR_SCAN)
        .context("robot/lidar_scan")?;
    let mut tugs = ipc.publisher(&topics::TUG).context("intent/tug")?;
    let mut goals = ipc.publisher(&topics::GOAL).context("intent/goal")?;
    let mut cues = ipc.publisher(&topics::CUE).context("intent/cue")?;
    // The newest cue acted on, sent again with the goal: a planner that restarted while the
    // robot stood at a stop cue must not walk on at full speed.
    let mut last_cue: Option<ipc_types::CueEvent> = None;
    let mut health = HealthReporter::new(&ipc)?;
    health.set_state(HealthState::Running);
    let mut stats = LoopStats {
        target_rate_hz: 50.0,
        ..Default::default()
    };
    let mut last_goal_sent = Instant::now();
    let mut last_save: Option<Instant> = None;
    info!(delta = config.tug.delta, "waiting for estimate/force");
    let mut node = IntentNode::new(monitor, guide).with_cues(config.cue);
    while ipc.keep_running() {
        force.wait(Duration::from_millis(100))?;
        if node.guide.is_some() {
            while let Some(p) = poses.try_recv()? {
                if let Err(r) = node.on_pose(&p) {
                    health.rejected(r.0);
                }
            }
            if let Some(s) = scans.latest()? {
                node.on_scan(&s);
            }
        }
        while let Some(f) = force.try_recv()? {
            stats.iterations += 1;
            let restarts = node.monitor.restarts;
            let report = match node.on_force(&f) {
                Ok(r) => r,
                Err(r) => {
                    health.rejected(r.0);
                    continue;
                }
            };
            if node.monitor.restarts != restarts {
                info!("the estimate broke off (invalid, or a gap): the tug window starts afresh");
            }
            let Some(report) = report else {
                continue;
            };
            let ev = report.event;
            match (&report.refusal, node.guide.is_some(), ev.disposition) {
                _ if report.vetoed_by_cue => info!(
                    side = side_name(ev.side),
                    "tug logged, not a turn: the handler was pulling back (a speed cue)"
                ),
                (Some(why), _, _) => {
                    warn!(side = side_name(ev.side), "tug refused: {why}");
                    health.error(format!("tug refused: {why}"));
                }
                (None, false, _) => info!(
                    side = side_name(ev.side),
                    peak = ev.peak_value,
                    "tug (logged)"
                ),
                (None, true, tug::ACTED) => info!(
                    side = side_name(ev.side),
                    point = ev.decision_point_id,
                    "tug acted on"
                ),
                _ => info!(
                    side = side_name(ev.side),
                    "tug away from a decision point: logged"
                ),
            }
            tugs.send(ev)?;
        }
        for c in node.take_cues() {
            info!(
                cue = ipc_types::cue::name(c.cue),
                peak = c.peak_value,
                speed_scale = c.speed_scale,
                acted = c.disposition == tug::ACTED,
                "speed cue"
            );
            cues.send(c)?;
            if c.disposition == tug::ACTED {
                last_cue = Some(c);
            }
        }
        for note in node.take_notes() {
            warn!("{note}");
            health.error(note);
        }
        for report in node.take_late_refusals() {
            let why = report.refusal.unwrap_or_default();
            warn!("tug refused: {why}");
            health.error(format!("tug refused: {why}"));
            tugs.send(report.event)?;
        }
        let new = node.take_goals();
        if let Some(g) = node.guide.as_ref() {
            for goal in &new {
                info!(
                    id = goal.goal_id,
                    x = goal.x_m,
                    y = goal.y_m,
                    point = goal.decision_point_id,
                    stop = goal.kind == 1,
                    phase = ?g.phase(),
                    "goal"
                );
                goals.send(*goal)?;
                last_goal_sent = Instant::now();
            }
            if !new.is_empty() || last_save.is_none_or(|t| t.elapsed() >= SAVE_EVERY) {
                if let Err(e) = saved.save(&g.snapshot()) {
                    health.error(format!("{}: {e}", saved.path.display()));
                }
                last_save = Some(Instant::now());
            }
            if new.is_empty() && last_goal_sent.elapsed() >= GOAL_REPEAT {
                if let Some(goal) = g.goal() {
                    goals.send(*goal)?;
                }
                if let Some(c) = last_cue {
                    cues.send(c)?;
                }
                last_goal_sent = Instant::now();
            }
        }
        health.maybe_report_stats(stats)?;
    }
    // The file stays: a SIGTERM is also how a stalled or misbehaving process is replaced
    // mid-walk. The supervisor removes it when the stack starts and stops.
    Ok(())
}
