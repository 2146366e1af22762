//! The learned-with-estimator row: the controller is fed the force estimator's estimate once
//! the estimator has its 25 states, and nothing before.

use std::path::Path;
use std::sync::{Arc, Mutex};

use eval::force_tolerance::WithForceEstimate;
use ipc_types::{ForceEstimate, LowCmd, LowState, VelocityCommand};
use locomotion::mpc::{ModelBased, ModelBasedConfig};
use locomotion::Controller;
use rand::SeedableRng;
use sim::sensors::{SensorNoise, Sensors};
use sim::{PhysicsConfig, SimRobot};

/// The model-based controller, noting what force it is handed at each step.
struct Recording {
    inner: ModelBased,
    seen: Arc<Mutex<Vec<Option<[f32; 3]>>>>,
}

impl Controller for Recording {
    fn step(
        &mut self,
        s: &LowState,
        c: &VelocityCommand,
        f: Option<&ForceEstimate>,
        dt: f64,
    ) -> LowCmd {
        self.seen.lock().unwrap().push(f.map(|f| f.value));
        self.inner.step(s, c, None, dt)
    }

    fn base_velocity(&self) -> [f64; 3] {
        self.inner.base_velocity()
    }
}

#[test]
fn the_wrapped_controller_reads_the_estimate_after_25_states() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model = eval::force_tolerance::model();
    let bytes = std::fs::read(root.join("config/models/force_estimator.safetensors")).unwrap();
    let cnn = force_estimator::ForceCnn::from_safetensors(&bytes).unwrap();
    let seen = Arc::new(Mutex::new(Vec::new()));
    let mut ctrl = WithForceEstimate::new(
        Box::new(Recording {
            inner: ModelBased::new(&model, ModelBasedConfig::default()),
            seen: seen.clone(),
        }),
        force_estimator::Estimator::new(cnn, model.default_pose),
    );
    let mut robot = SimRobot::new(&model, PhysicsConfig::default());
    robot.settle_in_default_pose(0.5);
    let mut sensors = Sensors::new(
        SensorNoise::default(),
        rand_chacha::ChaCha8Rng::seed_from_u64(5),
    );
    let walk = VelocityCommand {
        vx_m_s: 0.5,
        ..Default::default()
    };
    let dt = robot.config().dt_s;
    for _ in 0..500 {
        let s = sensors.low_state(&robot);
        let low = ctrl.step(&s, &walk, None, dt);
        robot.step_low_cmd(&low);
    }
    let seen = seen.lock().unwrap();
    let first = seen
        .iter()
        .position(|f| f.is_some())
        .expect("never fed an estimate");
    // The estimator samples at 50 Hz (every 10th 2 ms state, the first at once): its 25th
    // state is the 241st LowState.
    assert_eq!(first, 240, "first estimate at step {first}");
    assert!(seen[first..].iter().all(|f| f.is_some()));
    assert!(seen[first..]
        .iter()
        .any(|f| f.unwrap().iter().any(|v| *v != 0.0)));
}

/// The A1, the shipped learned policy and its co-trained force estimator.
fn shipped_learned() -> (
    robot_model::RobotModel,
    locomotion::policy::LearnedPolicy,
    force_estimator::ForceCnn,
) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model = eval::force_tolerance::model();
    let policy = locomotion::policy::LearnedPolicy::from_safetensors(
        &std::fs::read(root.join("config/models/policy.safetensors")).unwrap(),
        model.default_pose,
    )
    .unwrap();
    let cnn = force_estimator::ForceCnn::from_safetensors(
        &std::fs::read(root.join("config/models/policy_force_estimator.safetensors")).unwrap(),
    )
    .unwrap();
    (model, policy, cnn)
}

/// What the `learned` row runs, unpushed: the shipped policy fed its co-trained estimate walks
/// the trial's 0.5 m/s as it does fed zero (the walking tests in services/locomotion feed it
/// zero). An estimate that reads a tug in a plain walk would turn or slow it.
#[test]
fn the_shipped_policy_fed_its_estimate_walks_like_it_does_fed_zero() {
    let (model, policy, cnn) = shipped_learned();
    let with_estimate = eval::force_tolerance::learned(&policy, Some(cnn), false);
    let fed_zero = eval::force_tolerance::learned(&policy, None, false);
    for seed in [1, 2, 3] {
        let walk = eval::force_tolerance::Plan {
            command: ipc_types::VelocityCommand {
                vx_m_s: 0.5,
                ..Default::default()
            },
            pushes: [None, None],
        };
        let ideal = sim::Condition::Ideal.trial(seed);
        let a = eval::force_tolerance::run_trial(&model, &ideal, seed, &walk, &*with_estimate);
        let b = eval::force_tolerance::run_trial(&model, &ideal, seed, &walk, &*fed_zero);
        eprintln!(
            "seed {seed}: with the estimate ends at {:.2?}, fed zero at {:.2?}",
            a.end_xy, b.end_xy
        );
        assert!(!a.fell && !b.fell, "seed {seed}: fell ({a:?}, {b:?})");
        // 5 s at 0.5 m/s from a stand: about 2.4 m along x.
        let speed_m_s = a.end_xy[0] / 5.0;
        assert!(
            (speed_m_s - 0.5).abs() < 0.1 * 0.5,
            "seed {seed}: {speed_m_s:.3} m/s with the estimate"
        );
        let apart_m = (a.end_xy[0] - b.end_xy[0]).hypot(a.end_xy[1] - b.end_xy[1]);
        assert!(
            apart_m < 0.1 * b.end_xy[0].abs(),
            "seed {seed}: {apart_m:.2} m from where it ends fed zero"
        );
    }
}

/// Walks the learned controller whole, as `locomotion --controller learned` runs it in the
/// stack: the shipped policy inside the tracking trim, reading its co-trained estimate (the
/// walking tests in services/locomotion feed it zero). Returns the mean body vy and wz after
/// the first 2 s of 10.
fn walk_fed_its_estimate(cmd: [f32; 3], seed: u64) -> (f64, f64) {
    let (model, policy, cnn) = shipped_learned();
    let make = eval::force_tolerance::learned(&policy, Some(cnn), true);
    let mut robot = SimRobot::new(&model, PhysicsConfig::default());
    let mut sensors = Sensors::new(
        SensorNoise::default(),
        rand_chacha::ChaCha8Rng::seed_from_u64(seed),
    );
    let mut ctrl = make(&model);
    robot.settle_in_default_pose(0.5);
    let command = VelocityCommand {
        vx_m_s: cmd[0],
        vy_m_s: cmd[1],
        wz_rad_s: cmd[2],
        ..Default::default()
    };
    let dt = robot.config().dt_s;
    let (mut vy, mut wz, mut n) = (0.0, 0.0, 0usize);
    for i in 0..(10.0 / dt) as usize {
        let s = sensors.low_state(&robot);
        let low = ctrl.step(&s, &command, None, dt);
        robot.step_low_cmd(&low);
        assert!(!robot.non_foot_contact(), "cmd {cmd:?}: fell");
        if i as f64 * dt > 2.0 {
            let b = robot.base();
            vy += (b.orientation.inverse() * b.linear_velocity_world_m_s).y;
            wz += b.angular_velocity_world_rad_s.z;
            n += 1;
        }
    }
    let (vy, wz) = (vy / n as f64, wz / n as f64);
    eprintln!("cmd {cmd:?} seed {seed}: vy {vy:.3} wz {wz:.3}");
    (vy, wz)
}

/// It crabs at the walking tests' 0.3 m/s both ways within their 10%: an estimate that read
/// the crab as a tug would throw the trim off.
#[test]
fn the_learned_controller_fed_its_estimate_crabs_as_asked() {
    for (vy_asked, seed) in [(0.3f32, 5u64), (-0.3, 6)] {
        let (vy, _) = walk_fed_its_estimate([0.0, vy_asked, 0.0], seed);
        let want = vy_asked as f64;
        assert!(
            (vy - want).abs() < 0.1 * want.abs(),
            "seed {seed}: vy {vy:.3} of {want}"
        );
    }
}

/// Turning in place, fed its estimate, inside the trim (learned-v15 did not: 0.899 of 1 rad/s
/// where the trim took its command; learned-v18 turns 0.997 and -1.000).
#[test]
fn the_learned_controller_fed_its_estimate_turns_in_place_as_asked() {
    for (wz_asked, seed) in [(1.0f32, 7u64), (-1.0, 8)] {
        let (_, wz) = walk_fed_its_estimate([0.0, 0.0, wz_asked], seed);
        let want = wz_asked as f64;
        assert!(
            (wz - want).abs() < 0.1 * want.abs(),
            "seed {seed}: wz {wz:.3} of {want}"
        );
    }
}
