//! Which part of the realistic actuator model costs a controller what: the paper's push
//! protocol (`eval force-tolerance`) on the model-based controller with the ideal motor, each
//! effect of `sim::ActuatorConfig` alone, and all of them.
//!
//!     cargo run --release -p eval --example actuator_ablation -- 200   # trials per row
//!
//! Same seed, so every row meets the same pushes. Prints one line per row:
//! `ablation actuator=NAME trials=N fell=X ci95=LO..HI drift_mean=M`.

use eval::force_tolerance as ft;
use sim::{ActuatorConfig, PhysicsConfig};

fn main() {
    let trials: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(200);
    let ideal = ActuatorConfig::IDEAL;
    let real = ActuatorConfig::default();
    let only = |f: &dyn Fn(&mut ActuatorConfig)| {
        let mut a = ActuatorConfig {
            ideal: false,
            armature_kg_m2: 0.0,
            coulomb_friction_nm: 0.0,
            viscous_friction_nm_s_per_rad: 0.0,
            hip_viscous_friction_nm_s_per_rad: 0.0,
            quantise_gains: false,
            // The envelope's slope off: a no-load speed no joint reaches.
            no_load_speed_rad_s: 1e6,
            ..real
        };
        f(&mut a);
        a
    };
    let rows: Vec<(&str, ActuatorConfig)> = vec![
        ("ideal", ideal),
        (
            "envelope",
            only(&|a| a.no_load_speed_rad_s = real.no_load_speed_rad_s),
        ),
        (
            "armature",
            only(&|a| a.armature_kg_m2 = real.armature_kg_m2),
        ),
        (
            "viscous",
            only(&|a| {
                a.viscous_friction_nm_s_per_rad = real.viscous_friction_nm_s_per_rad;
                a.hip_viscous_friction_nm_s_per_rad = real.hip_viscous_friction_nm_s_per_rad;
            }),
        ),
        (
            "coulomb",
            only(&|a| a.coulomb_friction_nm = real.coulomb_friction_nm),
        ),
        ("quantised", only(&|a| a.quantise_gains = true)),
        ("all", real),
    ];
    for (name, actuator) in rows {
        let physics = PhysicsConfig {
            actuator,
            ..PhysicsConfig::default()
        };
        let sim = sim::TrialSim {
            physics,
            sensor_errors: sim::sensors::SensorErrors::NONE,
        };
        let s = ft::evaluate_on(
            trials,
            sim::seeds::EVALUATION.start,
            2,
            &|_| sim,
            false,
            ft::PushKind::Paper,
            &ft::model_based,
        );
        let falls = s.trials.iter().filter(|t| t.fell).count();
        let (lo, hi) = eval::wilson_interval_95(falls, trials);
        println!(
            "ablation actuator={name} trials={trials} fell={:.3} ci95={lo:.3}..{hi:.3} drift_mean={:.3}",
            s.fell, s.drift_mean
        );
    }
}
