//! Sideways pushes on the model-based controller while it walks at 0.5 m/s: how many of 16
//! trials fall, with the defaults and with the gait and roll gains it had before.
//!
//!     cargo run --release -p eval --example lateral -- 50     # push force, N
//!
//! Each trial pushes the trunk sideways (alternating sides) for 0.25 to 0.5 s, starting 2 to
//! 2.9 s in; a fall is any non-foot part touching the ground.

use ipc_types::VelocityCommand;
use locomotion::mpc::{ModelBased, ModelBasedConfig};
use locomotion::Controller;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim::sensors::{SensorNoise, Sensors};
use sim::{PhysicsConfig, SimRobot};

fn trial(
    model: &robot_model::RobotModel,
    cfg: ModelBasedConfig,
    fy: f64,
    dur: f64,
    start: f64,
    seed: u64,
) -> Option<(f64, Vec<String>, f64, f64)> {
    let mut robot = SimRobot::new(model, PhysicsConfig::default());
    let mut sensors = Sensors::new(SensorNoise::default(), ChaCha8Rng::seed_from_u64(seed));
    let mut ctrl = ModelBased::new(model, cfg);
    let dt = 0.002;
    robot.settle_in_default_pose(0.5);
    let cmd = VelocityCommand {
        vx_m_s: 0.5,
        ..Default::default()
    };
    for i in 0..2500 {
        let t = i as f64 * dt;
        let f = if t >= start && t < start + dur {
            Vector3::new(0.0, fy, 0.0)
        } else {
            Vector3::zeros()
        };
        robot.set_external_force(f);
        let s = sensors.low_state(&robot);
        let low = ctrl.step(&s, &cmd, None, dt);
        robot.step_low_cmd(&low);
        if robot.non_foot_contact() {
            let (r, p, _) = robot.base().orientation.euler_angles();
            return Some((t, robot.ground_contacts(), r, p));
        }
    }
    None
}

fn main() {
    let model =
        robot_model::RobotModel::from_urdf_file(std::path::Path::new("config/robots/a1.urdf"))
            .unwrap();
    let args: Vec<String> = std::env::args().collect();
    let fy: f64 = args.get(1).map(|a| a.parse().unwrap()).unwrap_or(50.0);
    let base = ModelBasedConfig::default();
    let mut variants: Vec<(String, ModelBasedConfig)> = vec![];
    variants.push(("defaults".into(), base));
    let slow = ModelBasedConfig {
        gait_period_s: 0.3,
        kp_orientation: [300.0, 300.0, 80.0],
        kd_angular: [25.0, 25.0, 20.0],
        ..base
    };
    variants.push(("before: 0.3 s trot, roll 300/25".into(), slow));
    for (name, cfg) in variants {
        let mut falls = 0;
        let mut desc = Vec::new();
        for seed in 0..16u64 {
            let sign = if seed % 2 == 0 { 1.0 } else { -1.0 };
            let dur = 0.25 + 0.25 * (seed as f64 / 15.0);
            let start = 2.0 + 0.06 * seed as f64;
            if let Some((t, c, r, p)) = trial(&model, cfg, sign * fy, dur, start, seed) {
                falls += 1;
                if desc.len() < 2 {
                    desc.push(format!(
                        "t={:.2}(push {:.2}) {:?} roll {:.2} pitch {:.2}",
                        t, start, c, r, p
                    ));
                }
            }
        }
        println!("{name}: {falls}/16 fell {desc:?}");
    }
}
