//! The trunk's pitch and roll over one 5 s walk of the model-based controller, on a
//! condition and a tuning seed, unpushed or with that seed's paper push: where a
//! health-check margin goes.
//!
//!     cargo run --release -p eval --example pitch_trace -- [CONDITION] [SEED] [none|paper]

use eval::force_tolerance;
use ipc_types::VelocityCommand;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sim::sensors::{SensorNoise, Sensors};
use sim::SimRobot;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let condition: sim::Condition = args
        .get(1)
        .map(|a| clap::ValueEnum::from_str(a, true).expect("a condition"))
        .unwrap_or(sim::Condition::Hard);
    let seed: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(1);
    sim::seeds::check_training(seed).expect("tuning seeds only");
    let model = force_tolerance::model();
    let trial = condition.trial(seed);
    let mut robot = SimRobot::new(&model, trial.physics);
    let mut sensors = Sensors::with_errors(
        SensorNoise::default(),
        trial.sensor_errors,
        ChaCha8Rng::seed_from_u64(seed),
    );
    let mut ctrl = force_tolerance::model_based(&model);
    let dt = robot.config().dt_s;
    robot.settle_in_default_pose(0.5);
    let cmd = VelocityCommand {
        vx_m_s: 0.5,
        ..Default::default()
    };
    let push = (args.get(3).map(String::as_str) == Some("paper")).then(|| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        eval::force_tolerance::PushKind::Paper
            .plan(&mut rng)
            .first_push()
            .unwrap()
    });
    let (mut sum_p, mut max_p, mut n) = (0.0, 0.0f64, 0);
    for i in 0..(5.0 / dt) as usize {
        let t = i as f64 * dt;
        let f = push.and_then(|p| p.force_at(t)).unwrap_or_default();
        robot.set_external_force(f);
        let state = sensors.low_state(&robot);
        let low = ctrl.step(&state, &cmd, None, dt);
        robot.step_low_cmd(&low);
        let (roll, pitch, _) = robot.base().orientation.euler_angles();
        if i % 25 == 0 {
            println!(
                "t {:.2} roll {roll:+.3} pitch {pitch:+.3} z {:.3} vx {:+.2} vy {:+.2} push {:.0} {:.0}",
                i as f64 * dt,
                robot.base().position_m.z,
                robot.base().linear_velocity_world_m_s.x,
                robot.base().linear_velocity_world_m_s.y,
                f.x,
                f.y
            );
        }
        if i as f64 * dt > 1.0 {
            sum_p += pitch;
            n += 1;
            max_p = max_p.max(pitch.abs());
        }
    }
    println!(
        "after 1 s: mean pitch {:+.3}, peak |pitch| {max_p:.3}",
        sum_p / n as f64
    );
}
