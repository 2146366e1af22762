//! What a motor is told ([`MotorCommand`], from a `LowCmd`) and its limits; the law that turns
//! a command into torque is the actuator model's ([`crate::actuator`]).

use ipc_types::motor_mode;

/// What one motor is told to do (a joint's slice of a `LowCmd`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorCommand {
    pub mode: u8,
    pub q_rad: f64,
    pub dq_rad_s: f64,
    pub kp: f64,
    pub kd: f64,
    pub tau_ff_nm: f64,
}

impl MotorCommand {
    /// No torque but viscous braking: what the motors do in damping mode.
    pub const DAMPING: MotorCommand = MotorCommand {
        mode: motor_mode::DAMPING,
        q_rad: 0.0,
        dq_rad_s: 0.0,
        kp: 0.0,
        kd: 0.0,
        tau_ff_nm: 0.0,
    };

    /// Holds `q` with the given gains.
    pub fn hold(q_rad: f64, kp: f64, kd: f64) -> Self {
        MotorCommand {
            mode: motor_mode::SERVO,
            q_rad,
            dq_rad_s: 0.0,
            kp,
            kd,
            tau_ff_nm: 0.0,
        }
    }

    /// The 12 commands of a `LowCmd`, or None if any value is not finite (never applied).
    pub fn from_low_cmd(cmd: &ipc_types::LowCmd) -> Option<[MotorCommand; 12]> {
        let out: [MotorCommand; 12] = core::array::from_fn(|i| MotorCommand {
            mode: cmd.motor_mode[i],
            q_rad: cmd.q_rad[i] as f64,
            dq_rad_s: cmd.dq_rad_s[i] as f64,
            kp: cmd.kp_nm_per_rad[i] as f64,
            kd: cmd.kd_nm_s_per_rad[i] as f64,
            tau_ff_nm: cmd.tau_ff_nm[i] as f64,
        });
        let finite = out.iter().all(|m| {
            [m.q_rad, m.dq_rad_s, m.kp, m.kd, m.tau_ff_nm]
                .iter()
                .all(|v| v.is_finite())
                && m.kp >= 0.0
                && m.kd >= 0.0
        });
        finite.then_some(out)
    }
}

/// A `LowCmd` that holds every joint at `q` (hardware order) with the given gains.
pub fn low_cmd_holding(q: &[f64; 12], kp: f64, kd: f64) -> ipc_types::LowCmd {
    ipc_types::LowCmd {
        q_rad: q.map(|v| v as f32),
        kp_nm_per_rad: [kp as f32; 12],
        kd_nm_s_per_rad: [kd as f32; 12],
        motor_mode: [motor_mode::SERVO; 12],
        ..Default::default()
    }
}

/// A motor's physical limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorLimits {
    pub effort_nm: f64,
    pub velocity_rad_s: f64,
    /// Viscous coefficient in damping mode.
    pub damping_mode_kd: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_commands_are_rejected() {
        let mut cmd = ipc_types::LowCmd::default();
        assert!(MotorCommand::from_low_cmd(&cmd).is_some());
        cmd.kp_nm_per_rad[7] = f32::NAN;
        assert!(MotorCommand::from_low_cmd(&cmd).is_none());
        cmd.kp_nm_per_rad[7] = -1.0;
        assert!(MotorCommand::from_low_cmd(&cmd).is_none());
    }
}
