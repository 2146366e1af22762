//! `sim-bench`: how fast the simulation runs, on the stack's own scenario.
//!
//! The robot holds its default pose under the motor PD law in the hallway scenario (walls
//! from the map, obstacles, the person on the leash) with the lidar at its configured rate:
//! exactly what the `sim` process steps, without IPC. Reports step times (median, p99) with
//! and without the lidar in the same process, the realtime factor on one core, and with one
//! world per thread on two threads.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use occupancy_map::OccupancyMap;
use robot_model::RobotModel;
use sim::config::SimConfig;
use sim::node::SimNode;
use sim::scenario::Scenario;

/// Measures simulated seconds per wall second for the A1 with its lidar.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Simulated seconds per measurement.
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Another robot description to benchmark (it must stand, or the benchmark says it fell).
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// The simulation config (physics rate, solver iterations, lidar).
    #[arg(long, default_value = "config/sim/sim.toml")]
    config: PathBuf,
    /// Threads for the parallel measurement (one world each).
    #[arg(long, default_value_t = 2)]
    threads: usize,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sim-bench: {e:#}");
            ExitCode::FAILURE
        }
    }
}

struct World {
    node: SimNode,
    cmd: ipc_types::LowCmd,
}

fn world(
    model: &RobotModel,
    cfg: &SimConfig,
    scenario: &Scenario,
    map: Option<&OccupancyMap>,
    lidar: bool,
) -> World {
    let mut cfg = cfg.clone();
    if !lidar {
        // One scan in 10^9 steps: the lidar is effectively off.
        cfg.lidar.rate_hz = 1e-6;
    }
    let node = SimNode::new(model, cfg, scenario.clone(), map);
    let q = node.robot.model().default_pose;
    let cmd = sim::motor::low_cmd_holding(&q, 20.0, 0.5);
    World { node, cmd }
}

/// Steps `w` for `seconds` of simulated time; returns per-step wall times (ns) and the wall time.
fn run_world(w: &mut World, seconds: f64) -> (Vec<u64>, f64) {
    let dt = w.node.robot.config().dt_s;
    let steps = (seconds / dt).round() as usize;
    let mut times = Vec::with_capacity(steps);
    let start = Instant::now();
    for _ in 0..steps {
        let t0 = Instant::now();
        w.node.handle_command(&w.cmd);
        let out = w.node.step();
        std::hint::black_box(&out.low_state);
        times.push(t0.elapsed().as_nanos() as u64);
    }
    (times, start.elapsed().as_secs_f64())
}

fn percentile(sorted: &[u64], p: f64) -> f64 {
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1] as f64 / 1e3
}

fn run(cli: Cli) -> Result<()> {
    if cli.seconds.is_nan() || cli.seconds <= 0.0 || cli.threads == 0 {
        bail!("--seconds must be positive and --threads at least 1");
    }
    let mut cfg: SimConfig = ipc_runtime::config::load(&cli.config)?;
    if let Some(u) = &cli.urdf {
        cfg.robot_urdf = u.clone();
    }
    let model = RobotModel::from_urdf_file(&cfg.robot_urdf)?;
    let scenario = match &cfg.scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::empty(),
    };
    let map = scenario
        .map_path()
        .map(|p| OccupancyMap::load(&p))
        .transpose()?;
    println!(
        "sim-bench: {} ({:.2} kg), scenario {}, physics dt {} s with {} solver iterations, lidar {} beams at {} Hz, {} s per run",
        model.source.display(),
        model.total_mass_kg(),
        scenario.name,
        cfg.physics.dt_s,
        cfg.physics.solver_iterations,
        cfg.lidar.beams,
        cfg.lidar.rate_hz,
        cli.seconds
    );

    let mut baseline = world(&model, &cfg, &scenario, map.as_ref(), false);
    let (mut base_times, _) = run_world(&mut baseline, cli.seconds.min(5.0));
    base_times.sort_unstable();
    let mut with_lidar = world(&model, &cfg, &scenario, map.as_ref(), true);
    let (mut times, wall) = run_world(&mut with_lidar, cli.seconds);
    let rtf1 = cli.seconds / wall;
    let stood = {
        let b = with_lidar.node.robot.base();
        b.position_m.z > 0.15 && !with_lidar.node.robot.non_foot_contact()
    };
    let mut sorted = times.clone();
    sorted.sort_unstable();
    times.clear();
    println!(
        "step without lidar   median {:>7.1} us  p99 {:>7.1} us",
        percentile(&base_times, 50.0),
        percentile(&base_times, 99.0)
    );
    println!(
        "step with lidar      median {:>7.1} us  p99 {:>7.1} us  (ratio to without: median {:.2}, p99 {:.2})",
        percentile(&sorted, 50.0),
        percentile(&sorted, 99.0),
        percentile(&sorted, 50.0) / percentile(&base_times, 50.0),
        percentile(&sorted, 99.0) / percentile(&base_times, 99.0)
    );
    println!(
        "one world, one core: {:.1} simulated s in {:.2} wall s = {rtf1:.1}x real time",
        cli.seconds, wall
    );

    let start = Instant::now();
    let handles: Vec<_> = (0..cli.threads)
        .map(|_| {
            let (model, cfg, scenario, map) =
                (model.clone(), cfg.clone(), scenario.clone(), map.clone());
            let seconds = cli.seconds;
            std::thread::spawn(move || {
                let mut w = world(&model, &cfg, &scenario, map.as_ref(), true);
                run_world(&mut w, seconds).1
            })
        })
        .collect();
    for h in handles {
        h.join().ok().context("a benchmark thread panicked")?;
    }
    let wall_n = start.elapsed().as_secs_f64();
    let rtf_n = cli.seconds * cli.threads as f64 / wall_n;
    println!(
        "{} worlds, one per thread: {:.1} simulated s in {:.2} wall s = {rtf_n:.1}x real time in total",
        cli.threads,
        cli.seconds * cli.threads as f64,
        wall_n
    );
    if !stood {
        println!("sim-bench: the robot FELL (trunk below 0.15 m or a non-foot part on the ground): figures are for a fallen robot");
    }
    println!(
        "sim-bench realtime_factor_1core={rtf1:.1} realtime_factor_{}threads={rtf_n:.1}",
        cli.threads
    );
    Ok(())
}
