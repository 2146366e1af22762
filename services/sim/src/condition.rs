//! Named simulation conditions, so that every evaluation says which simulated robot it ran
//! on. Each is a [`PhysicsConfig`]; more effects (latency, sensors, payload, ground friction)
//! join as the simulation grows them.

use crate::{ActuatorConfig, PhysicsConfig};

/// A simulated robot to evaluate on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Condition {
    /// The ideal motor (full effort up to the speed limit, no rotor, no friction): the
    /// simulation the paper comparison and the shipped controllers' tuning used.
    Ideal,
    /// The realistic actuators: torque-speed envelope, rotor inertia, joint friction, the
    /// board's quantised gains ([`ActuatorConfig::default`]).
    Actuator,
    /// The realistic actuators at 85% strength (weak or hot motors).
    MotorWeak,
}

impl Condition {
    /// The condition's name as the command line and the CSVs spell it.
    pub fn name(self) -> &'static str {
        match self {
            Condition::Ideal => "ideal",
            Condition::Actuator => "actuator",
            Condition::MotorWeak => "motor-weak",
        }
    }

    pub fn physics(self) -> PhysicsConfig {
        let actuator = match self {
            Condition::Ideal => ActuatorConfig::IDEAL,
            Condition::Actuator => ActuatorConfig::default(),
            Condition::MotorWeak => ActuatorConfig {
                strength: 0.85,
                ..ActuatorConfig::default()
            },
        };
        PhysicsConfig {
            actuator,
            ..PhysicsConfig::default()
        }
    }
}
