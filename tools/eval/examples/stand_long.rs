//! Walks the model-based controller on the `hard` robot for 4 s, then commands zero and
//! leaves it standing: when (if) it falls, and how far it creeps, with the push check reading
//! the trunk speed unfiltered (the default: it trots in place for good) and filtered over
//! 50 ms (it stands still).
//!
//!     cargo run --release -p eval --example stand_long -- 6 200   # trials, seconds standing
//!
//! `SEED=S TRACE=1 FROM=T EVERY=N` prints the trunk every N steps from T s after the stop.

use ipc_types::VelocityCommand;
use locomotion::mpc::{ModelBased, ModelBasedConfig};
use locomotion::Controller;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim::condition::Condition;
use sim::sensors::{SensorNoise, Sensors};
use sim::SimRobot;

fn main() {
    let model = eval::force_tolerance::model();
    let args: Vec<String> = std::env::args().collect();
    let trials: u64 = args.get(1).map_or(8, |a| a.parse().unwrap());
    let stand_s: f64 = args.get(2).map_or(240.0, |a| a.parse().unwrap());
    let first: u64 = std::env::var("SEED").map_or(9000, |v| v.parse().unwrap());
    for (k, filter_s) in (0..trials).flat_map(|k| [(k, 0.0), (k, 0.05)]) {
        let seed = first + k;
        let trial = Condition::Hard.trial(seed);
        let mut robot = SimRobot::new(&model, trial.physics);
        let mut sensors = Sensors::with_errors(
            SensorNoise::default(),
            trial.sensor_errors,
            ChaCha8Rng::seed_from_u64(seed),
        );
        let mut ctrl = ModelBased::new(
            &model,
            ModelBasedConfig {
                push_speed_filter_s: filter_s,
                ..Default::default()
            },
        );
        let dt = robot.config().dt_s;
        robot.settle_in_default_pose(0.5);
        let walk_s = 4.0;
        let mut at_stop = None;
        let mut fell = None;
        for i in 0..((walk_s + stand_s) / dt) as usize {
            let t = i as f64 * dt;
            let cmd = if t < walk_s {
                VelocityCommand {
                    vx_m_s: 0.5,
                    ..Default::default()
                }
            } else {
                VelocityCommand::default()
            };
            if t >= walk_s && at_stop.is_none() {
                at_stop = Some(robot.base().position_m);
            }
            if std::env::var("TRACE").is_ok()
                && t > walk_s + std::env::var("FROM").map_or(0.0, |v| v.parse().unwrap())
                && i % std::env::var("EVERY").map_or(500, |v| v.parse().unwrap()) == 0
            {
                let b = robot.base();
                let (r, p, y) = b.orientation.euler_angles();
                println!(
                    "  t {:6.1} z {:.3} roll {:+.3} pitch {:+.3} yaw {:+.2} v {:.3}",
                    t - walk_s,
                    b.position_m.z,
                    r,
                    p,
                    y,
                    b.linear_velocity_world_m_s.xy().norm(),
                );
            }
            let s = sensors.low_state(&robot);
            let low = ctrl.step(&s, &cmd, None, dt);
            robot.step_low_cmd(&low);
            if robot.non_foot_contact() {
                fell = Some(t - walk_s);
                break;
            }
        }
        let creep = (robot.base().position_m - at_stop.unwrap()).xy().norm();
        println!(
            "seed {seed} filter {filter_s:.2} s: {} crept {creep:.2} m",
            fell.map_or(format!("up after {stand_s:.0} s,"), |f| format!(
                "FELL {f:.1} s after the stop,"
            ))
        );
    }
}
