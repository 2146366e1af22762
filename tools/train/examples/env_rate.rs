//! How fast one training environment steps on one core: policy steps per second with the
//! paper's settings (pushes, noise), the robot holding the default pose. Prints the median and
//! the slowest of five runs of 1000 steps, and the physics alone (the same 10 physics steps per
//! policy step without the environment's work) as the baseline.
//!   cargo run --release -p train --example env_rate

use std::path::Path;
use std::time::Instant;

use robot_model::RobotModel;
use train::policy_env::{PolicyEnv, PolicyEnvConfig};

fn main() {
    let model = RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )
    .expect("config/robots/a1.urdf");
    let mut env_rates = Vec::new();
    let mut physics_rates = Vec::new();
    for run in 0..5u64 {
        let mut env = PolicyEnv::new(&model, PolicyEnvConfig::default(), run);
        let t = Instant::now();
        for _ in 0..1000 {
            let _ = env.observation([0.0; 3], [0.0; 3]);
            let s = env.step(&[0.0; 12]);
            if s.terminated || s.truncated {
                env = PolicyEnv::new(&model, PolicyEnvConfig::default(), run + 100);
            }
        }
        env_rates.push(1000.0 / t.elapsed().as_secs_f64());
        let mut robot = sim::SimRobot::new(&model, sim::PhysicsConfig::default());
        let cmd = neural_net::observation::action_to_low_cmd(&[0.0; 12], &model.default_pose);
        let t = Instant::now();
        for _ in 0..10_000 {
            robot.step_low_cmd(&cmd);
        }
        physics_rates.push(1000.0 / t.elapsed().as_secs_f64());
    }
    let sorted = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v
    };
    let (e, p) = (sorted(env_rates), sorted(physics_rates));
    println!(
        "env_rate policy_steps_per_s median={:.0} slowest={:.0}; physics alone median={:.0} slowest={:.0}; ratio env/physics median={:.2}",
        e[2], e[0], p[2], p[0], e[2] / p[2]
    );
}
