//! `eval`: in-process evaluations on the simulation.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use eval::localisation::{percentile, track, OdometryNoise, Route, Start};
use localisation::AmclConfig;
use occupancy_map::OccupancyMap;

/// Evaluations that drive the stack's libraries in-process, as fast as the CPU allows.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Time of one model-based controller step while walking (median, p99), with the physics
    /// step of the same walk as the baseline.
    LocomotionBench,
    /// The paper's force-tolerance protocol: 0.5 m/s forward for 5 s, one push per trial
    /// (25 to 100 N, random horizontal direction, 0.25 to 0.5 s, starting 1 to 2 s in).
    ForceTolerance {
        #[arg(long, default_value_t = 1000)]
        trials: usize,
        /// The first evaluation seed (evaluations refuse training seeds: sim::seeds).
        #[arg(long, default_value_t = sim::seeds::EVALUATION.start)]
        seed: u64,
        /// Worlds run in parallel, one per thread.
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Folder for the CSV and the plot.
        #[arg(long, default_value = "eval-results")]
        output: PathBuf,
        /// Also evaluate a learned policy: NAME=FILE[,FORCE], FILE a .safetensors with
        /// `actor.*` and `velocity_estimator.*` (what `train policy` writes), FORCE the force
        /// estimator it reads (the co-trained `force_estimator.safetensors`; without it the
        /// policy reads zero force: the paper's `learned-no-est`). Repeatable, e.g.
        /// `--learned learned-no-est=runs/A/policy.safetensors --learned
        /// learned=runs/B/policy.safetensors,runs/B/force_estimator.safetensors`.
        #[arg(long, value_name = "NAME=FILE[,FORCE]")]
        learned: Vec<String>,
        /// The --learned rows: the policy alone (`off`, the paper's controller), inside the
        /// tracking trim as `locomotion --controller learned` runs it (`on`, rows named
        /// NAME+trim), or both.
        #[arg(long, value_enum, default_value_t = TrimRows::Off)]
        tracking_trim: TrimRows,
        /// Leave out the model-based controller.
        #[arg(long)]
        no_model_based: bool,
        /// The simulated robot: `ideal` (the paper comparison's, and what the shipped
        /// controllers were tuned on) or a harder one (docs/robustness.md, "Conditions").
        #[arg(long, value_enum, default_value_t = sim::Condition::Ideal)]
        condition: sim::Condition,
        /// The disturbance: the paper's push, or a held-out kind (`handle`, `turning`,
        /// `double`; see `eval robustness --help`).
        #[arg(long, value_enum, default_value_t = eval::force_tolerance::PushKind::Paper)]
        pushes: eval::force_tolerance::PushKind,
    },
    /// Controllers x simulation conditions x push kinds, `--trials` trials a cell: the
    /// paper's push and three held out (`handle`: a leash pull at the handle with an upward
    /// component; `turning`: the paper's push while turning or walking sideways; `double`:
    /// two pushes in quick succession), on the ideal robot and the harder ones
    /// (docs/robustness.md, "Conditions"). Per cell both fall criteria (`fell_contact`: a
    /// non-foot part touched the ground; `fell_tilt`: the authors' health check, roll > 0.4
    /// rad, pitch > 0.2 rad or height > 0.35 m), 95% Wilson intervals, drift and peak roll and
    /// pitch. Writes robustness.csv, robustness.md and a heat map robustness.svg, rewritten
    /// after every cell, and ends each cell with `robustness controller=NAME condition=COND
    /// pushes=KIND trials=N fell_contact=X fell_tilt=Y ci95=LO..HI drift_mean=M`.
    Robustness {
        #[arg(long, default_value_t = 200)]
        trials: usize,
        /// The first evaluation seed; every cell meets the same trial seeds.
        #[arg(long, default_value_t = sim::seeds::EVALUATION.start)]
        seed: u64,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Controllers (default: all): `mpc` (model-based), `learned` (the policy reading
        /// its co-trained force estimate), `learned-no-est` (the policy trained on zero force).
        #[arg(long, value_delimiter = ',', value_enum)]
        controllers: Vec<RobustnessController>,
        /// Conditions (default: all).
        #[arg(long, value_delimiter = ',', value_enum)]
        conditions: Vec<sim::Condition>,
        /// Push kinds (default: all).
        #[arg(long, value_delimiter = ',', value_enum)]
        pushes: Vec<eval::force_tolerance::PushKind>,
        /// The `learned` policy.
        #[arg(long, default_value = "config/models/policy.safetensors")]
        policy: PathBuf,
        /// Its force estimator. Default: the one its manifest names (co-trained with it; any
        /// other is refused).
        #[arg(long)]
        policy_force: Option<PathBuf>,
        /// The `learned-no-est` policy.
        #[arg(long, default_value = "config/models/policy-no-est.safetensors")]
        policy_no_est: PathBuf,
        /// Folder for the CSV, the table and the heat map.
        #[arg(long, default_value = "eval-results")]
        output: PathBuf,
        /// Run nothing: read every cell CSV in this folder (cells run apart, as
        /// docs/results/robustness-1000/run.sh does) and write the one table, heat map and
        /// CSV of them all to `--output`.
        #[arg(long)]
        report_from: Option<PathBuf>,
    },
    /// The reliability drill on the real stack: the README's main command (the supervisor
    /// and every process, in real time) walks the demo again and again for `--minutes`, one
    /// supervisor run per walk on one iceoryx2 prefix, while a seeded schedule hits random
    /// services at random moments (every `--every-s` on average: SIGKILL half the time,
    /// SIGTERM a quarter, SIGSTOP for 0.3 to 5 s then SIGCONT a quarter). The simulation (the
    /// robot) and the referee (the judge) are never hit. Reports per walk, from outside the
    /// stack: falls (sim/truth), restarts (new pids), the longest silence of robot/low_cmd at
    /// the robot, every recorded publisher's sequence read back from the MCAP files (a gap is
    /// lost unless the recorder itself was dead or stopped), and each service's memory growth
    /// (/proc). Writes chaos.csv, faults.csv, the walks' logs and a memory table into
    /// --output, and ends with `chaos minutes=N kills=K walks=W falls=F lost_sequences=L
    /// rss_growth_mb=M hangs=H`. Needs the release binaries (cargo build --release
    /// --workspace --bins); run it from the repository root.
    Chaos {
        #[arg(long, default_value_t = 30.0)]
        minutes: f64,
        /// The fault schedule's seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Mean seconds between faults (uniform in 0.5 to 1.5 times this). With six targets
        /// each service is hit about once a minute at the default; at 5 s some service
        /// meets six exits within a minute now and then, and the supervisor gives up on it
        /// as a crash loop (`max_restarts`, as configured).
        #[arg(long, default_value_t = 10.0)]
        every_s: f64,
        /// The services hit (comma-separated; names as the config's binaries).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "record,locomotion,force-estimator,localisation,planner,intent"
        )]
        targets: Vec<String>,
        /// The stack config the walks run.
        #[arg(long, default_value = "config/sim.toml")]
        config: PathBuf,
        /// A walk that has not ended after this long is interrupted (and counted as not
        /// reached).
        #[arg(long, default_value_t = 300.0)]
        walk_timeout_s: f64,
        /// Keep the walks' recordings (else each is deleted once audited; about 20 MB a walk).
        #[arg(long)]
        keep_recordings: bool,
        #[arg(long, default_value = "eval-results/chaos")]
        output: PathBuf,
    },
    /// Two `force-tolerance` CSVs of the same trials (one --seed and --trials), compared trial
    /// by trial: the trials each controller fell in alone, McNemar's exact two-sided p-value
    /// on them, and the share that fell per push-force bin. Rows a few hundredths apart over
    /// 1,000 trials can be chance or not; this says which.
    Paired {
        /// The first controller's CSV (eval-results/force-tolerance-NAME.csv).
        a: PathBuf,
        /// The second's.
        b: PathBuf,
        /// Push-force bins in the table.
        #[arg(long, default_value_t = 3)]
        bins: usize,
    },
    /// Tug detection in the simulation: (a) the paper's protocol (0.5 m/s forward, one push
    /// per trial starting 2 to 3 s in, 0.25 to 0.5 s long, Fx uniform in +-50 N, |Fy| at
    /// 25, 30, ..., 60 N) and (b) a participant protocol (a LEFT tug in the first half of a
    /// 10 s walk, a RIGHT one in the second, "expert" and "beginner" profiles), for the
    /// force estimator and the raw lateral accelerometer. Prints tables, writes a CSV and
    /// an SVG plot, and ends with `tug-detection controller=C method=NAME fy=N accuracy=A fpr=F` lines.
    TugDetection {
        /// Trials per force level (and per participant profile).
        #[arg(long, default_value_t = 1000)]
        trials: usize,
        /// The force estimator's weights. Default: with --learned, the estimator its manifest
        /// names (co-trained with it; any other is refused unless --learned-no-force), else
        /// config/models/force_estimator.safetensors (the model-based controller's gait).
        #[arg(long)]
        weights: Option<PathBuf>,
        /// The detector's delta on the force estimate (m/s).
        #[arg(long, default_value_t = 0.25)]
        delta: f32,
        /// The stack's config, whose `[tug]` detector is the one reported as
        /// force-estimator-tuned (what the intent process runs).
        #[arg(long, default_value = "config/intent.toml")]
        intent: PathBuf,
        /// The detector's delta on the lateral accelerometer (m/s^2).
        #[arg(long, default_value_t = 2.0)]
        accel_delta: f32,
        /// Only these |Fy| levels (N); default 25 to 60 in steps of 5.
        #[arg(long, value_delimiter = ',')]
        levels: Vec<f64>,
        /// The first evaluation seed (evaluations refuse training seeds: sim::seeds).
        #[arg(long, default_value_t = sim::seeds::EVALUATION.start)]
        seed: u64,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Walk tuning seeds instead (the training range of sim::seeds, with an explicit
        /// --seed): for choosing the detector's settings (--intent's `[tug]`) on trials no evaluation judges. Refuses evaluation seeds; its
        /// figures are not results.
        #[arg(long)]
        tuning: bool,
        /// Folder for the CSV and the plot.
        #[arg(long, default_value = "eval-results")]
        output: PathBuf,
        /// Walk with a learned controller instead of the model-based one: a `train policy`
        /// policy.safetensors. It reads the estimate of its co-trained estimator (the
        /// paper's `learned`: its manifest names it, the default --weights), or zero force
        /// with --learned-no-force (`learned-no-est`).
        #[arg(long)]
        learned: Option<PathBuf>,
        /// With --learned: the policy reads zero force (the paper's `learned-no-est`); the
        /// detectors still read --weights' estimate.
        #[arg(long, requires = "learned")]
        learned_no_force: bool,
        /// With --learned: the policy inside the tracking trim, as `locomotion --controller
        /// learned` runs it (the controller is then named NAME+trim).
        #[arg(long, requires = "learned")]
        tracking_trim: bool,
        /// The simulated robot: `ideal` (what the force estimator was trained on),
        /// `actuator` (the realistic motors), `motor-weak`.
        #[arg(long, value_enum, default_value_t = sim::Condition::Ideal)]
        condition: sim::Condition,
        /// The speed cues instead of the tugs: pulls back (slow 15 to 30 N, stop 40 to 60 N)
        /// while walking 0.5 m/s, pushes forward (resume, 20 to 40 N) while standing, firm
        /// pulls while turning, and walks without cues, through the intent node with
        /// --intent's `[tug]` and `[cue]`; ends with `cue-detection cue=C fx=N protocol=P
        /// accuracy=A fpr=F` lines (`--trials` per protocol; --levels does not apply).
        #[arg(long)]
        cues: bool,
        /// With --cues --tuning: after the trials, score a grid of `[cue]` settings (hold 5
        /// and 10 samples, slow_below 0.15 to 0.25, stop_below 0.25 to 0.36,
        /// blind_after_start 25 to 75 samples, lateral_ratio 0.5 to 1.0) on the same
        /// estimates and print the best ten by cues missed (stops twice) plus false positives.
        #[arg(long, requires = "cues")]
        sweep: bool,
    },
    /// The tug detector's settings chosen on recorded tuning walks (`eval demo --tuning
    /// --signals DIR`): every combination of the lists run over each walk's estimate, scored
    /// against the tugs the person gave (a hit: the tug's side, peaking within the tug or
    /// the second after it; anything else is false). Prints the best settings and the
    /// `--intent` config's own, writes every row to OUTPUT/tug-sweep.csv, and ends with
    /// `tug-sweep walks=N tugs=T best delta=D min_peak=P refractory=R subtract_median=B
    /// hits=H false=F clean=C`. Refuses walks on evaluation seeds.
    TugSweep {
        /// The folder of walk-SEED.csv files.
        signals: PathBuf,
        /// The settings not swept (lookahead, window, recent, every, first_peak), and the
        /// row to compare with: this config's `[tug]`.
        #[arg(long, default_value = "config/intent.toml")]
        intent: PathBuf,
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "0.25,0.3,0.35,0.4,0.45,0.5"
        )]
        deltas: Vec<f32>,
        #[arg(long, value_delimiter = ',', default_value = "0.2,0.25,0.3,0.35,0.4")]
        min_peaks: Vec<f32>,
        /// In samples (50 Hz).
        #[arg(long, value_delimiter = ',', default_value = "50,75,100")]
        refractories: Vec<usize>,
        #[arg(long, value_delimiter = ',', default_value = "false,true")]
        subtract_median: Vec<bool>,
        /// Rows printed.
        #[arg(long, default_value_t = 10)]
        top: usize,
        #[arg(long, default_value = "eval-results")]
        output: PathBuf,
    },
    /// The tug detector over a recorded signal (a CSV: one value per line, or --column NAME
    /// with a header line), at the detector's rates unless overridden. Prints one line per
    /// tug: `tug sample=I side=LEFT|RIGHT peak=V`, I the peak's index among the values.
    TugSignal {
        file: PathBuf,
        /// The column to read, named in the first line.
        #[arg(long)]
        column: Option<String>,
        /// How far the signal must come back from an extremum (signal units).
        #[arg(long, default_value_t = 0.25)]
        delta: f32,
        /// Samples after a candidate that must stay on its far side.
        #[arg(long, default_value_t = 1)]
        lookahead: usize,
        /// Samples each query looks at.
        #[arg(long, default_value_t = 200)]
        window: usize,
        /// A peak within this many newest samples is a tug.
        #[arg(long, default_value_t = 50)]
        recent: usize,
        /// Query every this many samples.
        #[arg(long, default_value_t = 25)]
        every: usize,
        /// Samples after a tug in which no other tug is reported (0: the paper's detector).
        #[arg(long, default_value_t = 0)]
        refractory: usize,
        /// Peaks smaller than this in magnitude are not tugs (0: the paper's detector).
        #[arg(long, default_value_t = 0.0)]
        min_peak: f32,
        /// Report the earliest new peak of a query, not the strongest.
        #[arg(long)]
        first_peak: bool,
        /// Judge peaks against the window's median, not zero.
        #[arg(long)]
        subtract_median: bool,
    },
    /// Time of one AMCL update at 500, 2000 and 10000 particles with 60 and 360 beams, on a
    /// hallway scan (median, p99, and the ratio to 500 particles x 60 beams).
    LocalisationBench {
        #[arg(long, default_value = "maps/hallway.yaml")]
        map: PathBuf,
        /// Updates per configuration.
        #[arg(long, default_value_t = 200)]
        updates: usize,
    },
    /// AMCL on a map: routes through its free space with the simulation's lidar and noisy
    /// odometry; tracking error from a known start, convergence from an unknown one.
    /// The blindfolded walk, headless and faster than real time: every process of the stack
    /// in lockstep through its library (the simulation with the person on the leash, who tugs
    /// at the turns of their route; locomotion; the force estimator; intent; AMCL; the
    /// planner), judged by the `demo` process's referee. Runs variants of the scenario (start,
    /// obstacle positions, tug strength and timing, and in half of them which decision points
    /// turn) and ends with `demo runs=N reached=R falls=F collisions=C tugs_given=G
    /// tugs_detected=D wrong_turns=W late_turns=L` (L: turns taken on a tug that came after
    /// the guide had chosen straight on at the point).
    Demo {
        #[arg(long, default_value_t = 20)]
        runs: usize,
        /// The simulation's config; its scenario is walked (or --scenario's).
        #[arg(long, default_value = "config/sim/sim.toml")]
        sim_config: PathBuf,
        /// Walk this scenario instead of the sim config's.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Walk on this map_server map instead of the scenario's: each walk drawn from its
        /// decision points (`NAME.decisions.yaml` beside it), as `eval navigation` draws its
        /// routes (a start before a point, one to three turns for the person to tug, boxes
        /// beside some legs, a goal at the end); the scenario gives the person on the leash.
        #[arg(long)]
        map: Option<PathBuf>,
        /// Give the handler on the leash a body (shoulders 0.45 m wide) that walls, boxes and
        /// the people standing stop (the scenario's `person.body_radius_m`); their clearance is
        /// measured with the shoulders' width either way.
        #[arg(long)]
        handler_body: bool,
        /// Walk the scenario as written (only the sensor noise differs between runs).
        #[arg(long)]
        as_written: bool,
        #[arg(long, default_value = "config/planner.toml")]
        planner: PathBuf,
        #[arg(long, default_value = "config/intent.toml")]
        intent: PathBuf,
        #[arg(long, default_value = "config/localisation.toml")]
        localisation: PathBuf,
        /// The force estimator (the tug detector's, and the learned policy's input). Default:
        /// with --learned, the estimator the policy's manifest names (co-trained with it; any
        /// other is refused), else config/models/force_estimator.safetensors.
        #[arg(long)]
        weights: Option<PathBuf>,
        /// The first evaluation seed (evaluations refuse training seeds: sim::seeds).
        #[arg(long, default_value_t = sim::seeds::EVALUATION.start)]
        seed: u64,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Simulated seconds before a walk counts as not arrived.
        #[arg(long, default_value_t = 300.0)]
        limit_s: f64,
        /// Print every walk's events (use with --runs 1 or --threads 1).
        #[arg(long)]
        trace: bool,
        /// Walk tuning seeds instead (the training range of sim::seeds, with an explicit
        /// --seed): for choosing a controller's gains or the detector's settings on walks no
        /// evaluation judges. Refuses evaluation seeds; its figures are not results.
        #[arg(long)]
        tuning: bool,
        /// Folder for the CSV.
        #[arg(long, default_value = "eval-results")]
        output: PathBuf,
        /// Walk with a learned controller instead of the model-based one: a `train policy`
        /// policy.safetensors, inside the tracking trim as `locomotion --controller learned`
        /// runs it. It and the tug detector read the estimate of its co-trained estimator
        /// (its manifest names it; --weights may only name the same).
        #[arg(long)]
        learned: Option<PathBuf>,
        /// With --learned: the policy alone, without the tracking trim.
        #[arg(long, requires = "learned")]
        no_tracking_trim: bool,
        /// Walk on this simulation condition (each run drawing its own robot where the
        /// condition draws) instead of the sim config's physics, `[actuator]` and
        /// `[sensor_errors]`.
        #[arg(long, value_enum)]
        condition: Option<sim::Condition>,
        /// Write each walk's tug signal (the estimate beside the person's tugs) into this
        /// folder as walk-SEED.csv, for `eval tug-sweep`.
        #[arg(long)]
        signals: Option<PathBuf>,
    },
    /// Guided walks on the hallway: the simulated A1 under the model-based controller, the
    /// planner on the simulation's scans, the guide choosing goals from a scripted person's
    /// tugs at the decision points, boxes the map does not show in the corridors (true pose,
    /// no AMCL). Reports success, collisions, least clearance, time to goal and planner cycle
    /// time; ends with `navigation routes=N success=S collisions=C min_clearance_m=X
    /// cycle_ms_p99=Y`.
    Navigation {
        /// Any map_server map with its decision points beside it (`NAME.decisions.yaml`).
        #[arg(long, default_value = "maps/hallway.yaml")]
        map: PathBuf,
        #[arg(long, default_value_t = 50)]
        routes: usize,
        /// Decision points per route (a route ends earlier at a dead end or a room).
        #[arg(long, default_value_t = 3)]
        decisions: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// The planner's settings.
        #[arg(long, default_value = "config/planner.toml")]
        planner: PathBuf,
        /// Folder for the CSV.
        #[arg(long, default_value = "eval-results")]
        output: PathBuf,
        /// Print each walk as it goes: pose, command and planner status four times a second,
        /// every goal and tug (use with --routes 1 --seed S to look at one route).
        #[arg(long)]
        trace: bool,
        /// Localise with AMCL (the settings of this file, as the stack runs it) instead of
        /// driving on the true pose.
        #[arg(long, value_name = "LOCALISATION_TOML", num_args = 0..=1, default_missing_value = "config/localisation.toml")]
        amcl: Option<PathBuf>,
        /// Tugs through the leash, as in the stack: a person follows on it and yanks it sideways
        /// on entering each decision point where the route turns; the force estimator and the
        /// tug detector (config/intent.toml's [tug]) must find the tug for the guide to turn.
        #[arg(long)]
        leash_tugs: bool,
        /// With --leash-tugs: tug strength range, N.
        #[arg(long, num_args = 2, value_names = ["MIN", "MAX"], default_values_t = [40.0, 50.0])]
        tug_force_n: Vec<f64>,
        /// Give the handler on the leash a body (shoulders 0.45 m wide) that walls and boxes
        /// stop; without it they are a point that passes through walls. Their clearance is
        /// measured with the shoulders' width either way.
        #[arg(long)]
        handler_body: bool,
    },
    Localisation {
        /// Any map_server YAML.
        #[arg(long, default_value = "maps/hallway.yaml")]
        map: PathBuf,
        /// Routes per start condition.
        #[arg(long, default_value_t = 5)]
        routes: u64,
        /// Length of each route.
        #[arg(long, default_value_t = 100.0)]
        route_m: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Most particles (the filter adapts between 500 and this).
        #[arg(long, default_value_t = 5000)]
        max_particles: usize,
        /// Beams the sensor model uses per scan.
        #[arg(long, default_value_t = 60)]
        beams: usize,
        /// Standard deviation of the likelihood field.
        #[arg(long, default_value_t = 0.2)]
        sigma_hit_m: f64,
        /// Combine beams as a product tempered to this many independent beams.
        #[arg(long, default_value_t = 10.0, conflicts_with = "ros_weighting")]
        independent_beams: f64,
        /// Combine beams as ROS AMCL does, 1 + sum(p^3), for comparison.
        #[arg(long)]
        ros_weighting: bool,
        /// Skip the known-start routes.
        #[arg(long)]
        global_only: bool,
    },
}

/// The controllers `eval robustness` knows by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum RobustnessController {
    Mpc,
    Learned,
    LearnedNoEst,
}

impl RobustnessController {
    fn name(self) -> &'static str {
        match self {
            RobustnessController::Mpc => "mpc",
            RobustnessController::Learned => "learned",
            RobustnessController::LearnedNoEst => "learned-no-est",
        }
    }
}

/// The seed check of an evaluation that can also run as a tuning run (`--tuning`): evaluation
/// seeds only, or with `tuning` training seeds only, said on the way in.
fn check_seeds(what: &str, tuning: bool, seed: u64, trials: usize) -> anyhow::Result<()> {
    if tuning {
        sim::seeds::check_tuning(seed, trials)?;
        println!("eval {what} --tuning: on tuning seeds; not an evaluation figure");
    } else {
        sim::seeds::check_evaluation(seed, trials)?;
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("eval: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run_chaos(opts: eval::chaos::ChaosOptions) -> Result<()> {
    for t in &opts.targets {
        anyhow::ensure!(
            !matches!(t.as_str(), "sim" | "demo" | "supervisor"),
            "--targets {t}: the simulation is the robot and the referee the judge; neither is a target"
        );
    }
    anyhow::ensure!(
        opts.minutes > 0.0 && opts.mean_interval_s > 0.0,
        "--minutes and --every-s must be positive"
    );
    std::fs::create_dir_all(&opts.output)
        .with_context(|| format!("creating {}", opts.output.display()))?;
    eprintln!(
        "chaos: {:.0} min of walks on prefix {}, a fault every {:.1} s on average among {}; logs in {}",
        opts.minutes,
        opts.prefix,
        opts.mean_interval_s,
        opts.targets.join(", "),
        opts.output.display()
    );
    let start = std::time::Instant::now();
    let report = eval::chaos::run(&opts, |line| {
        eprintln!("[{:>6.1} min] {line}", start.elapsed().as_secs_f64() / 60.0)
    })
    .map_err(anyhow::Error::msg)?;
    let files = eval::chaos::write_report(&report, &opts.output).map_err(anyhow::Error::msg)?;
    println!("{}", eval::chaos::memory_table(&report));
    for f in files {
        println!("wrote {}", f.display());
    }
    if !report.leftovers.is_empty() {
        println!("left behind under the prefix after the last stop:");
        for f in &report.leftovers {
            println!("  {}", f.display());
        }
    }
    println!("{}", report.summary_line());
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Paired { a, b, bins } => {
            let read = |p: &Path| -> Result<Vec<eval::paired::TrialRow>> {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("reading {}", p.display()))?;
                eval::paired::parse_csv(&text).with_context(|| format!("{}", p.display()))
            };
            let name = |p: &Path| {
                let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned());
                let stem = stem.unwrap_or_else(|| p.display().to_string());
                stem.strip_prefix("force-tolerance-")
                    .map(str::to_string)
                    .unwrap_or(stem)
            };
            let (rows_a, rows_b) = (read(&a)?, read(&b)?);
            let paired = eval::paired::compare(&rows_a, &rows_b, bins)
                .with_context(|| format!("{} against {}", a.display(), b.display()))?;
            println!("{}", eval::paired::report(&paired, &name(&a), &name(&b)));
        }
        Command::Chaos {
            minutes,
            seed,
            every_s,
            targets,
            config,
            walk_timeout_s,
            keep_recordings,
            output,
        } => run_chaos(eval::chaos::ChaosOptions {
            minutes,
            seed,
            config,
            output,
            mean_interval_s: every_s,
            targets,
            walk_timeout_s,
            keep_recordings,
            prefix: format!("se_chaos{}_", std::process::id()),
            bin_dir: std::env::current_exe()?
                .parent()
                .context("the eval binary's folder")?
                .to_path_buf(),
        })?,
        Command::LocomotionBench => {
            let ((c50, c99), (p50, p99)) = eval::force_tolerance::bench_controller_step();
            println!("model-based controller step: median {c50:.1} us, p99 {c99:.1} us");
            println!("physics step (baseline):      median {p50:.1} us, p99 {p99:.1} us");
            println!(
                "ratio controller/physics: median {:.2}, p99 {:.2}",
                c50 / p50,
                c99 / p99
            );
            let (m50, m99) = eval::force_tolerance::bench_policy_step();
            println!("learned policy step (48-512-256-128-12 + 42-128-128-3, untrained weights): median {m50:.1} us, p99 {m99:.1} us");
            println!(
                "ratio policy/physics: median {:.2}, p99 {:.2}",
                m50 / p50,
                m99 / p99
            );
        }
        Command::Demo {
            map: map_arg,
            handler_body,
            runs,
            sim_config,
            scenario,
            as_written,
            planner,
            intent,
            localisation,
            weights,
            seed,
            threads,
            limit_s,
            trace,
            tuning,
            output,
            learned,
            no_tracking_trim,
            condition,
            signals,
        } => {
            anyhow::ensure!(
                runs > 0 && threads > 0,
                "--runs and --threads must be at least 1"
            );
            check_seeds("demo", tuning, seed, runs)?;
            let sim: sim::config::SimConfig = ipc_runtime::config::load(&sim_config)?;
            match condition {
                Some(c) => println!(
                    "eval demo: the `{}` simulation ({})",
                    c.name(),
                    c.describe()
                ),
                None => println!(
                    "eval demo: {}'s simulation ({} motors, {} sensors)",
                    sim_config.display(),
                    if sim.actuator.ideal {
                        "ideal"
                    } else {
                        "realistic"
                    },
                    if sim.sensor_errors.ideal {
                        "ideal"
                    } else {
                        "realistic"
                    }
                ),
            }
            let scenario_path = scenario
                .or_else(|| sim.scenario.clone())
                .with_context(|| format!("{}: no scenario", sim_config.display()))?;
            let mut base = sim::scenario::Scenario::load(&scenario_path)?;
            if handler_body {
                base.person.body_radius_m = sim::leash::HANDLER_HALF_WIDTH_M;
            }
            anyhow::ensure!(
                !(as_written && map_arg.is_some()),
                "--as-written walks the scenario's own map: leave out --map"
            );
            let (map, decisions) = match &map_arg {
                Some(path) => eval::navigation::load_world(path)?,
                None => {
                    let map_path = base.map_path().with_context(|| {
                        format!("{}: the walk needs a map", scenario_path.display())
                    })?;
                    let map = OccupancyMap::load(&map_path)?;
                    let decisions = occupancy_map::decisions::DecisionMap::load(
                        &base.decisions_path().unwrap_or_else(|| {
                            occupancy_map::decisions::DecisionMap::path_beside(&map_path)
                        }),
                        &map,
                    )?;
                    (map, decisions)
                }
            };
            let planner_cfg: planner::config::PlannerConfig = ipc_runtime::config::load(&planner)?;
            let intent_cfg: intent::node::IntentConfig = ipc_runtime::config::load(&intent)?;
            let loc: localisation::config::LocalisationConfig =
                ipc_runtime::config::load(&localisation)?;
            let weights = estimator_for(weights, learned.as_deref(), true)?;
            let bytes = std::fs::read(&weights)
                .with_context(|| format!("reading {}", weights.display()))?;
            let cnn = force_estimator::ForceCnn::from_safetensors(&bytes)
                .with_context(|| weights.display().to_string())?;
            let model = eval::force_tolerance::model();
            let policy = learned
                .as_deref()
                .map(|file| read_policy(file, &model))
                .transpose()?;
            match &learned {
                None => println!("controller: model-based"),
                Some(f) if no_tracking_trim => {
                    println!("controller: learned {} (the policy alone)", f.display())
                }
                Some(f) => println!(
                    "controller: learned {} inside the tracking trim",
                    f.display()
                ),
            }
            let world = eval::demo::DemoWorld {
                learned: policy.as_ref().map(|p| (p, !no_tracking_trim)),
                model: &model,
                map: &map,
                decisions: &decisions,
                sim: &sim,
                planner: &planner_cfg,
                intent: &intent_cfg,
                amcl: &loc.amcl,
                cnn: &cnn,
                trace,
                condition,
                signals: signals.as_deref(),
                model_based: None,
            };
            if let Some(dir) = &signals {
                std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
            }
            let walks = match &map_arg {
                Some(path) => eval::demo::Walks::OnMap(path),
                None if as_written => eval::demo::Walks::AsWritten,
                None => eval::demo::Walks::Variants,
            };
            match &map_arg {
                Some(path) => println!(
                    "eval demo: {runs} walks drawn on {} (routes through its decision points, the person of {}), seed {seed}, {threads} threads",
                    path.display(),
                    scenario_path.display()
                ),
                None => println!(
                    "eval demo: {runs} walks of {} ({}), seed {seed}, {threads} threads",
                    scenario_path.display(),
                    if as_written {
                        "as written"
                    } else {
                        "randomised variants"
                    }
                ),
            }
            let t0 = std::time::Instant::now();
            let results = eval::demo::evaluate(&world, &base, runs, seed, threads, walks, limit_s)?;
            std::fs::create_dir_all(&output)?;
            let csv_path = output.join("demo.csv");
            std::fs::write(&csv_path, eval::demo::csv(&results))
                .with_context(|| csv_path.display().to_string())?;
            let sum = |f: &dyn Fn(&demo::Summary) -> u32| {
                results.iter().map(|r| f(&r.summary)).sum::<u32>()
            };
            let reached = results.iter().filter(|r| r.summary.reached).count();
            let min_clear = results
                .iter()
                .map(|r| r.summary.min_clearance_obstacles_m)
                .fold(f64::INFINITY, f64::min);
            let min_person = results
                .iter()
                .map(|r| r.summary.min_clearance_person_m)
                .filter(|v| v.is_finite())
                .fold(f64::INFINITY, f64::min);
            println!(
                "wrote {}; {:.0} s wall; least clearance {min_clear:.3} m from obstacles, {min_person:.3} m from the standing person; tugs acted on {}, refused {}",
                csv_path.display(),
                t0.elapsed().as_secs_f64(),
                sum(&|s| s.tugs_acted),
                sum(&|s| s.tugs_refused)
            );
            let min_handler = results
                .iter()
                .map(|r| r.summary.min_clearance_handler_m)
                .filter(|v| v.is_finite())
                .fold(f64::INFINITY, f64::min);
            println!(
                "demo runs={runs} reached={reached} falls={} collisions={} tugs_given={} tugs_detected={} wrong_turns={} late_turns={} handler_contacts={} min_clearance_handler_m={min_handler:.3} cues_acted={} cue_blind_share={:.3}",
                sum(&|s| s.falls),
                sum(&|s| s.collisions),
                sum(&|s| s.tugs_given),
                sum(&|s| s.tugs_detected),
                sum(&|s| s.wrong_turns),
                sum(&|s| s.late_turns),
                sum(&|s| s.handler_contacts),
                sum(&|s| s.cues_acted),
                results.iter().map(|r| r.cue_blind_share).sum::<f64>() / results.len().max(1) as f64
            );
        }
        Command::Navigation {
            map: map_path,
            routes,
            decisions,
            seed,
            threads,
            planner,
            output,
            trace,
            amcl,
            leash_tugs,
            tug_force_n,
            handler_body,
        } => {
            use eval::navigation as nav;
            anyhow::ensure!(
                routes > 0 && threads > 0 && decisions > 0,
                "--routes, --threads and --decisions must be at least 1"
            );
            let cfg: planner::config::PlannerConfig = ipc_runtime::config::load(&planner)?;
            let amcl_cfg: Option<localisation::config::LocalisationConfig> = amcl
                .as_ref()
                .map(|p| ipc_runtime::config::load(p))
                .transpose()?;
            let (map, points) = nav::load_world(&map_path)?;
            let model = eval::force_tolerance::model();
            let cnn = if leash_tugs {
                let path = "config/models/force_estimator.safetensors";
                let bytes = std::fs::read(path).with_context(|| format!("reading {path}"))?;
                Some(
                    force_estimator::ForceCnn::from_safetensors(&bytes)
                        .with_context(|| path.to_string())?,
                )
            } else {
                None
            };
            let intent_cfg: intent::node::IntentConfig =
                ipc_runtime::config::load(std::path::Path::new("config/intent.toml"))?;
            anyhow::ensure!(
                tug_force_n[0] > 0.0 && tug_force_n[1] >= tug_force_n[0],
                "--tug-force-n needs 0 < MIN <= MAX"
            );
            let tugs = match &cnn {
                Some(cnn) => nav::TugMode::Leash {
                    cnn,
                    detector: intent_cfg.tug,
                    force_n: (tug_force_n[0], tug_force_n[1]),
                    duration_s: (0.3, 0.5),
                },
                None => nav::TugMode::Direct,
            };
            let world = nav::World {
                model: &model,
                map: &map,
                decisions: &points,
                planner: &cfg,
                trace,
                amcl: amcl_cfg.as_ref().map(|c| &c.amcl),
                tugs,
                handler_body_m: if handler_body {
                    sim::leash::HANDLER_HALF_WIDTH_M
                } else {
                    0.0
                },
            };
            println!(
                "eval navigation: {routes} routes of up to {decisions} decision points on {}, seed {seed}, {}, {}",
                map_path.display(),
                if amcl_cfg.is_some() { "AMCL" } else { "true pose" },
                if leash_tugs {
                    format!("tugs of {}-{} N through the leash", tug_force_n[0], tug_force_n[1])
                } else {
                    "tugs handed to the guide".to_string()
                }
            );
            let t0 = std::time::Instant::now();
            let results = nav::evaluate(&world, routes, decisions, seed, threads);
            std::fs::create_dir_all(&output)
                .with_context(|| format!("creating {}", output.display()))?;
            let csv = output.join("navigation.csv");
            std::fs::write(&csv, nav::csv(&results))?;
            let n = results.len();
            let ok: Vec<_> = results.iter().filter(|r| r.success).collect();
            let collisions = results.iter().filter(|r| r.collided).count();
            let falls = results.iter().filter(|r| r.fell).count();
            let refused: usize = results.iter().map(|r| r.refused_tugs).sum();
            let boxes: usize = results.iter().map(|r| r.plan.boxes.len()).sum();
            let tugs: usize = results
                .iter()
                .map(|r| {
                    r.plan
                        .steps
                        .iter()
                        .filter(|(_, c)| *c != occupancy_map::decisions::Choice::Straight)
                        .count()
                })
                .sum();
            let min_clear = results
                .iter()
                .map(|r| r.min_clearance_m)
                .fold(f64::INFINITY, f64::min);
            let mut times: Vec<f64> = ok.iter().map(|r| r.time_s).collect();
            let mut speeds: Vec<f64> = ok
                .iter()
                .map(|r| r.plan.length_m / r.time_s.max(1e-9))
                .collect();
            let mut cycles: Vec<f64> = results
                .iter()
                .flat_map(|r| r.cycle_s.iter().map(|s| s * 1e3))
                .collect();
            times.sort_by(f64::total_cmp);
            speeds.sort_by(f64::total_cmp);
            cycles.sort_by(f64::total_cmp);
            let success = ok.len() as f64 / n as f64;
            println!(
                "{} of {n} routes reached their end ({:.0} s of wall time); {boxes} boxes and {tugs} tugs on the way; {collisions} collisions, {falls} falls, {refused} tugs refused",
                ok.len(),
                t0.elapsed().as_secs_f64()
            );
            println!(
                "time to goal median {:.1} s (p90 {:.1} s); legs' length over time median {:.2} m/s; least footprint clearance {min_clear:.3} m",
                percentile(&times, 50.0),
                percentile(&times, 90.0),
                percentile(&speeds, 50.0)
            );
            println!(
                "planner cycle (scan merge + step, {} cycles): median {:.2} ms, p99 {:.2} ms, max {:.2} ms",
                cycles.len(),
                percentile(&cycles, 50.0),
                percentile(&cycles, 99.0),
                cycles.last().copied().unwrap_or(0.0)
            );
            if amcl_cfg.is_some() {
                let mut errs: Vec<f64> = results.iter().map(|r| r.max_pose_error_m).collect();
                errs.sort_by(f64::total_cmp);
                println!(
                    "AMCL: largest pose error per route median {:.2} m, p90 {:.2} m, max {:.2} m",
                    percentile(&errs, 50.0),
                    percentile(&errs, 90.0),
                    errs.last().copied().unwrap_or(0.0)
                );
            }
            for r in results.iter().filter(|r| !r.success) {
                println!("  failed: seed {}: {}", r.plan.seed, r.why);
            }
            println!("routes in {}", csv.display());
            if leash_tugs {
                let given: usize = results.iter().map(|r| r.tugs_given).sum();
                let detected: usize = results.iter().map(|r| r.tugs_detected).sum();
                let acted: usize = results.iter().map(|r| r.tugs_acted).sum();
                let wrong: usize = results.iter().map(|r| r.wrong_turns).sum();
                println!(
                    "tugs given={given} detected={detected} acted={acted} refused={refused} wrong_turns={wrong}"
                );
            }
            // The handler's figures exist only with a person on the leash.
            let handler = if leash_tugs {
                let contacts: u32 = results.iter().map(|r| r.handler_contacts).sum();
                let least = results
                    .iter()
                    .map(|r| r.min_clearance_handler_m)
                    .fold(f64::INFINITY, f64::min);
                format!(" handler_contacts={contacts} min_clearance_handler_m={least:.3}")
            } else {
                String::new()
            };
            println!(
                "navigation routes={n} success={success:.3} collisions={collisions} min_clearance_m={min_clear:.3}{handler} cycle_ms_p99={:.2}",
                percentile(&cycles, 99.0)
            );
        }
        Command::ForceTolerance {
            trials,
            seed,
            threads,
            output,
            learned,
            tracking_trim,
            no_model_based,
            condition,
            pushes,
        } => {
            use eval::force_tolerance::{self as ft, MakeController};
            sim::seeds::check_evaluation(seed, trials)?;
            anyhow::ensure!(
                trials > 0 && threads > 0,
                "--trials and --threads must be at least 1"
            );
            let model = ft::model();
            let mut controllers: Vec<(String, Box<MakeController>)> = Vec::new();
            if !no_model_based {
                controllers.push(("mpc".into(), Box::new(ft::model_based)));
            }
            for spec in &learned {
                let (name, files) = spec
                    .split_once('=')
                    .with_context(|| format!("--learned {spec}: expected NAME=FILE[,FORCE]"))?;
                let (file, force_file) = match files.split_once(',') {
                    Some((p, f)) => (p, Some(f)),
                    None => (files, None),
                };
                let policy = read_policy(Path::new(file), &model)?;
                if let Some(f) = force_file {
                    // A policy without a manifest is a hand-made pair: the caller's word.
                    match force_estimator::pairing::check_pair(Path::new(file), Path::new(f)) {
                        Err(e @ force_estimator::pairing::PairingError::NoManifest { .. }) => {
                            println!("--learned {name}: {e}; taking {f} as its estimator")
                        }
                        other => other.with_context(|| format!("--learned {spec}"))?,
                    }
                }
                let cnn = match force_file {
                    Some(f) => {
                        let b =
                            std::fs::read(f).with_context(|| format!("--learned: reading {f}"))?;
                        Some(
                            force_estimator::ForceCnn::from_safetensors(&b)
                                .with_context(|| format!("--learned: {f}"))?,
                        )
                    }
                    None => None,
                };
                if tracking_trim != TrimRows::On {
                    controllers.push((name.to_string(), ft::learned(&policy, cnn.clone(), false)));
                }
                if tracking_trim != TrimRows::Off {
                    controllers.push((format!("{name}+trim"), ft::learned(&policy, cnn, true)));
                }
            }
            anyhow::ensure!(!controllers.is_empty(), "no controller to evaluate");
            println!(
                "eval force-tolerance: {trials} trials on the `{}` simulation ({}), pushes `{}`, seed {seed}",
                condition.name(),
                condition.describe(),
                pushes.name()
            );
            std::fs::create_dir_all(&output)
                .with_context(|| format!("creating {}", output.display()))?;
            let mut rows = Vec::new();
            for (name, make) in &controllers {
                println!("controller {name}:");
                let s = ft::evaluate(trials, seed, threads, condition, pushes, make.as_ref());
                // The paper's push on the ideal simulation keeps the file names older runs
                // and docs use.
                let stem = match (condition, pushes) {
                    (sim::Condition::Ideal, ft::PushKind::Paper) => name.clone(),
                    (c, ft::PushKind::Paper) => format!("{name}-{}", c.name()),
                    (c, k) => format!("{name}-{}-{}", c.name(), k.name()),
                };
                let csv = output.join(format!("force-tolerance-{stem}.csv"));
                std::fs::write(&csv, ft::csv(&s))?;
                let svg = output.join(format!("force-tolerance-{stem}.svg"));
                std::fs::write(&svg, ft::svg(&s, name))?;
                println!(
                    "{:.0} s; trials in {}, plot in {}",
                    s.wall_s,
                    csv.display(),
                    svg.display()
                );
                rows.push((name.clone(), s));
            }
            println!("| controller | proportion fell (contact) | fell (authors' tilt check) | drift (m), trials that stayed up |");
            for (name, s) in &rows {
                println!(
                    "| {name} (ours) | {:.4} | {:.4} | {:.4} +- {:.4} |",
                    s.fell, s.fell_tilt, s.drift_mean, s.drift_sd
                );
            }
            for (name, s) in &rows {
                println!("force-tolerance controller={name} condition={} pushes={} trials={trials} fell={:.4} fell_tilt={:.4} drift_mean={:.4} drift_sd={:.4}", condition.name(), pushes.name(), s.fell, s.fell_tilt, s.drift_mean, s.drift_sd);
            }
        }
        Command::Robustness {
            trials,
            seed,
            threads,
            controllers,
            conditions,
            pushes,
            policy,
            policy_force,
            policy_no_est,
            output,
            report_from,
        } => {
            use eval::force_tolerance::{self as ft, MakeController, PushKind};
            use eval::robustness::{self as rb, Cell};
            if let Some(dir) = report_from {
                let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
                    .with_context(|| format!("reading {}", dir.display()))?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "csv"))
                    .collect();
                files.sort();
                let mut cells: Vec<Cell> = Vec::new();
                for f in &files {
                    let text = std::fs::read_to_string(f)
                        .with_context(|| format!("reading {}", f.display()))?;
                    cells.extend(rb::parse_csv(&f.display().to_string(), &text)?);
                }
                anyhow::ensure!(!cells.is_empty(), "no cell CSV in {}", dir.display());
                let rank = |c: &Cell| {
                    (
                        ["mpc", "learned", "learned-no-est"]
                            .iter()
                            .position(|n| *n == c.controller)
                            .unwrap_or(usize::MAX),
                        sim::Condition::ALL.iter().position(|k| *k == c.condition),
                        PushKind::ALL.iter().position(|k| *k == c.pushes),
                    )
                };
                cells.sort_by_key(rank);
                std::fs::create_dir_all(&output)
                    .with_context(|| format!("creating {}", output.display()))?;
                for (name, text) in [
                    ("robustness.csv", rb::csv(&cells)),
                    ("robustness.md", rb::markdown(&cells)),
                    ("robustness.svg", rb::heat_map_svg(&cells)?),
                ] {
                    let p = output.join(name);
                    std::fs::write(&p, text).with_context(|| p.display().to_string())?;
                }
                for c in &cells {
                    println!("{}", c.line());
                }
                println!("{}", rb::markdown(&cells));
                println!(
                    "{} cells from {} files in {}; table, heat map and CSV in {}",
                    cells.len(),
                    files.len(),
                    dir.display(),
                    output.display()
                );
                return Ok(());
            }
            anyhow::ensure!(
                trials > 0 && threads > 0,
                "--trials and --threads must be at least 1"
            );
            sim::seeds::check_evaluation(seed, trials)?;
            let controllers = if controllers.is_empty() {
                vec![
                    RobustnessController::Mpc,
                    RobustnessController::Learned,
                    RobustnessController::LearnedNoEst,
                ]
            } else {
                controllers
            };
            let conditions = if conditions.is_empty() {
                sim::Condition::ALL.to_vec()
            } else {
                conditions
            };
            let pushes = if pushes.is_empty() {
                PushKind::ALL.to_vec()
            } else {
                pushes
            };
            let model = ft::model();
            let mut makers: Vec<(&str, Box<MakeController>)> = Vec::new();
            for c in &controllers {
                let make: Box<MakeController> = match c {
                    RobustnessController::Mpc => Box::new(ft::model_based),
                    RobustnessController::Learned => {
                        let p = read_policy(&policy, &model)?;
                        let policy_force =
                            estimator_for(policy_force.clone(), Some(&policy), true)?;
                        let bytes = std::fs::read(&policy_force)
                            .with_context(|| format!("reading {}", policy_force.display()))?;
                        let cnn = force_estimator::ForceCnn::from_safetensors(&bytes)
                            .with_context(|| policy_force.display().to_string())?;
                        ft::learned(&p, Some(cnn), false)
                    }
                    RobustnessController::LearnedNoEst => {
                        ft::learned(&read_policy(&policy_no_est, &model)?, None, false)
                    }
                };
                makers.push((c.name(), make));
            }
            std::fs::create_dir_all(&output)
                .with_context(|| format!("creating {}", output.display()))?;
            let n_cells = makers.len() * conditions.len() * pushes.len();
            println!(
                "eval robustness: {} controllers x {} conditions x {} push kinds = {n_cells} cells of {trials} trials, seed {seed}, {threads} threads",
                makers.len(),
                conditions.len(),
                pushes.len()
            );
            for c in &conditions {
                println!("  condition {}: {}", c.name(), c.describe());
            }
            let start = std::time::Instant::now();
            let mut cells: Vec<Cell> = Vec::new();
            let (csv_path, md_path, svg_path) = (
                output.join("robustness.csv"),
                output.join("robustness.md"),
                output.join("robustness.svg"),
            );
            for (name, make) in &makers {
                for &condition in &conditions {
                    for &kind in &pushes {
                        eprintln!(
                            "cell {}/{n_cells}: {name} on {} with {} pushes ({:.0} s so far)",
                            cells.len() + 1,
                            condition.name(),
                            kind.name(),
                            start.elapsed().as_secs_f64()
                        );
                        let s = ft::evaluate(trials, seed, threads, condition, kind, make.as_ref());
                        let cell = Cell::from_summary(name, condition, kind, &s);
                        println!("{}", cell.line());
                        cells.push(cell);
                        std::fs::write(&csv_path, rb::csv(&cells))
                            .with_context(|| csv_path.display().to_string())?;
                        std::fs::write(&md_path, rb::markdown(&cells))
                            .with_context(|| md_path.display().to_string())?;
                        std::fs::write(&svg_path, rb::heat_map_svg(&cells)?)
                            .with_context(|| svg_path.display().to_string())?;
                    }
                }
            }
            println!("{}", rb::markdown(&cells));
            println!(
                "{:.0} s; cells in {}, table in {}, heat map in {}",
                start.elapsed().as_secs_f64(),
                csv_path.display(),
                md_path.display(),
                svg_path.display()
            );
        }
        Command::TugDetection {
            trials,
            weights,
            delta,
            intent,
            accel_delta,
            levels,
            seed,
            threads,
            tuning,
            output,
            learned,
            learned_no_force,
            tracking_trim,
            condition,
            cues,
            sweep,
        } => {
            use eval::tug_detection::{self as td, Which};
            anyhow::ensure!(
                trials > 0 && threads > 0,
                "--trials and --threads must be at least 1"
            );
            let weights = estimator_for(weights, learned.as_deref(), !learned_no_force)?;
            let bytes = std::fs::read(&weights)
                .with_context(|| format!("reading {}", weights.display()))?;
            let cnn = force_estimator::ForceCnn::from_safetensors(&bytes)
                .with_context(|| format!("{}", weights.display()))?;
            let model = eval::force_tolerance::model();
            let (controller, make): (String, Box<eval::force_tolerance::MakeController>) =
                match &learned {
                    None => ("mpc".into(), Box::new(eval::force_tolerance::model_based)),
                    Some(file) => {
                        let policy = read_policy(file, &model)?;
                        let force = (!learned_no_force).then(|| cnn.clone());
                        let name = if learned_no_force {
                            "learned-no-est"
                        } else {
                            "learned"
                        };
                        let name = if tracking_trim {
                            format!("{name}+trim")
                        } else {
                            name.to_string()
                        };
                        (
                            name,
                            eval::force_tolerance::learned(&policy, force, tracking_trim),
                        )
                    }
                };
            let intent_config = ipc_runtime::config::load::<intent::node::IntentConfig>(&intent)?;
            if cues {
                return cue_detection(CueRun {
                    model: &model,
                    cnn: &cnn,
                    make: make.as_ref(),
                    controller: &controller,
                    condition,
                    detectors: (intent_config.tug, intent_config.cue),
                    intent: &intent,
                    trials,
                    seed,
                    tuning,
                    threads,
                    output: &output,
                    sweep,
                });
            }
            let tuned = intent_config.tug;
            let detectors = td::Detectors {
                estimator: intent::TugDetectorConfig::with_delta(delta),
                tuned,
                accelerometer: intent::TugDetectorConfig::with_delta(accel_delta),
            };
            for c in [
                detectors.estimator,
                detectors.tuned,
                detectors.accelerometer,
            ] {
                ipc_runtime::config::check(&c)
                    .map_err(|e| anyhow::anyhow!("detector settings: {e}"))?;
            }
            let levels: Vec<f64> = if levels.is_empty() {
                td::PAPER_ACCURACY.iter().map(|l| l.0).collect()
            } else {
                levels
            };
            check_seeds("tug-detection", tuning, seed, (levels.len() + 2) * trials)?;
            let start = std::time::Instant::now();
            let mut rows: Vec<(String, td::TrialResult)> = Vec::new();
            // (protocol, (accuracy, fpr) per detector, share fallen)
            type Row = (String, [(f64, f64); 3], f64);
            let mut table: Vec<Row> = Vec::new();
            println!("eval tug-detection: controller {controller} on the `{}` simulation, {trials} trials per level; force-estimator: delta {delta}; force-estimator-tuned: {}'s [tug] ({tuned:?}); accelerometer: delta {accel_delta} m/s^2", condition.name(), intent.display());
            let mut run = |name: String, plans: Vec<td::TrialPlan>| {
                let res = td::run_all(
                    &model,
                    condition,
                    &cnn,
                    &plans,
                    detectors,
                    threads,
                    &name,
                    make.as_ref(),
                );
                let scores = Which::ALL.map(|w| td::score(&res, w));
                let fell = res.iter().filter(|r| r.fell).count() as f64 / res.len() as f64;
                println!(
                    "  {name}: {} fell {fell:.3}",
                    Which::ALL
                        .iter()
                        .zip(&scores)
                        .map(|(w, s)| format!("{} {:.3} / {:.3},", w.name(), s.0, s.1))
                        .collect::<Vec<_>>()
                        .join(" ")
                );
                table.push((name.clone(), scores, fell));
                rows.extend(res.into_iter().map(|r| (name.clone(), r)));
            };
            // Trial seeds seed + 1, seed + 2, ...: levels first, then the participants.
            for (li, &fy) in levels.iter().enumerate() {
                let plans = (0..trials)
                    .map(|k| td::paper_trial(seed + 1 + (li * trials + k) as u64, fy))
                    .collect();
                run(format!("{fy:.0}"), plans);
            }
            let first_participant = seed + 1 + (levels.len() * trials) as u64;
            for (pi, p) in [td::EXPERT, td::BEGINNER].iter().enumerate() {
                let plans = (0..trials)
                    .map(|k| td::participant_trial(first_participant + (pi * trials + k) as u64, p))
                    .collect();
                run(p.name.to_string(), plans);
            }
            std::fs::create_dir_all(&output)
                .with_context(|| format!("creating {}", output.display()))?;
            // The ideal simulation keeps the file names older runs and docs use.
            let suffix = match condition {
                sim::Condition::Ideal => String::new(),
                c => format!("-{}", c.name()),
            };
            let csv = output.join(format!("tug-detection{suffix}.csv"));
            std::fs::write(&csv, td::csv(&rows))?;
            let svg = output.join(format!("tug-detection{suffix}.svg"));
            let plot: Vec<td::LevelScores> = table
                .iter()
                .filter_map(|(n, s, _)| n.parse::<f64>().ok().map(|fy| (fy, *s)))
                .collect();
            std::fs::write(&svg, td::svg(&plot))?;
            println!(
                "{:.0} s; trials in {}, plot in {}",
                start.elapsed().as_secs_f64(),
                csv.display(),
                svg.display()
            );
            println!("| abs(Fy) N or participant | paper accuracy (fpr) | force-estimator accuracy / fpr | force-estimator-tuned | accelerometer | fell |");
            println!("|---|---|---|---|---|---|");
            for (name, s, fell) in &table {
                let paper = match name.as_str() {
                    "expert" => "1.00 (0.044); accelerometer 0.20 (0.215)".to_string(),
                    "beginner" => "0.70 (0.050); accelerometer 0.13 (0.191)".to_string(),
                    n => td::PAPER_ACCURACY
                        .iter()
                        .find(|p| n.parse::<f64>().is_ok_and(|fy| (p.0 - fy).abs() < 1e-9))
                        .map(|p| format!("{:.2}", p.1))
                        .unwrap_or_else(|| "-".into()),
                };
                println!(
                    "| {name} | {paper} | {:.3} / {:.3} | {:.3} / {:.3} | {:.3} / {:.3} | {fell:.3} |",
                    s[0].0, s[0].1, s[1].0, s[1].1, s[2].0, s[2].1
                );
            }
            for (k, w) in Which::ALL.iter().enumerate() {
                for (name, s, _) in &table {
                    println!(
                        "tug-detection controller={controller} condition={} method={} fy={name} accuracy={:.3} fpr={:.3}",
                        condition.name(),
                        w.name(),
                        s[k].0,
                        s[k].1
                    );
                }
            }
        }
        Command::TugSweep {
            signals,
            intent,
            deltas,
            min_peaks,
            refractories,
            subtract_median,
            top,
            output,
        } => {
            use eval::tug_sweep as ts;
            let base = ipc_runtime::config::load::<intent::node::IntentConfig>(&intent)?.tug;
            let walks = ts::read_walks(&signals)?;
            let grid = ts::Grid {
                deltas,
                min_peaks,
                refractories,
                subtract_median,
            };
            let settings = grid.settings(base);
            for c in &settings {
                ipc_runtime::config::check(c)
                    .map_err(|e| anyhow::anyhow!("detector settings: {e}"))?;
            }
            let tugs: usize = walks.iter().map(|w| w.tugs.len()).sum();
            println!(
                "eval tug-sweep: {} walks ({tugs} tugs) from {}, {} settings",
                walks.len(),
                signals.display(),
                settings.len()
            );
            let mut ranked: Vec<(intent::TugDetectorConfig, ts::Score)> = eval::run_parallel(
                settings.len(),
                2,
                |k| (settings[k], ts::score(&walks, settings[k])),
                |_, _, _, _| {},
            );
            ts::rank(&mut ranked);
            let shipped = ts::score(&walks, base);
            let row = |name: &str, c: &intent::TugDetectorConfig, s: &ts::Score| {
                println!(
                    "{name:>8}  delta {:.2} min_peak {:.2} refractory {:>3} median {:<5}  hits {}/{} ({:.2})  false {} ({:.2}/min)  errors {}  clean walks {}/{}",
                    c.delta,
                    c.min_peak,
                    c.refractory,
                    c.subtract_median,
                    s.hits,
                    s.tugs,
                    s.hit_rate(),
                    s.false_detections,
                    s.false_per_minute(),
                    s.errors(),
                    s.clean_walks,
                    s.walks
                )
            };
            row(&intent.display().to_string(), &base, &shipped);
            for (k, (c, s)) in ranked.iter().take(top).enumerate() {
                row(&format!("#{}", k + 1), c, s);
            }
            std::fs::create_dir_all(&output)?;
            let path = output.join("tug-sweep.csv");
            std::fs::write(&path, ts::csv(&ranked)).with_context(|| path.display().to_string())?;
            println!("wrote {}", path.display());
            let (c, s) = ranked.first().context("no settings to sweep")?;
            println!(
                "tug-sweep walks={} tugs={tugs} best delta={} min_peak={} refractory={} subtract_median={} hits={} false={} clean={}",
                walks.len(),
                c.delta,
                c.min_peak,
                c.refractory,
                c.subtract_median,
                s.hits,
                s.false_detections,
                s.clean_walks
            );
        }
        Command::TugSignal {
            file,
            column,
            delta,
            lookahead,
            window,
            recent,
            every,
            refractory,
            min_peak,
            first_peak,
            subtract_median,
        } => {
            let config = intent::TugDetectorConfig {
                subtract_median,
                delta,
                lookahead,
                window,
                recent,
                every,
                refractory,
                min_peak,
                first_peak,
            };
            ipc_runtime::config::check(&config)
                .map_err(|e| anyhow::anyhow!("detector settings: {e}"))?;
            let signal = eval::tug_signal::read_signal(&file, column.as_deref())?;
            let tugs = intent::tug::detect_all(&signal, config);
            for t in &tugs {
                println!(
                    "tug sample={} side={} peak={:.4}",
                    t.sample,
                    t.side.name(),
                    t.peak
                );
            }
            let left = tugs.iter().filter(|t| t.side == intent::Side::Left).count();
            println!(
                "tug-signal samples={} tugs={} left={left} right={}",
                signal.len(),
                tugs.len(),
                tugs.len() - left
            );
        }
        Command::LocalisationBench { map, updates } => {
            eval::localisation::bench(&OccupancyMap::load(&map)?, updates)
        }
        Command::Localisation {
            map,
            routes,
            route_m,
            seed,
            max_particles,
            beams,
            sigma_hit_m,
            independent_beams,
            ros_weighting,
            global_only,
        } => {
            let m = OccupancyMap::load(&map)?;
            let name = map
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("map")
                .to_string();
            let mut config = AmclConfig {
                max_particles,
                ..Default::default()
            };
            config.sensor.max_beams = beams;
            config.sensor.sigma_hit_m = sigma_hit_m;
            config.sensor.independent_beams = (!ros_weighting).then_some(independent_beams);
            println!("eval localisation: {} ({} x {} cells of {} m), {routes} routes of {route_m} m per start", map.display(), m.width, m.height, m.resolution_m);
            let (mut errs, mut yaws, mut times, mut particles) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            // The worst route, not only the pooled error: one drifting route in five is what
            // a building with a long corridor does, and a mean hides it.
            let mut worst: Option<(u64, f64, f64)> = None;
            for k in 0..if global_only { 0 } else { routes } {
                let s = seed + k;
                let route = Route::random(&m, s, route_m, None);
                let r = track(
                    &m,
                    &route,
                    config,
                    Start::Known,
                    OdometryNoise::default(),
                    s,
                );
                println!(
                    "  known start, route {k}: {:>5.1} m  rmse {:.3} m  p95 {:.3} m  max {:.3} m  yaw rmse {:.2} deg  particles {}",
                    r.travelled_m, r.rmse_m(), r.p95_m(), r.max_m(), r.yaw_rmse_deg(), r.final_particles
                );
                if worst.is_none_or(|w| r.rmse_m() > w.1) {
                    worst = Some((k, r.rmse_m(), r.max_m()));
                }
                errs.extend(r.position_errors_m.iter().copied());
                yaws.extend(r.yaw_errors_rad.iter().copied());
                times.extend(r.update_times_ms.iter().copied());
                particles.push(r.final_particles as f64);
            }
            let mut converged = Vec::new();
            // A filter that says it has converged on a wrong pose is worse than one that
            // says it does not know: counted apart (after convergence, an RMSE over 0.5 m).
            let mut converged_wrong = 0;
            for k in 0..routes {
                let s = seed + 1000 + k;
                let route = Route::random(&m, s, 40.0, None);
                let r = track(
                    &m,
                    &route,
                    config,
                    Start::Unknown,
                    OdometryNoise::default(),
                    s,
                );
                println!(
                    "  unknown start, route {k}: converged after {} (then rmse {:.3} m)",
                    r.converged_after_m
                        .map(|d| format!("{d:.1} m"))
                        .unwrap_or_else(|| "never (40 m)".into()),
                    r.rmse_m()
                );
                if r.converged_after_m.is_some() && r.rmse_m() > 0.5 {
                    converged_wrong += 1;
                }
                converged.push(r.converged_after_m.unwrap_or(f64::INFINITY));
            }
            let rms =
                |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt();
            let within10 = converged.iter().filter(|d| **d <= 10.0).count();
            println!(
                "global localisation: {within10} of {routes} converged within 10 m; median {:.1} m",
                percentile(&converged, 50.0)
            );
            if let Some((k, rmse, max)) = worst {
                println!("worst known-start route: {k}, rmse {rmse:.3} m, max {max:.3} m");
            }
            let unconverged = converged.iter().filter(|d| !d.is_finite()).count();
            println!(
                "localisation map={name} particles={:.0} rmse_m={:.3} p95_m={:.3} worst_route_rmse_m={:.3} yaw_rmse_deg={:.2} update_ms_median={:.2} update_ms_p99={:.2} global_converged={} global_wrong={converged_wrong} global_never={unconverged}",
                percentile(&particles, 50.0),
                rms(&errs),
                percentile(&errs, 95.0),
                worst.map_or(f64::NAN, |w| w.1),
                rms(&yaws).to_degrees(),
                percentile(&times, 50.0),
                percentile(&times, 99.0),
                converged.len() - unconverged
            );
        }
    }
    Ok(())
}

/// Which rows `force-tolerance --tracking-trim` gives each learned controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum TrimRows {
    Off,
    On,
    Both,
}

/// The force estimator a run reads: with a learned policy that reads the estimate, its own
/// (from its manifest; `weights` must name the same), else `weights` or the model-based
/// walk's (`force_estimator::pairing`).
fn estimator_for(
    weights: Option<PathBuf>,
    learned: Option<&Path>,
    policy_reads_force: bool,
) -> Result<PathBuf> {
    use force_estimator::pairing::{check_pair, policy_estimator, PolicyEstimator};
    let default = || PathBuf::from(force_estimator::pairing::MODEL_BASED_WEIGHTS);
    let Some(policy) = learned.filter(|_| policy_reads_force) else {
        return Ok(weights.unwrap_or_else(default));
    };
    if let Some(w) = weights {
        check_pair(policy, &w)?;
        return Ok(w);
    }
    match policy_estimator(policy)? {
        PolicyEstimator::CoTrained(own) => {
            println!(
                "{}: its co-trained estimator {}",
                policy.display(),
                own.display()
            );
            Ok(own)
        }
        // Trained on zero force, the policy reads none; the detector still needs one.
        PolicyEstimator::None => {
            let w = default();
            println!(
                "{} reads no force; the tug detector reads {} (the model-based walk's)",
                policy.display(),
                w.display()
            );
            Ok(w)
        }
    }
}

/// A `train policy` policy.safetensors for `--learned`, errors naming the file.
fn read_policy(
    file: &Path,
    model: &robot_model::RobotModel,
) -> Result<locomotion::policy::LearnedPolicy> {
    let bytes =
        std::fs::read(file).with_context(|| format!("--learned: reading {}", file.display()))?;
    locomotion::policy::LearnedPolicy::from_safetensors(&bytes, model.default_pose)
        .with_context(|| format!("--learned: {}", file.display()))
}

/// What `eval tug-detection --cues` runs with.
struct CueRun<'a> {
    model: &'a robot_model::RobotModel,
    cnn: &'a force_estimator::ForceCnn,
    make: &'a eval::force_tolerance::MakeController,
    controller: &'a str,
    condition: sim::Condition,
    detectors: (intent::TugDetectorConfig, intent::CueDetectorConfig),
    intent: &'a std::path::Path,
    trials: usize,
    seed: u64,
    tuning: bool,
    threads: usize,
    output: &'a std::path::Path,
    sweep: bool,
}

/// `eval tug-detection --cues`: every cue protocol, `trials` each.
fn cue_detection(r: CueRun) -> Result<()> {
    use eval::cue_detection as cd;
    let protocols = cd::protocols();
    anyhow::ensure!(
        !r.sweep || r.tuning,
        "--sweep chooses settings: run it on tuning seeds (--tuning --seed S), never on the evaluation's"
    );
    check_seeds(
        "tug-detection --cues",
        r.tuning,
        r.seed,
        protocols.len() * r.trials,
    )?;
    let start = std::time::Instant::now();
    println!(
        "eval tug-detection --cues: controller {} on the `{}` simulation, {} trials per protocol; {}'s [tug] and [cue] ({:?})",
        r.controller,
        r.condition.name(),
        r.trials,
        r.intent.display(),
        r.detectors.1
    );
    let mut all = Vec::new();
    let mut lines = Vec::new();
    println!(
        "| protocol | cue | force N | accuracy | fpr | median latency s | turns taken | tugs vetoed | fell (share) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (pi, &p) in protocols.iter().enumerate() {
        let plans: Vec<cd::CuePlan> = (0..r.trials)
            .map(|k| cd::plan(r.seed + 1 + (pi * r.trials + k) as u64, p))
            .collect();
        let cue = p.cue().map_or("none", intent::Cue::name);
        let level = p.force_n().map_or("-".to_string(), |f| format!("{f:.0}"));
        let what = format!("{} {cue} {level}", p.name());
        let res = cd::run_all(
            r.model,
            r.condition,
            r.cnn,
            &plans,
            r.detectors,
            r.threads,
            &what,
            r.make,
        );
        let s = cd::score(&res);
        println!(
            "| {} | {cue} | {level} | {:.3} | {:.3} | {:.2} | {} | {} | {:.3} |",
            p.name(),
            s.accuracy,
            s.fpr,
            s.median_latency_s,
            s.turns_taken,
            s.tugs_vetoed,
            s.fell
        );
        lines.push(match p.force_n() {
            Some(f) => format!(
                "cue-detection cue={cue} fx={f:.0} protocol={} accuracy={:.3} fpr={:.3} median_latency_s={:.2} turns_taken={} tugs_vetoed={}",
                p.name(),
                s.accuracy,
                s.fpr,
                s.median_latency_s,
                s.turns_taken,
                s.tugs_vetoed
            ),
            None => format!(
                "cue-detection cue=none protocol={} fpr={:.3} turns_taken={} tugs_vetoed={}",
                p.name(),
                s.fpr,
                s.turns_taken,
                s.tugs_vetoed
            ),
        });
        all.extend(res);
    }
    std::fs::create_dir_all(r.output)
        .with_context(|| format!("creating {}", r.output.display()))?;
    let suffix = match r.condition {
        sim::Condition::Ideal => String::new(),
        c => format!("-{}", c.name()),
    };
    let csv = r.output.join(format!("cue-detection{suffix}.csv"));
    std::fs::write(&csv, cd::csv(&all)).with_context(|| format!("writing {}", csv.display()))?;
    println!(
        "{:.0} s; trials in {}",
        start.elapsed().as_secs_f64(),
        csv.display()
    );
    for l in lines {
        println!("{l}");
    }
    if r.sweep {
        let base = r.detectors.1;
        let mut grid = Vec::new();
        for hold in [5, 10] {
            for slow in [0.15, 0.2, 0.25] {
                for stop in [0.25, 0.28, 0.32, 0.36] {
                    for blind in [25, 50, 75] {
                        for ratio in [0.5, 0.7, 1.0] {
                            grid.push(intent::CueDetectorConfig {
                                hold,
                                slow_below: slow,
                                stop_below: stop,
                                blind_after_start: blind,
                                lateral_ratio: ratio,
                                ..base
                            });
                        }
                    }
                }
            }
        }
        let ranked = cd::sweep(&all, r.detectors.0, &grid, r.threads);
        println!("sweep: {} settings over {} trials, best first (cost: missed, stops twice, plus false positives, summed over the protocols)", grid.len(), all.len());
        println!("| hold | slow_below | stop_below | blind_after_start | lateral_ratio | cost | stop accuracy (straight 40/50/60, turning 40/50/60) | slow accuracy | resume accuracy | fpr walk / turning / beginner-tugs |");
        println!("|---|---|---|---|---|---|---|---|---|---|");
        for (c, scores, cost) in ranked.iter().take(10) {
            let acc = |want: fn(&cd::Protocol) -> bool| -> String {
                scores
                    .iter()
                    .filter(|(p, _)| want(p))
                    .map(|(_, s)| format!("{:.2}", s.accuracy))
                    .collect::<Vec<_>>()
                    .join("/")
            };
            let fpr = |want: fn(&cd::Protocol) -> bool| -> String {
                scores
                    .iter()
                    .filter(|(p, _)| want(p))
                    .map(|(_, s)| format!("{:.2}", s.fpr))
                    .collect::<Vec<_>>()
                    .join(" / ")
            };
            println!(
                "| {} | {} | {} | {} | {} | {cost:.2} | {} | {} | {} | {} |",
                c.hold,
                c.slow_below,
                c.stop_below,
                c.blind_after_start,
                c.lateral_ratio,
                acc(|p| matches!(p, cd::Protocol::Stop(_) | cd::Protocol::TurningStop(_))),
                acc(|p| matches!(p, cd::Protocol::Slow(_))),
                acc(|p| matches!(p, cd::Protocol::Resume(_))),
                fpr(|p| p.cue().is_none()),
            );
        }
    }
    Ok(())
}
