//! `locomotion`: walks the robot on planner/cmd_vel.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use ipc_runtime::{logging, HealthReporter, Ipc, LoopStats};
use ipc_types::{topics, BaseVelocity, HealthState};
use locomotion::config::LocomotionConfig;
use locomotion::node::{LocomotionNode, Phase};
use locomotion::policy::LearnedPolicy;
use locomotion::trim::TrackingTrim;
use neural_net::Mlp;
use robot_model::RobotModel;
use tracing::{info, warn};

/// Walks the A1 (or its simulation) with the model-based trotting controller (or the
/// learned policy inside the tracking trim, `--controller learned --policy FILE`): one command
/// per robot/low_state, robot/low_cmd out, estimate/base_velocity published. Stands up from
/// the measured pose with a ramp at start, stands when planner/cmd_vel is silent for 0.5 s,
/// runs with a zero force estimate (and says so in its health) when estimate/force is
/// silent, clamps commands to the controller's limits, and never sends a non-finite value.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// The robot description.
    #[arg(long, default_value = "config/robots/a1.urdf")]
    urdf: PathBuf,
    /// Which controller walks the robot.
    #[arg(long, value_enum, default_value_t = ControllerKind::ModelBased)]
    controller: ControllerKind,
    /// The learned policy's weights: a .safetensors file holding `actor.*` and
    /// `velocity_estimator.*`, or the actor's .onnx (then give --velocity-estimator too).
    #[arg(long, required_if_eq("controller", "learned"))]
    policy: Option<PathBuf>,
    /// The velocity estimator's .onnx, with an ONNX --policy.
    #[arg(long)]
    velocity_estimator: Option<PathBuf>,
    /// Run the learned policy alone, as the paper does, without the tracking trim: by
    /// default its command carries the integral of what the robot falls short by (leg
    /// odometry and the gyroscope, `locomotion::trim`), since the policies trained here turn
    /// and crab at 0.5-0.8 of what they are asked; estimate/base_velocity is then the
    /// policy's own velocity estimate rather than the leg odometry.
    #[arg(long)]
    no_tracking_trim: bool,
    /// The process's settings (config/locomotion.toml: the tracking trim's gains, limits and
    /// bands); without it, the defaults that file lists.
    #[arg(long)]
    config: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ControllerKind {
    /// The trotting controller with QP stance forces.
    ModelBased,
    /// The paper's MLP policy at 50 Hz, from --policy.
    Learned,
}

fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("reading {}", path.display()))
}

fn learned_policy(cli: &Cli, model: &RobotModel) -> Result<LearnedPolicy> {
    let policy = cli
        .policy
        .as_deref()
        .context("--controller learned needs --policy")?;
    let is_onnx = policy.extension().is_some_and(|e| e == "onnx");
    if is_onnx {
        let estimator = cli
            .velocity_estimator
            .as_deref()
            .context("an ONNX --policy needs --velocity-estimator FILE.onnx")?;
        let actor = Mlp::from_onnx(&read(policy)?, &LearnedPolicy::ACTOR_DIMS)
            .with_context(|| format!("{}: the actor", policy.display()))?;
        let est = Mlp::from_onnx(&read(estimator)?, &LearnedPolicy::VELOCITY_ESTIMATOR_DIMS)
            .with_context(|| format!("{}: the velocity estimator", estimator.display()))?;
        Ok(LearnedPolicy::from_networks(actor, est, model.default_pose))
    } else {
        if cli.velocity_estimator.is_some() {
            anyhow::bail!(
                "--velocity-estimator goes with an ONNX --policy; {} holds both networks",
                policy.display()
            );
        }
        LearnedPolicy::from_safetensors(&read(policy)?, model.default_pose)
            .with_context(|| format!("{}", policy.display()))
    }
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("locomotion: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let model = RobotModel::from_urdf_file(&cli.urdf)?;
    let config: LocomotionConfig = match &cli.config {
        Some(path) => ipc_runtime::config::load(path)?,
        None => LocomotionConfig::default(),
    };
    let mut node = match cli.controller {
        ControllerKind::ModelBased => LocomotionNode::new(&model),
        ControllerKind::Learned => {
            let policy = Box::new(learned_policy(&cli, &model)?);
            if cli.no_tracking_trim {
                LocomotionNode::with_controller(&model, policy)
            } else {
                LocomotionNode::with_controller(
                    &model,
                    Box::new(TrackingTrim::new(policy, &model, config.tracking_trim)),
                )
            }
        }
    };
    // What estimate/base_velocity carries: the policy's estimator only when it runs alone.
    let velocity_source = match (cli.controller, cli.no_tracking_trim) {
        (ControllerKind::Learned, true) => 0,
        _ => 1,
    };
    let ipc = Ipc::new(&ipc_runtime::node_name("locomotion"))?;
    // This process closes the control loop: the paced wake-up sees each state within
    // microseconds of its publication.
    let mut state = ipc
        .control_subscriber(&topics::LOW_STATE)
        .context("robot/low_state")?;
    let mut cmd_vel = ipc
        .subscriber(&topics::CMD_VEL)
        .context("planner/cmd_vel")?;
    let mut force = ipc
        .subscriber(&topics::FORCE_ESTIMATE)
        .context("estimate/force")?;
    let mut low_cmd = ipc.publisher(&topics::LOW_CMD).context("robot/low_cmd")?;
    let mut velocity = ipc
        .publisher(&topics::BASE_VELOCITY)
        .context("estimate/base_velocity")?;
    let mut health = HealthReporter::new(&ipc)?;
    let mut stats = LoopStats {
        target_rate_hz: 500.0,
        ..Default::default()
    };
    let mut window = (Instant::now(), 0u64);
    let mut last_stamp: Option<u64> = None;
    let mut phase = node.phase();
    let mut silent = true;
    let mut wake_mode = None;
    info!(
        urdf = %cli.urdf.display(),
        controller = ?cli.controller,
        tracking_trim = cli.controller == ControllerKind::Learned && !cli.no_tracking_trim,
        "waiting for robot/low_state"
    );
    while ipc.keep_running() {
        if !state.wait(Duration::from_millis(100))? {
            // Waiting for input is not a stall: keep the supervisor's heartbeat.
            health.maybe_report_stats(stats)?;
            continue;
        }
        let rejected_before = (node.rejected_inputs, node.rejected_states);
        while let Some(c) = cmd_vel.try_recv()? {
            node.on_command(&c);
        }
        while let Some(f) = force.try_recv()? {
            node.on_force(&f);
        }
        let Some(s) = state.latest()? else { continue };
        if state.wake_mode() != wake_mode {
            wake_mode = state.wake_mode();
            info!(
                state = state.wake_state().unwrap_or_default(),
                "robot/low_state wake-up: {:?}", wake_mode
            );
        }
        let now_ns = s.header.robot_time_ns();
        let dt = last_stamp
            .map(|t| (now_ns.saturating_sub(t) as f64 / 1e9).clamp(1e-4, 0.02))
            .unwrap_or(0.002);
        last_stamp = Some(now_ns);
        let mut out = node.step(&s, dt);
        // Which state this answers, so that the simulation can measure the path's delay.
        out.header.sim_time_ns = s.header.sim_time_ns;
        out.state_seq = s.header.seq;
        out.state_stamp_ns = s.header.stamp_ns;
        low_cmd.send(out)?;
        if node.rejected_states != rejected_before.1 {
            health.rejected("robot/low_state: a non-finite field (state kept from the controller)");
        }
        if node.rejected_inputs != rejected_before.0 {
            health.rejected("planner/cmd_vel or estimate/force: a non-finite value");
        }
        let v = node.base_velocity();
        let mut bv = BaseVelocity {
            velocity_body_m_s: v.map(|x| x as f32),
            source: velocity_source,
            ..Default::default()
        };
        bv.header.sim_time_ns = s.header.sim_time_ns;
        velocity.send(bv)?;
        stats.iterations += 1;
        window.1 += 1;
        if node.phase() != phase {
            phase = node.phase();
            info!("{:?}", phase);
        }
        if node.force_silent() != silent {
            silent = node.force_silent();
            if silent {
                warn!("estimate/force is silent: running with a zero force estimate");
            } else {
                info!("estimate/force is back");
            }
        }
        let (state_now, why) = match (phase, silent) {
            (Phase::StandingUp, _) => (HealthState::Starting, "standing up"),
            (_, true) => (
                HealthState::Degraded,
                "force estimator silent: zero force estimate",
            ),
            _ => (HealthState::Running, ""),
        };
        if health.state() != state_now {
            health.set_state(state_now);
            if !why.is_empty() {
                health.error(why);
            }
        }
        let elapsed = window.0.elapsed().as_secs_f64();
        if elapsed >= 0.5 {
            stats.achieved_rate_hz = (window.1 as f64 / elapsed) as f32;
            window = (Instant::now(), 0);
        }
        health.maybe_report_stats(stats)?;
    }
    Ok(())
}
