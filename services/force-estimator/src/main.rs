//! `force-estimator`: the paper's force estimate at 50 Hz from the robot's own sensors.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use force_estimator::{manifest::Manifest, Estimator, ForceCnn, ForceEstimatorNode};
use ipc_runtime::{logging, HealthReporter, Ipc, LoopStats};
use ipc_types::{topics, HealthState};
use robot_model::RobotModel;
use tracing::{info, warn};

/// Estimates the push on the trunk (the leash's tug) at 50 Hz from robot/low_state, the last
/// robot/low_cmd and planner/cmd_vel, with the paper's 1-D CNN over the last 25 states;
/// publishes estimate/force (body frame, m/s of push velocity: +y is a tug to the left).
/// The estimate is marked valid once 25 states are in.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// The trained weights (`train force-estimator` writes them, with a manifest beside).
    /// Default: --policy's co-trained estimator, else
    /// config/models/force_estimator.safetensors (the model-based controller's gait).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// The learned policy that walks the robot (what `locomotion --controller learned
    /// --policy` runs): its manifest names the estimator trained with it, which is then the
    /// default --weights, and any other --weights is refused (an estimator reads the gait it
    /// was trained on).
    #[arg(long)]
    policy: Option<PathBuf>,
    /// The robot description (its default pose is the state's reference).
    #[arg(long, default_value = "config/robots/a1.urdf")]
    urdf: PathBuf,
    /// Without planner/cmd_vel for this long, the state's command is zero (as locomotion's).
    #[arg(long, default_value_t = force_estimator::DEFAULT_COMMAND_TIMEOUT_MS)]
    command_timeout_ms: u64,
    /// When robot/low_cmd resumes after a silence (its controller replaced), the window
    /// starts afresh and the estimate stays invalid this long past its 0.5 s refill: the
    /// take-over shakes the trunk in ways no tug training showed the network.
    #[arg(long, default_value_t = 1000)]
    settle_after_command_gap_ms: u64,
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("force-estimator: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The weights to run: the command line's, checked against --policy, or --policy's own.
fn weights_for(cli: &Cli) -> Result<PathBuf> {
    use force_estimator::pairing::{check_pair, policy_estimator, PolicyEstimator};
    let Some(policy) = &cli.policy else {
        return Ok(cli
            .weights
            .clone()
            .unwrap_or_else(|| force_estimator::pairing::MODEL_BASED_WEIGHTS.into()));
    };
    if let Some(w) = &cli.weights {
        check_pair(policy, w)?;
        return Ok(w.clone());
    }
    match policy_estimator(policy)? {
        PolicyEstimator::CoTrained(own) => Ok(own),
        PolicyEstimator::None => anyhow::bail!(
            "{} reads no force estimate (trained on zero force), so no estimator is its own: \
             name the tug detector's with --weights",
            policy.display()
        ),
    }
}

fn run(cli: Cli) -> Result<()> {
    let model = RobotModel::from_urdf_file(&cli.urdf)?;
    let weights = weights_for(&cli)?;
    let bytes =
        std::fs::read(&weights).with_context(|| format!("reading {}", weights.display()))?;
    let cnn =
        ForceCnn::from_safetensors(&bytes).with_context(|| format!("{}", weights.display()))?;
    let manifest_path = weights.with_extension("json");
    match (&cli.policy, Manifest::load(&manifest_path)) {
        (Some(policy), _) => info!(
            weights = %weights.display(),
            policy = %policy.display(),
            "loaded the force estimator co-trained with the policy"
        ),
        (None, Ok(m)) => info!(
            weights = %weights.display(),
            validation_loss = m.validation_loss,
            seed = m.seed,
            "loaded the force estimator"
        ),
        (None, Err(e)) => warn!("no readable manifest beside the weights: {e}"),
    }
    let mut est = Estimator::new(cnn, model.default_pose).with_standing(&model);
    est.settle_after_command_gap_ns = cli.settle_after_command_gap_ms * 1_000_000;
    let mut node = ForceEstimatorNode::new(est, cli.command_timeout_ms * 1_000_000);
    let ipc = Ipc::new(&ipc_runtime::node_name("force-estimator"))?;
    let mut state = ipc
        .subscriber(&topics::LOW_STATE)
        .context("robot/low_state")?;
    let mut low_cmd = ipc.subscriber(&topics::LOW_CMD).context("robot/low_cmd")?;
    let mut cmd_vel = ipc
        .subscriber(&topics::CMD_VEL)
        .context("planner/cmd_vel")?;
    let mut out = ipc
        .publisher(&topics::FORCE_ESTIMATE)
        .context("estimate/force")?;
    let mut health = HealthReporter::new(&ipc)?;
    let mut stats = LoopStats {
        target_rate_hz: 50.0,
        ..Default::default()
    };
    let mut window = (std::time::Instant::now(), 0u64);
    info!("waiting for robot/low_state");
    while ipc.keep_running() {
        if !state.wait(Duration::from_millis(100))? {
            // Waiting for input is not a stall: keep the supervisor's heartbeat.
            health.maybe_report_stats(stats)?;
            continue;
        }
        let Some(s) = state.latest()? else { continue };
        let now = s.header.robot_time_ns();
        let restarts_before = node.estimator.restarts;
        while let Some(c) = low_cmd.try_recv()? {
            node.on_low_cmd(&c, now);
        }
        while let Some(c) = cmd_vel.try_recv()? {
            if let Err(r) = node.on_command(&c, now) {
                health.rejected(r.0);
            }
        }
        match node.on_low_state(&s) {
            Ok(Some(f)) => {
                out.send(f)?;
                stats.iterations += 1;
                window.1 += 1;
                let want = if f.valid == 1 {
                    HealthState::Running
                } else {
                    HealthState::Starting
                };
                if health.state() != want {
                    health.set_state(want);
                }
            }
            Ok(None) => {}
            Err(r) => health.rejected(r.0),
        }
        if node.estimator.restarts != restarts_before {
            info!(
                settle_ms = cli.settle_after_command_gap_ms,
                "a gap in robot/low_state or robot/low_cmd (a controller replaced, a process \
                 paused): the window starts afresh"
            );
        }
        let elapsed = window.0.elapsed().as_secs_f64();
        if elapsed >= 1.0 {
            stats.achieved_rate_hz = (window.1 as f64 / elapsed) as f32;
            window = (std::time::Instant::now(), 0);
        }
        health.maybe_report_stats(stats)?;
    }
    Ok(())
}
