//! The bridge's logic without sockets or IPC: wire packets in and out, stack messages in and
//! out, every command through the [`SafetyGate`].

use crate::safety::{GateState, JointLimits, Measured, SafetyConfig, SafetyGate};
use crate::wire::{self, WireError};

/// Counts of what came off the wire and was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WireCounters {
    pub states_received: u64,
    pub bad_length: u64,
    pub bad_crc: u64,
    pub bad_other: u64,
    pub commands_sent: u64,
}

pub struct Bridge {
    pub gate: SafetyGate,
    pub counters: WireCounters,
    /// Scale from the A1's raw foot-force readings to newtons (uncalibrated: 1).
    pub foot_force_scale: f32,
    last_measured: Option<Measured>,
    last_error: Option<WireError>,
}

impl Bridge {
    pub fn new(
        config: SafetyConfig,
        limits: JointLimits,
        dry_run: bool,
        foot_force_scale: f32,
    ) -> Self {
        Self {
            gate: SafetyGate::new(config, limits, dry_run),
            counters: WireCounters::default(),
            foot_force_scale,
            last_measured: None,
            last_error: None,
        }
    }

    /// A packet from the robot: the stack's `LowState`, or the reason it was dropped.
    pub fn on_state_packet(&mut self, bytes: &[u8]) -> Result<ipc_types::LowState, WireError> {
        let s = match wire::LowState::decode(bytes) {
            Ok(s) => s,
            Err(e) => {
                match e {
                    WireError::Length { .. } => self.counters.bad_length += 1,
                    WireError::Crc { .. } => self.counters.bad_crc += 1,
                    _ => self.counters.bad_other += 1,
                }
                self.last_error = Some(e.clone());
                return Err(e);
            }
        };
        self.counters.states_received += 1;
        let m = &s.motors;
        self.last_measured = Some(Measured {
            q: core::array::from_fn(|i| m[i].q as f64),
            dq: core::array::from_fn(|i| m[i].dq as f64),
            roll: s.imu.rpy[0] as f64,
            pitch: s.imu.rpy[1] as f64,
        });
        let mut out = ipc_types::LowState {
            tick_us: s.tick,
            imu_quat_wxyz: s.imu.quaternion_wxyz,
            imu_gyro_rad_s: s.imu.gyroscope,
            imu_accel_m_s2: s.imu.accelerometer,
            imu_rpy_rad: s.imu.rpy,
            ..Default::default()
        };
        for (i, motor) in m[..12].iter().enumerate() {
            out.q_rad[i] = motor.q;
            out.dq_rad_s[i] = motor.dq;
            out.tau_est_nm[i] = motor.tau_est;
            out.motor_temperature_c[i] = motor.temperature;
        }
        for k in 0..4 {
            out.foot_force_n[k] = s.foot_force[k] as f32 * self.foot_force_scale;
        }
        out.fault_flags = match self.gate.state() {
            GateState::Holding => ipc_types::low_state_fault::COMMAND_TIMEOUT_HOLD,
            GateState::Damping | GateState::TiltLatched | GateState::DryRun => {
                ipc_types::low_state_fault::DAMPING
            }
            _ => 0,
        };
        Ok(out)
    }

    pub fn on_command(&mut self, cmd: &ipc_types::LowCmd, now_s: f64) -> bool {
        self.gate.command(cmd, now_s)
    }

    /// The packet to send now. Until the robot has reported its pose, damping: the robot
    /// answers only once it hears from us, and damping is the one command that is safe blind.
    pub fn command_packet(&mut self, now_s: f64, dt_s: f64) -> Option<[u8; wire::LOW_CMD_LEN]> {
        let motors = match self.last_measured {
            Some(m) => self.gate.output(&m, now_s, dt_s),
            None => self.gate.damping(),
        };
        let mut cmd = wire::LowCmd::default();
        cmd.motors[..12].copy_from_slice(&motors);
        self.counters.commands_sent += 1;
        Some(cmd.encode())
    }

    pub fn last_wire_error(&self) -> Option<&WireError> {
        self.last_error.as_ref()
    }
}
