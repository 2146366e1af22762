//! The `sim` process's configuration (`config/sim/sim.toml`).

use std::path::PathBuf;

use ipc_runtime::config::{check_range, Invalid, Validate};
use serde::Deserialize;

use crate::sensors::SensorNoise;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// The robot description, relative to the working directory.
    #[serde(default = "default_urdf")]
    pub robot_urdf: PathBuf,
    /// Seed of every random choice (sensor noise); same seed, same run.
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default)]
    pub physics: PhysicsSection,
    #[serde(default)]
    pub rates: RatesSection,
    #[serde(default)]
    pub motors: MotorsSection,
    #[serde(default)]
    pub noise: SensorNoise,
    #[serde(default)]
    pub lidar: crate::lidar::LidarConfig,
    /// The joint motors: the realistic model unless `ideal = true` (see [`crate::actuator`]).
    #[serde(default)]
    pub actuator: crate::ActuatorConfig,
    /// The sensors' systematic errors: the realistic ones unless `ideal = true` (see
    /// [`crate::sensors::SensorErrors`]).
    #[serde(default)]
    pub sensor_errors: crate::sensors::SensorErrors,
    /// The world, the start pose, the person and their script. None: an open floor.
    #[serde(default)]
    pub scenario: Option<PathBuf>,
}

fn default_urdf() -> PathBuf {
    "config/robots/a1.urdf".into()
}
fn default_seed() -> u64 {
    1
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsSection {
    pub dt_s: f64,
    pub solver_iterations: usize,
    pub ground_friction: f64,
    /// When set, the ground friction of each run is drawn uniformly from [min, max] with the
    /// run's seed (the paper trains over [0.5, 1.25]), in place of `ground_friction`.
    pub ground_friction_range: Option<[f64; 2]>,
    /// Extra state-to-command delay on top of the stack's own path (the processes' IPC and
    /// compute), for a robot whose wire to the motors is slower.
    pub latency_ms: f64,
    /// A payload strapped to the trunk (0: none), centred at `payload_offset_m` in the
    /// trunk's frame.
    pub payload_kg: f64,
    pub payload_offset_m: [f64; 3],
}

impl Default for PhysicsSection {
    fn default() -> Self {
        let d = crate::PhysicsConfig::default();
        Self {
            dt_s: d.dt_s,
            solver_iterations: d.solver_iterations,
            ground_friction: d.ground_friction,
            ground_friction_range: None,
            latency_ms: 0.0,
            payload_kg: 0.0,
            payload_offset_m: [0.0; 3],
        }
    }
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RatesSection {
    /// Published once every this many physics steps (1: every step).
    pub low_state_every_steps: u32,
    pub truth_hz: f64,
}

impl Default for RatesSection {
    fn default() -> Self {
        Self {
            low_state_every_steps: 1,
            truth_hz: 50.0,
        }
    }
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorsSection {
    /// Gains that hold the start pose until the first command.
    pub startup_kp: f64,
    pub startup_kd: f64,
    /// Without commands for this long, hold the pose of that moment with `hold_kp`/`hold_kd`
    /// (as the hardware bridge does: config/hardware/a1.toml's gains).
    pub hold_after_ms: f64,
    pub hold_kp: f64,
    pub hold_kd: f64,
    /// Without commands for this long, switch to damping.
    pub damping_after_ms: f64,
    /// Viscous coefficient in damping mode.
    pub damping_kd: f64,
}

impl Default for MotorsSection {
    fn default() -> Self {
        Self {
            startup_kp: 20.0,
            startup_kd: 0.5,
            hold_after_ms: 20.0,
            hold_kp: 30.0,
            hold_kd: 1.0,
            damping_after_ms: 1000.0,
            damping_kd: 2.0,
        }
    }
}

impl Validate for SimConfig {
    fn validate(&self, p: &mut Vec<Invalid>) {
        check_range(p, "physics.dt_s", self.physics.dt_s, 1e-4, 0.01);
        if !(1..=50).contains(&self.physics.solver_iterations) {
            p.push(Invalid::new("physics.solver_iterations", "must be 1 to 50"));
        }
        check_range(
            p,
            "physics.ground_friction",
            self.physics.ground_friction,
            0.0,
            5.0,
        );
        check_range(p, "physics.latency_ms", self.physics.latency_ms, 0.0, 100.0);
        check_range(p, "physics.payload_kg", self.physics.payload_kg, 0.0, 20.0);
        for (k, v) in self.physics.payload_offset_m.iter().enumerate() {
            check_range(p, format!("physics.payload_offset_m[{k}]"), *v, -0.5, 0.5);
        }
        ipc_runtime::config::validate_table(p, "sensor_errors", &self.sensor_errors);
        if self.rates.low_state_every_steps == 0 {
            p.push(Invalid::new(
                "rates.low_state_every_steps",
                "must be at least 1",
            ));
        }
        check_range(p, "rates.truth_hz", self.rates.truth_hz, 0.1, 1000.0);
        check_range(p, "motors.startup_kp", self.motors.startup_kp, 0.0, 500.0);
        check_range(p, "motors.startup_kd", self.motors.startup_kd, 0.0, 50.0);
        check_range(
            p,
            "motors.hold_after_ms",
            self.motors.hold_after_ms,
            1.0,
            10_000.0,
        );
        check_range(
            p,
            "motors.damping_after_ms",
            self.motors.damping_after_ms,
            self.motors.hold_after_ms,
            600_000.0,
        );
        check_range(p, "motors.damping_kd", self.motors.damping_kd, 0.0, 50.0);
        check_range(p, "motors.hold_kp", self.motors.hold_kp, 0.0, 500.0);
        check_range(p, "motors.hold_kd", self.motors.hold_kd, 0.0, 50.0);
        ipc_runtime::config::validate_table(p, "actuator", &self.actuator);
        ipc_runtime::config::validate_table(p, "lidar", &self.lidar);
        for (k, v) in [
            ("noise.gyro_rad_s", self.noise.gyro_rad_s),
            ("noise.accel_m_s2", self.noise.accel_m_s2),
            ("noise.joint_position_rad", self.noise.joint_position_rad),
            (
                "noise.joint_velocity_rad_s",
                self.noise.joint_velocity_rad_s,
            ),
            ("noise.foot_force_n", self.noise.foot_force_n),
        ] {
            check_range(p, k, v, 0.0, 100.0);
        }
    }
}

impl SimConfig {
    /// This config with the simulated robot of `trial` (an evaluation condition's) in
    /// place of its own physics and sensor errors; the rates, motors' fallbacks, noise,
    /// lidar and scenario stay.
    pub fn with_trial(mut self, trial: &crate::TrialSim) -> Self {
        let p = &trial.physics;
        self.physics.dt_s = p.dt_s;
        self.physics.ground_friction = p.ground_friction;
        self.physics.ground_friction_range = None;
        self.physics.latency_ms = p.latency_ms;
        self.physics.payload_kg = p.payload_kg;
        self.physics.payload_offset_m = p.payload_offset_m;
        self.actuator = p.actuator;
        self.sensor_errors = trial.sensor_errors;
        self
    }

    pub fn physics(&self) -> crate::PhysicsConfig {
        crate::PhysicsConfig {
            dt_s: self.physics.dt_s,
            solver_iterations: self.physics.solver_iterations,
            ground_friction: self.physics.ground_friction,
            damping_mode_kd: self.motors.damping_kd,
            actuator: self.actuator,
            latency_ms: self.physics.latency_ms,
            payload_kg: self.physics.payload_kg,
            payload_offset_m: self.physics.payload_offset_m,
            ..Default::default()
        }
    }
}
