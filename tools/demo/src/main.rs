//! `demo`: the blindfolded walk's referee beside the real-time stack.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use demo::Referee;
use ipc_runtime::{logging, Ipc};
use ipc_types::topics;
use occupancy_map::decisions::DecisionMap;
use occupancy_map::OccupancyMap;
use planner::config::PlannerConfig;
use sim::config::SimConfig;
use sim::scenario::Scenario;

/// Watches the simulated walk of the sim config's scenario from outside the stack and prints
/// what a person beside the robot would see: decision points reached, tugs detected (acted on,
/// refused or logged), where the guide heads, the distance left, falls, collisions and
/// processes that died and came back. When the robot stands at the scenario's destination,
/// or when the time is up, it prints a summary and a last line for scripts:
///   demo reached=1 time_s=... distance_m=... min_clearance_m=... min_clearance_person_m=...
///        falls=0 collisions=0 tugs_given=3 tugs_detected=3 wrong_turns=0 late_turns=0 restarts=0
/// and exits: 0 when the robot got there, 1 when not. In config/sim.toml it is the service
/// whose end ends the stack.
#[derive(Debug, Parser)]
#[command(version, about, verbatim_doc_comment)]
struct Cli {
    /// The simulation's config; its `scenario` is the walk.
    #[arg(long, default_value = "config/sim/sim.toml")]
    sim_config: PathBuf,
    /// The planner's config: the footprint whose clearance is measured.
    #[arg(long, default_value = "config/planner.toml")]
    planner: PathBuf,
    /// Give up after this long (s, wall clock, from the first truth sample).
    #[arg(long, default_value_t = 420.0)]
    timeout_s: f64,
    /// Report the distance left this often (s).
    #[arg(long, default_value_t = 10.0)]
    report_every_s: f64,
    /// Watch this scenario instead of the sim config's `scenario` (as `sim --scenario`).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// The stack's map (`[stack] map`): refused unless the scenario walks on it.
    #[arg(long)]
    map: Option<PathBuf>,
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("demo: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn say(t0: Option<Instant>, line: impl std::fmt::Display) {
    let t = t0.map_or(0.0, |t| t.elapsed().as_secs_f64());
    println!("[{t:6.1} s] {line}");
}

fn run(cli: Cli) -> Result<bool> {
    let sim: SimConfig = ipc_runtime::config::load(&cli.sim_config)?;
    let scenario_path = cli
        .scenario
        .clone()
        .or_else(|| sim.scenario.clone())
        .with_context(|| format!("{}: no scenario to watch", cli.sim_config.display()))?;
    let scenario = Scenario::load(&scenario_path)?;
    if let Some(map) = &cli.map {
        scenario
            .check_walks_on(map)
            .map_err(|e| anyhow::anyhow!("{}: `scenario`: {e}", cli.sim_config.display()))?;
    }
    let map_path = scenario
        .map_path()
        .with_context(|| format!("{}: the walk needs a map", scenario_path.display()))?;
    let map = OccupancyMap::load(&map_path)?;
    let decisions = DecisionMap::load(
        &scenario
            .decisions_path()
            .unwrap_or_else(|| DecisionMap::path_beside(&map_path)),
        &map,
    )?;
    let planner: PlannerConfig = ipc_runtime::config::load(&cli.planner)?;
    let mut referee = Referee::new(&scenario, &map, &decisions, planner.footprint.clone())?;
    referee.report_every_s = cli.report_every_s;

    let ipc = Ipc::new(&ipc_runtime::node_name("demo"))?;
    let mut truth = ipc
        .subscriber_with_buffer(&topics::SIM_TRUTH, 256)
        .context("sim/truth")?;
    let mut tugs = ipc
        .subscriber_with_buffer(&topics::TUG, 16)
        .context("intent/tug")?;
    let mut goals = ipc
        .subscriber_with_buffer(&topics::GOAL, 16)
        .context("intent/goal")?;
    let mut cues = ipc
        .subscriber_with_buffer(&topics::CUE, 16)
        .context("intent/cue")?;
    let mut health = ipc
        .subscriber_with_buffer(&topics::HEALTH, 64)
        .context("system/health")?;

    let route: Vec<String> = referee
        .expected()
        .iter()
        .map(|t| match t {
            occupancy_map::decisions::Target::Point(id) => id.to_string(),
            occupancy_map::decisions::Target::Goal { x_m, y_m } => format!("({x_m:.1}, {y_m:.1})"),
        })
        .collect();
    say(
        None,
        format!(
            "scenario {}: from ({:.1}, {:.1}) to {:?}; the person's route: {}",
            scenario.name,
            scenario.start.x,
            scenario.start.y,
            scenario
                .destination
                .as_ref()
                .map_or("its end", |d| d.name.as_str()),
            route.join(" -> ")
        ),
    );
    let mut t0: Option<Instant> = None;
    let mut pids: BTreeMap<String, u32> = BTreeMap::new();
    let mut restarts: Vec<String> = Vec::new();
    while ipc.keep_running() {
        truth.wait(Duration::from_millis(100))?;
        while let Some(s) = truth.try_recv()? {
            if t0.is_none() {
                t0 = Some(Instant::now());
                say(t0, "the simulation is running; the robot stands up");
            }
            for e in referee.on_truth(&s) {
                say(t0, &e);
            }
        }
        while let Some(e) = tugs.try_recv()? {
            for e in referee.on_tug(&e) {
                say(t0, &e);
            }
        }
        while let Some(g) = goals.try_recv()? {
            for e in referee.on_goal(&g) {
                say(t0, &e);
            }
        }
        while let Some(c) = cues.try_recv()? {
            for e in referee.on_cue(&c) {
                say(t0, &e);
            }
        }
        while let Some(h) = health.try_recv()? {
            let name = h.node.as_str().to_string();
            if let Some(old) = pids.insert(name.clone(), h.pid) {
                if old != h.pid && h.pid != 0 {
                    say(t0, format!("{name} came back (pid {old} -> {})", h.pid));
                    restarts.push(name);
                }
            }
        }
        if referee.arrived() {
            break;
        }
        if t0.is_some_and(|t| t.elapsed().as_secs_f64() > cli.timeout_s) {
            say(t0, format!("time is up ({:.0} s)", cli.timeout_s));
            break;
        }
    }
    let s = referee.summary();
    println!("---- summary ----");
    println!("{s}");
    if !restarts.is_empty() {
        println!("processes restarted mid-walk: {}", restarts.join(", "));
    }
    println!(
        "demo reached={} time_s={:.1} distance_m={:.1} min_clearance_m={:.3} min_clearance_person_m={:.3} falls={} collisions={} tugs_given={} tugs_detected={} wrong_turns={} late_turns={} restarts={} handler_contacts={} min_clearance_handler_m={:.3} cues={} stop_response_s={:.2}",
        u8::from(s.reached),
        s.time_s,
        s.distance_m,
        s.min_clearance_obstacles_m,
        s.min_clearance_person_m,
        s.falls,
        s.collisions,
        s.tugs_given,
        s.tugs_detected,
        s.wrong_turns,
        s.late_turns,
        restarts.len(),
        s.handler_contacts,
        s.min_clearance_handler_m,
        s.cues_acted,
        s.stop_response_s
    );
    Ok(s.reached)
}
