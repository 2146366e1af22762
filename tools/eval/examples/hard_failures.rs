//! Why the model-based controller fails the authors' health check on the `hard` condition:
//! for the paper's push on tuning seeds (the training range, never the evaluation's), which
//! criterion trips first (roll, pitch, height, contact) and how the falls spread over the
//! push's force.
//!
//!     cargo run --release -p eval --example hard_failures -- [TRIALS] [FIRST_SEED] [paper|none]

use eval::force_tolerance::{self, PushKind, TILT_PITCH_RAD, TILT_ROLL_RAD};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let trials: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(100);
    let first: u64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(1);
    sim::seeds::check_tuning(first, trials).expect("tuning seeds only");
    let model = force_tolerance::model();
    // Gains to try, from the environment (MB_<FIELD>=value): the tuning probe's knobs.
    let config = tuned(locomotion::mpc::ModelBasedConfig::default());
    println!("{config:?}");
    let make = move |m: &robot_model::RobotModel| -> Box<dyn locomotion::Controller> {
        Box::new(locomotion::mpc::ModelBased::new(m, config))
    };
    let condition = sim::Condition::Hard;
    let kind = match args.get(3).map(String::as_str) {
        Some("none") => PushKind::None,
        _ => PushKind::Paper,
    };
    let results = eval::run_parallel(
        trials,
        2,
        |k| {
            let s = first + k as u64;
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            let plan = kind.plan(&mut rng);
            let mut sim = condition.trial(s);
            // The physics' solver iterations (MB_SOLVER_ITERATIONS): what accuracy the walk needs.
            if let Some(n) = std::env::var("MB_SOLVER_ITERATIONS")
                .ok()
                .and_then(|v| v.parse().ok())
            {
                sim.physics.solver_iterations = n;
            }
            let t = force_tolerance::run_trial(&model, &sim, s, &plan, &make);
            (
                plan.first_push().unwrap_or(force_tolerance::Push {
                    force_n: 0.0,
                    direction_rad: 0.0,
                    elevation_rad: 0.0,
                    duration_s: 0.0,
                    start_s: 0.0,
                    at_handle: false,
                }),
                t,
            )
        },
        |_, _, _, _| {},
    );
    let mut by_force = [[0usize; 3]; 4];
    let (mut roll, mut pitch, mut both, mut contact) = (0, 0, 0, 0);
    for (push, t) in &results {
        let bin = (((push.force_n - 25.0) / 18.75) as usize).min(3);
        by_force[bin][0] += 1;
        by_force[bin][1] += t.fell_tilt as usize;
        by_force[bin][2] += t.fell as usize;
        let r = t.peak_roll_rad > TILT_ROLL_RAD;
        let p = t.peak_pitch_rad > TILT_PITCH_RAD;
        roll += (r && !p) as usize;
        pitch += (p && !r) as usize;
        both += (p && r) as usize;
        contact += t.fell as usize;
        println!(
            "seed {} force {:5.1} N dir {:4.0} deg dur {:.2} s  peak roll {:.3} pitch {:.3}  tilt {} contact {}",
            t.seed,
            push.force_n,
            push.direction_rad.to_degrees(),
            push.duration_s,
            t.peak_roll_rad,
            t.peak_pitch_rad,
            t.fell_tilt,
            t.fell
        );
    }
    println!(
        "trials {trials}: roll only {roll}, pitch only {pitch}, both {both}, contact {contact}"
    );
    for (b, [n, tilt, fell]) in by_force.iter().enumerate() {
        println!(
            "force {:.0}-{:.0} N: {n} trials, tilt {tilt}, contact {fell}",
            25.0 + 18.75 * b as f64,
            25.0 + 18.75 * (b + 1) as f64
        );
    }
}

fn tuned(mut c: locomotion::mpc::ModelBasedConfig) -> locomotion::mpc::ModelBasedConfig {
    let values = |k: &str| -> Option<Vec<f64>> {
        let v = std::env::var(format!("MB_{k}")).ok()?;
        Some(v.split(',').map(|p| p.parse().expect(k)).collect())
    };
    for (k, field) in [
        ("RAIBERT", &mut c.raibert_gain),
        ("PERIOD", &mut c.gait_period_s),
        ("SWING_HEIGHT", &mut c.swing_height_m),
        ("HEIGHT", &mut c.body_height_m),
        ("MU", &mut c.qp.mu),
        ("LATENCY", &mut c.latency_compensation_s),
        ("LATENCY_WALKING", &mut c.latency_compensation_walking),
    ] {
        if let Some(v) = values(k) {
            *field = v[0];
        }
    }
    for (k, field) in [
        ("KP_ORI", &mut c.kp_orientation),
        ("KD_ANG", &mut c.kd_angular),
        ("KD_VEL", &mut c.kd_velocity),
        ("KI", &mut c.ki_height_roll_pitch),
    ] {
        if let Some(v) = values(k) {
            *field = [v[0], v[1], v[2]];
        }
    }
    // A push-recovery preset to start from (MB_REC=off|stiffen|quick-steps|both|pitched;
    // default the shipped, pitched), then its fields.
    use locomotion::mpc::PushRecoveryConfig as Recovery;
    match std::env::var("MB_REC").as_deref() {
        Ok("off") => c.recovery = Recovery::OFF,
        Ok("pitched") | Err(_) => c.recovery = Recovery::PITCHED,
        Ok("stiffen") => c.recovery = Recovery::STIFFEN,
        Ok("quick-steps") => c.recovery = Recovery::QUICK_STEPS,
        Ok("both") => c.recovery = Recovery::STIFFEN_AND_STEP,
        Ok(other) => panic!("MB_REC={other}: off, stiffen, quick-steps, both or pitched"),
    }
    let r = &mut c.recovery;
    if let Some(v) = values("REC_V") {
        (r.velocity_error_start_m_s, r.velocity_error_full_m_s) = (v[0], v[1]);
    }
    if let Some(v) = values("REC_TILT") {
        (r.tilt_start_rad, r.tilt_full_rad) = (v[0], v[1]);
    }
    for (k, field) in [
        ("REC_RELEASE", &mut r.release_s),
        ("REC_FILTER", &mut r.filter_s),
        ("REC_CAP", &mut r.max_horizontal_accel_m_s2),
        ("REC_SPEEDUP", &mut r.gait_speedup),
        ("REC_RAIBERT", &mut r.raibert_gain),
        ("REC_ROLL_SCALE", &mut r.roll_tilt_scale),
    ] {
        if let Some(v) = values(k) {
            *field = v[0];
        }
    }
    if let Some(v) = values("REC_W") {
        r.qp_roll_pitch_weight = [v[0], v[1]];
    }
    for (k, field) in [
        ("REC_KP_ORI", &mut r.kp_orientation),
        ("REC_KD_ANG", &mut r.kd_angular),
    ] {
        if let Some(v) = values(k) {
            *field = [v[0], v[1], v[2]];
        }
    }
    if let Some(v) = values("W_TORQUE") {
        c.qp.weights[3] = v[0];
        c.qp.weights[4] = v[0];
    }
    c
}
