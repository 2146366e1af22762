//! The model-based controller under steady combined commands: for each (vx, vy, wz), 3 walks
//! of 12 s; prints falls, the largest roll and pitch, and the tracked velocities.
//!
//!     cargo run --release -p eval --example commands

use ipc_types::VelocityCommand;
use locomotion::mpc::{ModelBased, ModelBasedConfig};
use locomotion::Controller;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim::sensors::{SensorNoise, Sensors};
use sim::{PhysicsConfig, SimRobot};

fn main() {
    let model = eval::force_tolerance::model();
    let grid: &[(f32, f32, f32)] = &[
        (0.5, 0.0, 0.0),
        (0.5, 0.15, 0.0),
        (0.5, 0.0, 0.3),
        (0.5, 0.15, 0.3),
        (0.5, 0.15, -0.3),
        (0.5, 0.0, 0.8),
        (0.3, 0.0, 1.0),
        (0.0, 0.0, 1.0),
        (0.0, 0.15, 0.0),
        (0.3, 0.1, 0.5),
    ];
    for &(vx, vy, wz) in grid {
        let mut falls = 0;
        let (mut roll_max, mut pitch_max) = (0.0f64, 0.0f64);
        let mut v_sum = [0.0f64; 3];
        let mut n = 0.0;
        for seed in 1..=3u64 {
            let mut robot = SimRobot::new(&model, PhysicsConfig::default());
            let mut sensors = Sensors::new(SensorNoise::default(), ChaCha8Rng::seed_from_u64(seed));
            let mut ctrl = ModelBased::new(&model, ModelBasedConfig::default());
            robot.settle_in_default_pose(0.5);
            let cmd = VelocityCommand {
                vx_m_s: vx,
                vy_m_s: vy,
                wz_rad_s: wz,
                ..Default::default()
            };
            for i in 0..6000 {
                let s = sensors.low_state(&robot);
                let low = ctrl.step(&s, &cmd, None, 0.002);
                robot.step_low_cmd(&low);
                if robot.non_foot_contact() {
                    falls += 1;
                    break;
                }
                if i > 1500 {
                    let b = robot.base();
                    let (r, p, _) = b.orientation.euler_angles();
                    roll_max = roll_max.max(r.abs());
                    pitch_max = pitch_max.max(p.abs());
                    let vb = b.orientation.inverse() * b.linear_velocity_world_m_s;
                    v_sum[0] += vb.x;
                    v_sum[1] += vb.y;
                    v_sum[2] += b.angular_velocity_world_rad_s.z;
                    n += 1.0;
                }
            }
        }
        println!(
            "cmd ({vx:.2}, {vy:.2}, {wz:.2}): falls {falls}/3, roll max {roll_max:.2}, pitch max {pitch_max:.2}, tracked ({:.2}, {:.2}, {:.2})",
            v_sum[0] / n,
            v_sum[1] / n,
            v_sum[2] / n
        );
    }
}
