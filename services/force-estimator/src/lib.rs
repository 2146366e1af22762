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

pub mod manifest;
pub mod pairing;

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
}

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
        }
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
