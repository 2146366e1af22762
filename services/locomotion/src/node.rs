//! The locomotion process's logic without IPC: a stand-up ramp, then the controller, with
//! the command and force-estimate timeouts and the last check that nothing non-finite goes
//! out.

use ipc_types::{motor_mode, ForceEstimate, LowCmd, LowState, VelocityCommand};
use robot_model::RobotModel;

use crate::mpc::{ModelBased, ModelBasedConfig};
use crate::Controller;

/// Gains of the stand-up ramp, from its start (the robot may be lying down) to the standing
/// pose.
const START_KP: f64 = 20.0;
const STAND_KP: f64 = 60.0;

/// What the node is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Moving the joints from where they were to the standing pose.
    StandingUp,
    /// The controller is in charge.
    Walking,
}

pub struct LocomotionNode {
    controller: Box<dyn Controller + Send>,
    stand_pose: [f64; 12],
    ramp_from: Option<[f64; 12]>,
    ramp_s: f64,
    t: f64,
    phase: Phase,
    last_cmd: Option<(VelocityCommand, f64)>,
    last_force: Option<(ForceEstimate, f64)>,
    /// Without a velocity command for this long: stand.
    pub command_timeout_s: f64,
    /// Without a force estimate for this long: run with zero.
    pub force_timeout_s: f64,
    /// A state with a non-finite field is not given to the controller (a NaN joint angle
    /// would poison its estimator and warm starts for good); the last command goes out again
    /// for this long, then the motors damp until a clean state arrives.
    pub bad_state_hold_s: f64,
    pub rejected_inputs: u64,
    /// States not given to the controller because a field was non-finite.
    pub rejected_states: u64,
    pub non_finite_outputs: u64,
    last_out: Option<(LowCmd, f64)>,
}

impl LocomotionNode {
    /// The node with the model-based controller.
    pub fn new(model: &RobotModel) -> Self {
        Self::with_controller(
            model,
            Box::new(ModelBased::new(model, ModelBasedConfig::default())),
        )
    }

    /// The node with any controller (the learned policy, for one).
    pub fn with_controller(model: &RobotModel, controller: Box<dyn Controller + Send>) -> Self {
        Self {
            controller,
            stand_pose: model.default_pose,
            ramp_from: None,
            ramp_s: 1.5,
            t: 0.0,
            phase: Phase::StandingUp,
            last_cmd: None,
            last_force: None,
            command_timeout_s: 0.5,
            force_timeout_s: 0.5,
            bad_state_hold_s: 0.02,
            rejected_inputs: 0,
            rejected_states: 0,
            non_finite_outputs: 0,
            last_out: None,
        }
    }

    /// Whether the motors hold the robot because an earlier controller's commands stopped
    /// (the state's COMMAND_TIMEOUT_HOLD flag, from the simulation's watchdog or the hardware
    /// bridge's gate) with the trunk within 0.3 rad of level: a node restarted mid-walk.
    /// Then the controller takes over at once; a stand-up ramp from the held walking pose let
    /// the robot sink onto its knees (tests/restart.rs).
    fn taking_over(&self, s: &LowState) -> bool {
        let held = s.fault_flags & ipc_types::low_state_fault::COMMAND_TIMEOUT_HOLD != 0;
        held && s.imu_rpy_rad[0].abs() < 0.3 && s.imu_rpy_rad[1].abs() < 0.3
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn on_command(&mut self, c: &VelocityCommand) {
        if [c.vx_m_s, c.vy_m_s, c.wz_rad_s]
            .iter()
            .all(|v| v.is_finite())
        {
            self.last_cmd = Some((*c, self.t));
        } else {
            self.rejected_inputs += 1;
        }
    }

    pub fn on_force(&mut self, f: &ForceEstimate) {
        if f.value.iter().all(|v| v.is_finite()) {
            self.last_force = Some((*f, self.t));
        } else {
            self.rejected_inputs += 1;
        }
    }

    /// Whether the force estimate is missing or stale (the controller runs with zero).
    pub fn force_silent(&self) -> bool {
        self.last_force
            .is_none_or(|(_, t)| self.t - t > self.force_timeout_s)
    }

    /// Whether the velocity command is missing or stale (the robot stands).
    pub fn command_stale(&self) -> bool {
        self.last_cmd
            .is_none_or(|(_, t)| self.t - t > self.command_timeout_s)
    }

    pub fn base_velocity(&self) -> [f64; 3] {
        self.controller.base_velocity()
    }

    /// The command for the newest state.
    pub fn step(&mut self, s: &LowState, dt_s: f64) -> LowCmd {
        self.t += dt_s;
        if !state_is_finite(s) {
            self.rejected_states += 1;
            return match self.last_out {
                Some((out, t)) if self.t - t <= self.bad_state_hold_s => out,
                _ => damping(),
            };
        }
        if self.ramp_from.is_none() && self.phase == Phase::StandingUp && self.taking_over(s) {
            self.phase = Phase::Walking;
        }
        let out = match self.phase {
            Phase::StandingUp => {
                let from = *self.ramp_from.get_or_insert(s.q_rad.map(f64::from));
                let k = (self.t / self.ramp_s).clamp(0.0, 1.0);
                // Smooth start and end; gains grow as the legs take the weight.
                let b = k * k * (3.0 - 2.0 * k);
                let mut c = LowCmd {
                    motor_mode: [motor_mode::SERVO; 12],
                    ..Default::default()
                };
                for (i, (start, goal)) in from.iter().zip(&self.stand_pose).enumerate() {
                    c.q_rad[i] = (start + (goal - start) * b) as f32;
                    c.kp_nm_per_rad[i] = (START_KP + (STAND_KP - START_KP) * b) as f32;
                    c.kd_nm_s_per_rad[i] = 1.0;
                }
                if k >= 1.0 {
                    self.phase = Phase::Walking;
                }
                c
            }
            Phase::Walking => {
                let cmd = if self.command_stale() {
                    VelocityCommand::default()
                } else {
                    self.last_cmd.map(|(c, _)| c).unwrap_or_default()
                };
                let force = if self.force_silent() {
                    None
                } else {
                    self.last_force.map(|(f, _)| f)
                };
                self.controller.step(s, &cmd, force.as_ref(), dt_s)
            }
        };
        let finite = [
            out.q_rad,
            out.dq_rad_s,
            out.kp_nm_per_rad,
            out.kd_nm_s_per_rad,
            out.tau_ff_nm,
        ]
        .iter()
        .all(|a| a.iter().all(|v| v.is_finite()));
        if finite {
            self.last_out = Some((out, self.t));
            out
        } else {
            self.non_finite_outputs += 1;
            damping()
        }
    }
}

fn damping() -> LowCmd {
    LowCmd {
        motor_mode: [motor_mode::DAMPING; 12],
        ..Default::default()
    }
}

/// Whether every field a controller reads is finite.
fn state_is_finite(s: &LowState) -> bool {
    let fields: [&[f32]; 8] = [
        &s.imu_quat_wxyz,
        &s.imu_gyro_rad_s,
        &s.imu_accel_m_s2,
        &s.imu_rpy_rad,
        &s.q_rad,
        &s.dq_rad_s,
        &s.tau_est_nm,
        &s.foot_force_n,
    ];
    fields.iter().all(|f| f.iter().all(|v| v.is_finite()))
}
