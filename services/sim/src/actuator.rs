//! The A1's joint actuators as public models describe them, beyond the ideal motor.
//!
//! The ideal motor gives its full effort at any speed up to the velocity limit and nothing
//! above it, turns no rotor, and has no friction. The robot's motors do none of that:
//! - **torque-speed envelope**: a DC motor's available torque falls linearly with speed, from
//!   the stall (saturation) torque at rest to zero at the no-load speed, while braking torque
//!   is available up to the effort limit: `tau in [sat * (-1 - w / w0), sat * (1 - w / w0)]`,
//!   clipped to `+-effort` (Isaac Lab's `DCMotor` for the A1: saturation 33.5 N m, no-load
//!   speed 21 rad/s);
//! - **armature**: the rotor's inertia reflected through the gearbox, 0.01 kg m^2 on every
//!   joint (MuJoCo Menagerie's A1), added to each joint's diagonal of the mass matrix;
//! - **joint friction**: Coulomb (0.2 N m) and viscous (2 N m s/rad, 1 on the hip abduction
//!   joints) as Menagerie has them, or the URDF's `<dynamics>` where it gives non-zero values
//!   (the A1 descriptions write explicit zeros, which there mean "not measured"); both act
//!   inside the physics solver (implicit), so that a large damping stays stable at 500 Hz;
//! - **the motor board's PD law**: computed on the gains as the board receives them, quantised
//!   as the wire carries them (Kp in steps of 1/32, Kd 1/16, the feed-forward torque 1/256 N m);
//! - **strength**: a factor on the envelope, for weak or hot motors (0.85 in the `motor-weak`
//!   condition).
//!
//! Every value sits in the `[actuator]` table of the simulation's config, units in the names.

use ipc_types::motor_mode;
use serde::Deserialize;

use crate::motor::{MotorCommand, MotorLimits};

/// The actuator model's settings. `Default` is the realistic model; [`ActuatorConfig::IDEAL`]
/// the ideal motor the simulation had before it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorConfig {
    /// The ideal motor instead (full effort up to the joint's velocity limit, no rotor, no
    /// friction, exact gains); the other keys are then unused.
    pub ideal: bool,
    /// Stall torque of the envelope (Isaac Lab's A1 `DCMotor`: saturation_effort 33.5).
    pub saturation_torque_nm: f64,
    /// Speed at which the envelope reaches zero torque (Isaac Lab: velocity_limit 21).
    pub no_load_speed_rad_s: f64,
    /// Reflected rotor inertia per joint (MuJoCo Menagerie's A1: armature 0.01).
    pub armature_kg_m2: f64,
    /// Coulomb friction per joint where the URDF gives none (Menagerie: frictionloss 0.2).
    pub coulomb_friction_nm: f64,
    /// Viscous friction of the thigh and calf joints where the URDF gives none (Menagerie: 2).
    pub viscous_friction_nm_s_per_rad: f64,
    /// Viscous friction of the hip abduction joints where the URDF gives none (Menagerie: 1).
    pub hip_viscous_friction_nm_s_per_rad: f64,
    /// Quantise Kp, Kd and the feed-forward torque as the A1's LowCmd carries them.
    pub quantise_gains: bool,
    /// Factor on the envelope and the effort limit (1: nominal motors).
    pub strength: f64,
}

impl Default for ActuatorConfig {
    fn default() -> Self {
        Self {
            ideal: false,
            saturation_torque_nm: 33.5,
            no_load_speed_rad_s: 21.0,
            armature_kg_m2: 0.01,
            coulomb_friction_nm: 0.2,
            viscous_friction_nm_s_per_rad: 2.0,
            hip_viscous_friction_nm_s_per_rad: 1.0,
            quantise_gains: true,
            strength: 1.0,
        }
    }
}

impl ActuatorConfig {
    /// The ideal motor: full effort up to the velocity limit, no rotor, no friction, exact
    /// gains (the `ideal` condition, and the simulation as the paper's comparison had it).
    pub const IDEAL: ActuatorConfig = ActuatorConfig {
        ideal: true,
        saturation_torque_nm: 33.5,
        no_load_speed_rad_s: 21.0,
        armature_kg_m2: 0.0,
        coulomb_friction_nm: 0.0,
        viscous_friction_nm_s_per_rad: 0.0,
        hip_viscous_friction_nm_s_per_rad: 0.0,
        quantise_gains: false,
        strength: 1.0,
    };

    /// The reflected rotor inertia the physics adds to each joint.
    pub fn armature(&self) -> f64 {
        if self.ideal {
            0.0
        } else {
            self.armature_kg_m2
        }
    }

    /// The torque range the motor can give at joint speed `dq`: `(min, max)`.
    pub fn torque_range(&self, dq_rad_s: f64, limits: &MotorLimits) -> (f64, f64) {
        // A speed that is no number gives no torque (and no NaN bounds, on which clamp panics).
        if dq_rad_s.is_nan() {
            return (0.0, 0.0);
        }
        if self.ideal {
            return (-limits.effort_nm, limits.effort_nm);
        }
        let effort = limits.effort_nm * self.strength;
        let sat = self.saturation_torque_nm * self.strength;
        let w = dq_rad_s / self.no_load_speed_rad_s;
        // Both ends inside the effort limit, so the range never inverts (driven far past the
        // no-load speed, the motor can only brake).
        (
            (sat * (-1.0 - w)).clamp(-effort, effort),
            (sat * (1.0 - w)).clamp(-effort, effort),
        )
    }

    /// The command as the motor board applies it: gains and torque as the wire carries them.
    pub fn as_received(&self, cmd: &MotorCommand) -> MotorCommand {
        if self.ideal || !self.quantise_gains {
            return *cmd;
        }
        let q = |v: f64, per_unit: f64| (v * per_unit).round().clamp(-32768.0, 32767.0) / per_unit;
        MotorCommand {
            kp: q(cmd.kp, 32.0),
            kd: q(cmd.kd, 16.0),
            tau_ff_nm: q(cmd.tau_ff_nm, 256.0),
            ..*cmd
        }
    }

    /// Viscous friction of joint `index` (hardware order; every third from 0 is a hip
    /// abduction joint) where the description gives `urdf_damping`.
    pub fn viscous_friction(&self, index: usize, urdf_damping: f64) -> f64 {
        if self.ideal || urdf_damping > 0.0 {
            urdf_damping
        } else if index.is_multiple_of(3) {
            self.hip_viscous_friction_nm_s_per_rad
        } else {
            self.viscous_friction_nm_s_per_rad
        }
    }

    /// Coulomb friction where the description gives `urdf_friction` (none for the ideal
    /// motor, which the simulation never gave any).
    pub fn coulomb_friction(&self, urdf_friction: f64) -> f64 {
        if self.ideal {
            0.0
        } else if urdf_friction > 0.0 {
            urdf_friction
        } else {
            self.coulomb_friction_nm
        }
    }

    /// The motor's torque for one physics step: the board's PD law plus feed-forward (or
    /// damping mode), within what the motor can give at this speed. Friction and the rotor's
    /// inertia act in the physics, not here.
    pub fn torque(&self, cmd: &MotorCommand, q: f64, dq: f64, limits: &MotorLimits) -> f64 {
        let cmd = self.as_received(cmd);
        let tau = if cmd.mode == motor_mode::SERVO {
            cmd.kp * (cmd.q_rad - q) + cmd.kd * (cmd.dq_rad_s - dq) + cmd.tau_ff_nm
        } else {
            -limits.damping_mode_kd * dq
        };
        let (lo, hi) = self.torque_range(dq, limits);
        let mut tau = tau.clamp(lo, hi);
        // The ideal motor's only speed effect: no push beyond the velocity limit.
        if self.ideal && dq.abs() >= limits.velocity_rad_s && tau * dq > 0.0 {
            tau = 0.0;
        }
        if tau.is_finite() {
            tau
        } else {
            0.0
        }
    }
}

impl ipc_runtime::config::Validate for ActuatorConfig {
    fn validate(&self, p: &mut Vec<ipc_runtime::config::Invalid>) {
        use ipc_runtime::config::check_range;
        check_range(
            p,
            "saturation_torque_nm",
            self.saturation_torque_nm,
            0.1,
            500.0,
        );
        check_range(
            p,
            "no_load_speed_rad_s",
            self.no_load_speed_rad_s,
            0.1,
            1000.0,
        );
        check_range(p, "armature_kg_m2", self.armature_kg_m2, 0.0, 1.0);
        check_range(
            p,
            "coulomb_friction_nm",
            self.coulomb_friction_nm,
            0.0,
            50.0,
        );
        check_range(
            p,
            "viscous_friction_nm_s_per_rad",
            self.viscous_friction_nm_s_per_rad,
            0.0,
            50.0,
        );
        check_range(
            p,
            "hip_viscous_friction_nm_s_per_rad",
            self.hip_viscous_friction_nm_s_per_rad,
            0.0,
            50.0,
        );
        check_range(p, "strength", self.strength, 0.05, 2.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: MotorLimits = MotorLimits {
        effort_nm: 33.5,
        velocity_rad_s: 21.0,
        damping_mode_kd: 2.0,
    };

    #[test]
    fn full_command_stays_inside_the_envelope_at_every_speed() {
        let a = ActuatorConfig::default();
        let push = MotorCommand::hold(100.0, 500.0, 0.0);
        let pull = MotorCommand::hold(-100.0, 500.0, 0.0);
        for i in -300..=300 {
            let w = i as f64 * 0.1;
            let up = a.torque(&push, 0.0, w, &L);
            let down = a.torque(&pull, 0.0, w, &L);
            // The line through (0, 33.5) and (21, 0), clipped to the effort limit.
            let ceiling = (33.5 * (1.0 - w / 21.0)).min(33.5);
            let floor = (33.5 * (-1.0 - w / 21.0)).max(-33.5);
            assert!((up - ceiling).abs() < 1e-9, "w {w}: {up} vs {ceiling}");
            assert!((down - floor).abs() < 1e-9, "w {w}: {down} vs {floor}");
        }
        // At the no-load speed nothing pushes on; braking there has the full effort.
        assert!(a.torque(&push, 0.0, 21.0, &L).abs() < 1e-9);
        assert_eq!(a.torque(&pull, 0.0, 21.0, &L), -33.5);
        // Half speed, half torque.
        assert!((a.torque(&push, 0.0, 10.5, &L) - 16.75).abs() < 1e-9);
    }

    #[test]
    fn far_past_the_no_load_speed_the_motor_only_brakes_and_never_panics() {
        let a = ActuatorConfig::default();
        // A weaker effort limit than the stall torque (the training description's 20 N m hip).
        let weak = MotorLimits {
            effort_nm: 20.0,
            ..L
        };
        for w in [-500.0, -50.0, 50.0, 500.0] {
            let (lo, hi) = a.torque_range(w, &weak);
            assert!(lo <= hi, "w {w}: {lo} > {hi}");
            let idle = a.torque(&MotorCommand::hold(0.0, 0.0, 0.0), 0.0, w, &weak);
            assert!(idle * w < 0.0, "w {w}: {idle} does not brake");
        }
        let (lo, hi) = a.torque_range(f64::INFINITY, &weak);
        assert!(lo <= hi, "infinite speed: {lo} > {hi}");
        assert_eq!(
            a.torque(&MotorCommand::hold(0.0, 20.0, 0.5), 0.0, f64::NAN, &L),
            0.0
        );
    }

    #[test]
    fn weak_motors_scale_the_envelope_and_the_limit() {
        let a = ActuatorConfig {
            strength: 0.85,
            ..Default::default()
        };
        let push = MotorCommand::hold(100.0, 500.0, 0.0);
        assert!((a.torque(&push, 0.0, 0.0, &L) - 0.85 * 33.5).abs() < 1e-9);
        assert!((a.torque(&push, 0.0, 10.5, &L) - 0.85 * 16.75).abs() < 1e-9);
    }

    #[test]
    fn the_ideal_motor_is_the_old_law() {
        let a = ActuatorConfig::IDEAL;
        let c = MotorCommand {
            mode: motor_mode::SERVO,
            q_rad: 1.0,
            dq_rad_s: 0.5,
            kp: 20.03,
            kd: 0.51,
            tau_ff_nm: 1.001,
        };
        let exact = 20.03 * (1.0 - 0.8) + 0.51 * (0.5 - 0.1) + 1.001;
        assert!((a.torque(&c, 0.8, 0.1, &L) - exact).abs() < 1e-12);
        let push = MotorCommand::hold(100.0, 500.0, 0.0);
        assert_eq!(
            a.torque(&push, 0.0, 20.9, &L),
            33.5,
            "full effort below the limit"
        );
        assert_eq!(a.torque(&push, 0.0, 21.0, &L), 0.0);
        assert_eq!(a.torque(&push, 0.0, -25.0, &L), 33.5, "braking is allowed");
        assert_eq!(
            a.torque(&MotorCommand::DAMPING, 1.0, 3.0, &L),
            -6.0,
            "damping mode"
        );
    }

    #[test]
    fn gains_arrive_as_the_wire_carries_them() {
        let a = ActuatorConfig::default();
        let c = MotorCommand {
            mode: motor_mode::SERVO,
            q_rad: 0.3,
            dq_rad_s: 0.0,
            kp: 20.01,
            kd: 0.53,
            tau_ff_nm: 0.1234,
        };
        let r = a.as_received(&c);
        assert_eq!(r.kp, 640.0 / 32.0, "20.01 * 32 = 640.3 -> 640");
        assert_eq!(r.kd, 8.0 / 16.0, "0.53 * 16 = 8.48 -> 8");
        assert_eq!(r.tau_ff_nm, 32.0 / 256.0, "0.1234 * 256 = 31.6 -> 32");
        assert_eq!(r.q_rad, 0.3);
    }

    #[test]
    fn friction_from_the_description_when_it_has_any() {
        let a = ActuatorConfig::default();
        assert_eq!(a.viscous_friction(0, 0.0), 1.0, "hip abduction");
        assert_eq!(a.viscous_friction(4, 0.0), 2.0, "thigh");
        assert_eq!(a.viscous_friction(5, 0.7), 0.7, "the URDF's damping");
        assert_eq!(a.coulomb_friction(0.0), 0.2);
        assert_eq!(a.coulomb_friction(0.05), 0.05);
        let problems = |a: &ActuatorConfig| {
            let mut p = Vec::new();
            ipc_runtime::config::validate_table(&mut p, "actuator", a);
            p.into_iter().map(|i| i.key).collect::<Vec<String>>()
        };
        assert!(problems(&ActuatorConfig::default()).is_empty());
        let bad = ActuatorConfig {
            strength: f64::NAN,
            armature_kg_m2: -1.0,
            ..Default::default()
        };
        let keys = problems(&bad);
        assert_eq!(keys, ["actuator.armature_kg_m2", "actuator.strength"]);
    }
}
