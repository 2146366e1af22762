//! Named simulation conditions, so that every evaluation says which simulated robot it ran
//! on. A condition makes one trial's [`TrialSim`] from the trial's seed: the physics and the
//! sensors' systematic errors. Every condition but `ideal` and `actuator` stands on the
//! realistic actuators with the stack's own state-to-command delay ([`NOMINAL_LATENCY_MS`])
//! and changes one thing; `hard` changes everything at once, each value drawn per trial.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::sensors::SensorErrors;
use crate::{ActuatorConfig, PhysicsConfig};

/// The state-to-command delay the conditions default to: the p99 of the stack's own path
/// (`sim` -> `locomotion` -> `sim` over iceoryx2, model-based controller, release build, 2
/// cores): over a 24 s teleoperated walk 12,629 commands came back before the next 2 ms step
/// in 97% of cycles and one step late in the rest (mean 0.06 ms, median 0, p99 2 ms; the
/// `sim` process's `state-to-command latency` line at its stop). 2 ms is also one cycle of the
/// A1's 500 Hz board loop, which applies a command at its next cycle; the robot's UDP wire
/// adds to it, which `latency-5ms` and `latency-10ms` bound from above.
pub const NOMINAL_LATENCY_MS: f64 = 2.0;

/// Where the `payload` condition straps its 2 kg: forward, left and on top of the trunk's
/// origin, as a bag hung off-centre on the handle's mount would sit.
pub const PAYLOAD_OFFSET_M: [f64; 3] = [0.08, 0.04, 0.07];

/// The ranges `hard` draws from (the paper's training randomisation for friction and motor
/// strength, stated ranges for the rest).
pub const HARD_FRICTION: (f64, f64) = (0.5, 1.25);
pub const HARD_PAYLOAD_KG: (f64, f64) = (0.0, 2.0);
pub const HARD_STRENGTH: (f64, f64) = (0.85, 1.0);
pub const HARD_LATENCY_MS: (f64, f64) = (1.0, 5.0);

/// A simulated robot to evaluate on (or train on: `train policy`'s `condition`).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum, serde::Deserialize, serde::Serialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Condition {
    /// The ideal motor (full effort up to the speed limit, no rotor, no friction), no delay,
    /// exact orientation: the simulation the paper comparison and the shipped controllers'
    /// tuning used.
    Ideal,
    /// The realistic actuators alone: torque-speed envelope, rotor inertia, joint friction,
    /// the board's quantised gains (`ActuatorConfig::default`); no delay.
    Actuator,
    /// The actuators with a 2 ms state-to-command delay.
    #[value(name = "latency-2ms")]
    #[serde(rename = "latency-2ms")]
    Latency2ms,
    /// The actuators with a 5 ms delay.
    #[value(name = "latency-5ms")]
    #[serde(rename = "latency-5ms")]
    Latency5ms,
    /// The actuators with a 10 ms delay.
    #[value(name = "latency-10ms")]
    #[serde(rename = "latency-10ms")]
    Latency10ms,
    /// The actuators, the nominal delay, and a ground friction of 0.5 (0.8 elsewhere).
    FrictionLow,
    /// The actuators, the nominal delay, and 2 kg strapped off-centre on the trunk.
    Payload,
    /// The actuators, the nominal delay, and the sensors' systematic errors
    /// (`SensorErrors::default`).
    Sensors,
    /// The actuators at 85% strength (weak or hot motors), with the nominal delay.
    MotorWeak,
    /// Everything on, drawn per trial: friction 0.5 to 1.25, payload 0 to 2 kg at a random
    /// spot on the trunk, motor strength 0.85 to 1, delay 1 to 5 ms, sensor errors.
    Hard,
}

/// One trial's simulated robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialSim {
    pub physics: PhysicsConfig,
    pub sensor_errors: SensorErrors,
}

impl Condition {
    pub const ALL: [Condition; 10] = [
        Condition::Ideal,
        Condition::Actuator,
        Condition::Latency2ms,
        Condition::Latency5ms,
        Condition::Latency10ms,
        Condition::FrictionLow,
        Condition::Payload,
        Condition::Sensors,
        Condition::MotorWeak,
        Condition::Hard,
    ];

    /// The condition's name as the command line and the CSVs spell it.
    pub fn name(self) -> &'static str {
        match self {
            Condition::Ideal => "ideal",
            Condition::Actuator => "actuator",
            Condition::Latency2ms => "latency-2ms",
            Condition::Latency5ms => "latency-5ms",
            Condition::Latency10ms => "latency-10ms",
            Condition::FrictionLow => "friction-low",
            Condition::Payload => "payload",
            Condition::Sensors => "sensors",
            Condition::MotorWeak => "motor-weak",
            Condition::Hard => "hard",
        }
    }

    /// Whether trials of this condition differ in more than the push (their unpushed
    /// reference must then be run trial by trial).
    pub fn drawn_per_trial(self) -> bool {
        matches!(self, Condition::Hard | Condition::Sensors)
    }

    /// The condition at its nominal values: the physics every trial shares (for `hard`, the
    /// middle of its ranges; sensor errors are not part of the physics).
    pub fn physics(self) -> PhysicsConfig {
        let realistic = PhysicsConfig {
            actuator: ActuatorConfig::default(),
            latency_ms: NOMINAL_LATENCY_MS,
            ..PhysicsConfig::default()
        };
        match self {
            Condition::Ideal => PhysicsConfig::default(),
            Condition::Actuator => PhysicsConfig {
                latency_ms: 0.0,
                ..realistic
            },
            Condition::Latency2ms => PhysicsConfig {
                latency_ms: 2.0,
                ..realistic
            },
            Condition::Latency5ms => PhysicsConfig {
                latency_ms: 5.0,
                ..realistic
            },
            Condition::Latency10ms => PhysicsConfig {
                latency_ms: 10.0,
                ..realistic
            },
            Condition::FrictionLow => PhysicsConfig {
                ground_friction: 0.5,
                ..realistic
            },
            Condition::Payload => PhysicsConfig {
                payload_kg: 2.0,
                payload_offset_m: PAYLOAD_OFFSET_M,
                ..realistic
            },
            Condition::Sensors => realistic,
            Condition::MotorWeak => PhysicsConfig {
                actuator: ActuatorConfig {
                    strength: 0.85,
                    ..ActuatorConfig::default()
                },
                ..realistic
            },
            Condition::Hard => realistic,
        }
    }

    /// The simulated robot of one trial: `seed` draws what the condition leaves to chance
    /// (the sensor biases themselves are drawn by [`crate::sensors::Sensors::with_errors`]).
    pub fn trial(self, seed: u64) -> TrialSim {
        let physics = self.physics();
        match self {
            Condition::Sensors => TrialSim {
                physics,
                sensor_errors: SensorErrors::default(),
            },
            Condition::Hard => {
                // Its own stream, so that the draw does not move with the push's.
                let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x4A2D_C0DE);
                let mut between = |(lo, hi): (f64, f64)| rng.random_range(lo..=hi);
                let ground_friction = between(HARD_FRICTION);
                let payload_kg = between(HARD_PAYLOAD_KG);
                let strength = between(HARD_STRENGTH);
                let latency_ms = between(HARD_LATENCY_MS);
                let payload_offset_m = [
                    between((-0.1, 0.1)),
                    between((-0.05, 0.05)),
                    between((0.05, 0.08)),
                ];
                TrialSim {
                    physics: PhysicsConfig {
                        ground_friction,
                        payload_kg,
                        payload_offset_m,
                        latency_ms,
                        actuator: ActuatorConfig {
                            strength,
                            ..physics.actuator
                        },
                        ..physics
                    },
                    sensor_errors: SensorErrors::default(),
                }
            }
            _ => TrialSim {
                physics,
                sensor_errors: SensorErrors::NONE,
            },
        }
    }

    /// What the condition changes, in a line (for `--help`-like listings and the docs).
    pub fn describe(self) -> String {
        let p = self.physics();
        match self {
            Condition::Ideal => "ideal motors, no delay, exact orientation".into(),
            Condition::Actuator => "realistic actuators, no delay".into(),
            Condition::Latency2ms | Condition::Latency5ms | Condition::Latency10ms => {
                format!("realistic actuators, {} ms delay", p.latency_ms)
            }
            Condition::FrictionLow => format!(
                "realistic actuators, {NOMINAL_LATENCY_MS} ms delay, ground friction {}",
                p.ground_friction
            ),
            Condition::Payload => format!(
                "realistic actuators, {NOMINAL_LATENCY_MS} ms delay, {} kg at {:?} m",
                p.payload_kg, p.payload_offset_m
            ),
            Condition::Sensors => format!(
                "realistic actuators, {NOMINAL_LATENCY_MS} ms delay, sensor biases and drift"
            ),
            Condition::MotorWeak => format!(
                "realistic actuators at {:.0}% strength, {NOMINAL_LATENCY_MS} ms delay",
                p.actuator.strength * 100.0
            ),
            Condition::Hard => format!(
                "everything, per trial: friction {:?}, payload {:?} kg, strength {:?}, delay {:?} ms, sensor errors",
                HARD_FRICTION, HARD_PAYLOAD_KG, HARD_STRENGTH, HARD_LATENCY_MS
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::de::value::{Error, StrDeserializer};
    use serde::de::IntoDeserializer;
    use serde::Deserialize;

    /// A config names a condition as the command line does: one spelling, both ways in.
    #[test]
    fn configs_and_the_command_line_spell_every_condition_alike() {
        for c in Condition::ALL {
            let d: StrDeserializer<'_, Error> = c.name().into_deserializer();
            assert_eq!(Condition::deserialize(d).unwrap(), c, "{}", c.name());
            let v = <Condition as clap::ValueEnum>::from_str(c.name(), false).unwrap();
            assert_eq!(v, c);
        }
        let d: StrDeserializer<'_, Error> = "latency2ms".into_deserializer();
        assert!(Condition::deserialize(d).is_err());
    }
}
