//! Force estimation from the robot's own sensors (the paper's central idea): the last 25
//! states at 50 Hz, through a 1-D CNN, give the velocity a tug pushes the trunk with; its
//! lateral value peaks when the person tugs the leash left (positive) or right (negative).
//!
//! - [`ForceCnn`], [`StateWindow`], [`StateSampler`] (the `neural-net` crate's): the
//!   network's forward pass, the 25-state window, the 42-value state at 50 Hz from LowState,
//!   the last LowCmd and the velocity command; training and the process both use them, so
//!   what is trained is what runs.
//! - [`Estimator`]: sampler + history + network.
//! - [`ForceEstimatorNode`]: the estimator with the velocity command held and the time step
//!   from the stamps: the process's logic without IPC, which the evaluations drive.
//! - [`manifest::Manifest`]: what the training tool writes beside the weights.
//! - [`pairing`]: which estimator a learned policy was trained with, and the refusal of any other.
//! - [`standing::StandingForce`]: the push on a robot standing still, from the legs' statics
//!   (`ForceEstimate::standing_force_n`), where the network has no gait to read.

pub mod manifest;
pub mod pairing;
pub mod standing;

use ipc_runtime::Rejected;
use ipc_types::{ForceEstimate, LowCmd, LowState, VelocityCommand};
pub use neural_net::observation::StateSampler;
pub use neural_net::{ForceCnn, StateWindow, HISTORY};

/// A longer silence of robot/low_state (500 Hz) breaks the window: the states on either side
/// are not one history (an estimator stopped and continued, a robot side that paused).
pub const MAX_STATE_GAP_NS: u64 = 100_000_000;
/// A longer silence of robot/low_cmd is a controller that died or stalled: the robot side
/// held its pose meanwhile (after 20 ms), and the commands that follow are a replacement's
/// take-over, neither of them the gait the network was trained on.
pub const MAX_COMMAND_GAP_NS: u64 = 50_000_000;

/// Sampler, history and network: a ForceEstimate at 50 Hz.
pub struct Estimator {
    pub cnn: ForceCnn,
    sampler: StateSampler,
    history: StateWindow,
    pub rejected_inputs: u64,
    /// After commands resume from a gap, estimates stay invalid this long past the window's
    /// refill (0: only the refill).
    pub settle_after_command_gap_ns: u64,
    last_state_ns: Option<u64>,
    last_command_ns: Option<u64>,
    invalid_until_ns: u64,
    /// Windows started afresh for a gap in the states or the commands.
    pub restarts: u64,
    /// The standing push, with a robot model ([`Estimator::with_standing`]).
    standing: Option<standing::StandingForce>,
    standing_now: Option<[f32; 2]>,
    /// The commands (vx, wz) of the last [`COMMAND_STEADY_SAMPLES`] estimates, newest last.
    recent_commands: std::collections::VecDeque<[f32; 2]>,
}

/// `ForceEstimate::command_steady` looks back this many estimates (0.5 s at 50 Hz): a
/// change of the command swings the estimate for about 0.4 s (a turn command stepping
/// by 1.1 rad/s read as a 30 N pull back in the stack's walk).
pub const COMMAND_STEADY_SAMPLES: usize = 25;
/// ... over which the command moved by no more than these.
pub const COMMAND_STEADY_VX_M_S: f32 = 0.15;
pub const COMMAND_STEADY_WZ_RAD_S: f32 = 0.4;

impl Estimator {
    pub fn new(cnn: ForceCnn, default_pose: [f64; 12]) -> Self {
        Self {
            cnn,
            sampler: StateSampler::new(default_pose),
            history: StateWindow::default(),
            rejected_inputs: 0,
            settle_after_command_gap_ns: 1_000_000_000,
            last_state_ns: None,
            last_command_ns: None,
            invalid_until_ns: 0,
            restarts: 0,
            standing: None,
            standing_now: None,
            recent_commands: std::collections::VecDeque::with_capacity(COMMAND_STEADY_SAMPLES),
        }
    }

    /// Also reads the push on the robot while it stands still, from `model`'s legs.
    pub fn with_standing(mut self, model: &robot_model::RobotModel) -> Self {
        self.standing = Some(standing::StandingForce::new(model));
        self
    }

    /// Notes this estimate's command; whether the last 0.5 s of them held steady.
    fn command_steady(&mut self, c: &VelocityCommand) -> bool {
        if self.recent_commands.len() == COMMAND_STEADY_SAMPLES {
            self.recent_commands.pop_front();
        }
        self.recent_commands.push_back([c.vx_m_s, c.wz_rad_s]);
        let range = |k: usize| {
            let (lo, hi) = self
                .recent_commands
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), c| {
                    (lo.min(c[k]), hi.max(c[k]))
                });
            hi - lo
        };
        self.recent_commands.len() == COMMAND_STEADY_SAMPLES
            && range(0) <= COMMAND_STEADY_VX_M_S
            && range(1) <= COMMAND_STEADY_WZ_RAD_S
    }

    pub fn on_low_cmd(&mut self, cmd: &LowCmd) {
        self.sampler.on_low_cmd(cmd);
    }

    /// A LowCmd that arrived by robot time `now_ns` (the process drains them as each state
    /// comes). After a silence of [`MAX_COMMAND_GAP_NS`] the window starts afresh and the
    /// estimates stay invalid for the settle time past its refill.
    pub fn on_low_cmd_at(&mut self, cmd: &LowCmd, now_ns: u64) {
        if let Some(last) = self.last_command_ns {
            if now_ns.saturating_sub(last) > MAX_COMMAND_GAP_NS {
                self.history.clear();
                self.restarts += 1;
                self.invalid_until_ns = now_ns + self.settle_after_command_gap_ns;
            }
        }
        self.last_command_ns = Some(now_ns);
        self.on_low_cmd(cmd);
    }

    /// One LowState; at 50 Hz the estimate (valid once 25 states are in). A state with a
    /// non-finite value is counted and skipped, and restarts the history.
    pub fn on_low_state(
        &mut self,
        s: &LowState,
        command: &VelocityCommand,
        dt_s: f64,
    ) -> Option<ForceEstimate> {
        let now_ns = s.header.robot_time_ns();
        if let Some(last) = self.last_state_ns.replace(now_ns) {
            if now_ns.saturating_sub(last) > MAX_STATE_GAP_NS {
                self.history.clear();
                self.restarts += 1;
            }
        }
        if let Some(sf) = self.standing.as_mut() {
            self.standing_now = sf.on_low_state(s, dt_s);
        }
        let st = self.sampler.on_low_state(s, command, dt_s)?;
        if st.iter().any(|v| !v.is_finite()) {
            self.rejected_inputs += 1;
            self.history.clear();
            return None;
        }
        self.history.push(st);
        let mut out = ForceEstimate {
            frame: 0,
            ..Default::default()
        };
        if let Some(f) = self.standing_now {
            out.standing = 1;
            out.standing_force_n = f;
        }
        out.command_steady = u8::from(self.command_steady(command));
        out.header.sim_time_ns = s.header.sim_time_ns;
        if let Some(w) = self.history.window() {
            out.value = self.cnn.forward(&w);
            out.valid = u8::from(now_ns >= self.invalid_until_ns);
        }
        Some(out)
    }
}

/// The process's default for [`ForceEstimatorNode::command_timeout_ns`], in ms: a planner
/// that stopped publishing is taken to command zero after this long.
pub const DEFAULT_COMMAND_TIMEOUT_MS: u64 = 500;

/// The force-estimator process's logic without IPC: the [`Estimator`] with the velocity
/// command held (zero once older than the timeout), and the time step from the states'
/// stamps. The process wires it to topics; the evaluations drive it in process.
pub struct ForceEstimatorNode {
    pub estimator: Estimator,
    /// A velocity command older than this (robot time) counts as zero.
    pub command_timeout_ns: u64,
    command: Option<(VelocityCommand, u64)>,
    last_state_ns: Option<u64>,
}

impl ForceEstimatorNode {
    pub fn new(estimator: Estimator, command_timeout_ns: u64) -> Self {
        Self {
            estimator,
            command_timeout_ns,
            command: None,
            last_state_ns: None,
        }
    }

    /// A `robot/low_cmd` that arrived by robot time `now_ns`.
    pub fn on_low_cmd(&mut self, cmd: &LowCmd, now_ns: u64) {
        self.estimator.on_low_cmd_at(cmd, now_ns);
    }

    /// A `planner/cmd_vel` that arrived by robot time `now_ns`.
    pub fn on_command(&mut self, c: &VelocityCommand, now_ns: u64) -> Result<(), Rejected> {
        if ![c.vx_m_s, c.vy_m_s, c.wz_rad_s]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(Rejected("planner/cmd_vel: a non-finite command"));
        }
        self.command = Some((*c, now_ns));
        Ok(())
    }

    /// The newest `robot/low_state`; at 50 Hz the estimate to publish. A non-finite state is
    /// rejected (and restarts the window).
    pub fn on_low_state(&mut self, s: &LowState) -> Result<Option<ForceEstimate>, Rejected> {
        let now = s.header.robot_time_ns();
        let command = self
            .command
            .filter(|(_, t)| now.saturating_sub(*t) <= self.command_timeout_ns)
            .map(|(c, _)| c)
            .unwrap_or_default();
        let dt_s = self
            .last_state_ns
            .map(|t| (now.saturating_sub(t) as f64 / 1e9).clamp(1e-4, 0.1))
            .unwrap_or(0.002);
        self.last_state_ns = Some(now);
        let rejected_before = self.estimator.rejected_inputs;
        let out = self.estimator.on_low_state(s, &command, dt_s);
        if self.estimator.rejected_inputs != rejected_before {
            return Err(Rejected(
                "robot/low_state: a non-finite state (history restarted)",
            ));
        }
        Ok(out)
    }
}
