//! `eval force-tolerance`: the paper's protocol (DeFazio et al., CoRL 2023, Table 2) in-process on the
//! simulation. Each trial commands 0.5 m/s forward for 5 s and pushes the trunk once: 25 to
//! 100 N in a random horizontal direction, for 0.25 to 0.5 s, starting 1 to 2 s in. A fall is
//! any part other than a foot touching the ground. Drift is the distance between where the
//! pushed robot ends and where the same controller ends without a push.

use std::path::Path;
use std::time::Instant;

use ipc_types::VelocityCommand;
use locomotion::mpc::{ModelBased, ModelBasedConfig};
use locomotion::Controller;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use sim::sensors::{SensorNoise, Sensors};
use sim::{MotorCommand, PhysicsConfig, SimRobot};

#[derive(Debug, Clone, Copy)]
pub struct Push {
    pub force_n: f64,
    pub direction_rad: f64,
    pub duration_s: f64,
    pub start_s: f64,
}

impl Push {
    pub fn draw(rng: &mut ChaCha8Rng) -> Push {
        Push {
            force_n: rng.random_range(25.0..=100.0),
            direction_rad: rng.random_range(0.0..std::f64::consts::TAU),
            duration_s: rng.random_range(0.25..=0.5),
            start_s: rng.random_range(1.0..=2.0),
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub struct Trial {
    pub seed: u64,
    pub push: Option<Push>,
    pub fell: bool,
    pub end_xy: [f64; 2],
}

pub fn model() -> RobotModel {
    RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )
    .expect("config/robots/a1.urdf")
}

/// Makes a fresh controller for one trial.
pub type MakeController = dyn Fn(&RobotModel) -> Box<dyn Controller> + Sync;

/// A controller fed the force estimator's newest valid estimate, as the stack feeds it
/// (`estimate/force` from the force-estimator process, which samples the states at 50 Hz and
/// sees every command sent): the paper's `learned` row, where the policy reads the force.
pub struct WithForceEstimate {
    inner: Box<dyn Controller>,
    estimator: force_estimator::Estimator,
    latest: Option<ipc_types::ForceEstimate>,
}

impl WithForceEstimate {
    pub fn new(inner: Box<dyn Controller>, estimator: force_estimator::Estimator) -> Self {
        Self {
            inner,
            estimator,
            latest: None,
        }
    }
}

impl Controller for WithForceEstimate {
    fn step(
        &mut self,
        s: &ipc_types::LowState,
        command: &VelocityCommand,
        _force: Option<&ipc_types::ForceEstimate>,
        dt_s: f64,
    ) -> ipc_types::LowCmd {
        if let Some(f) = self.estimator.on_low_state(s, command, dt_s) {
            if f.valid == 1 {
                self.latest = Some(f);
            }
        }
        let out = self.inner.step(s, command, self.latest.as_ref(), dt_s);
        self.estimator.on_low_cmd(&out);
        out
    }

    fn base_velocity(&self) -> [f64; 3] {
        self.inner.base_velocity()
    }
}

/// The model-based controller with its defaults.
pub fn model_based(model: &RobotModel) -> Box<dyn Controller> {
    Box::new(ModelBased::new(model, ModelBasedConfig::default()))
}

/// The learned controller's maker: the policy reading `force`'s estimate (the paper's
/// `learned`), or zero force without it (`learned-no-est`); with `trim`, inside
/// `locomotion::trim::TrackingTrim` as `locomotion --controller learned` runs it. The force
/// estimator sees the command as asked (the stack's force-estimator process reads
/// planner/cmd_vel), the policy the trimmed one.
pub fn learned(
    policy: &locomotion::policy::LearnedPolicy,
    force: Option<force_estimator::ForceCnn>,
    trim: bool,
) -> Box<MakeController> {
    let (actor, est) = (policy.actor.clone(), policy.velocity_estimator.clone());
    Box::new(move |m: &RobotModel| {
        let mut ctrl: Box<dyn Controller> =
            Box::new(locomotion::policy::LearnedPolicy::from_networks(
                actor.clone(),
                est.clone(),
                m.default_pose,
            ));
        if trim {
            ctrl = Box::new(locomotion::trim::TrackingTrim::new(
                ctrl,
                m,
                locomotion::trim::TrackingTrimConfig::default(),
            ));
        }
        match &force {
            Some(cnn) => Box::new(WithForceEstimate::new(
                ctrl,
                force_estimator::Estimator::new(cnn.clone(), m.default_pose),
            )),
            None => ctrl,
        }
    })
}

/// One trial of the controller `make` builds, on the simulated robot `physics` describes
/// (a [`sim::Condition`]'s, usually).
pub fn run_trial(
    model: &RobotModel,
    physics: PhysicsConfig,
    seed: u64,
    push: Option<Push>,
    make: &MakeController,
) -> Trial {
    let mut robot = SimRobot::new(model, physics);
    let mut sensors = Sensors::new(SensorNoise::default(), ChaCha8Rng::seed_from_u64(seed));
    let mut ctrl = make(model);
    let dt = robot.config().dt_s;
    robot.settle_in_default_pose(0.5);
    let command = VelocityCommand {
        vx_m_s: 0.5,
        ..Default::default()
    };
    let mut fell = false;
    for i in 0..(5.0 / dt) as usize {
        let t = i as f64 * dt;
        let force = match push {
            Some(p) if t >= p.start_s && t < p.start_s + p.duration_s => {
                Vector3::new(p.direction_rad.cos(), p.direction_rad.sin(), 0.0) * p.force_n
            }
            _ => Vector3::zeros(),
        };
        robot.set_external_force(force);
        let state = sensors.low_state(&robot);
        let low = ctrl.step(&state, &command, None, dt);
        robot.step_low_cmd(&low);
        if robot.non_foot_contact() {
            fell = true;
            break;
        }
    }
    let p = robot.base().position_m;
    Trial {
        seed,
        push,
        fell,
        end_xy: [p.x, p.y],
    }
}

pub struct Summary {
    pub trials: Vec<Trial>,
    pub fell: f64,
    pub drift_mean: f64,
    pub drift_sd: f64,
    pub reference_end: [f64; 2],
    pub wall_s: f64,
}

/// Runs `n` trials of one controller from `seed` on `threads` threads, printing progress.
/// Every controller meets the same pushes: trial k's push depends only on `seed` and k.
pub fn evaluate(
    n: usize,
    seed: u64,
    threads: usize,
    physics: PhysicsConfig,
    make: &MakeController,
) -> Summary {
    let model = model();
    let start = Instant::now();
    let reference = run_trial(&model, physics, seed, None, make);
    let model = &model;
    let trials: Vec<Trial> = crate::run_parallel(
        n,
        threads,
        |k| {
            let s = seed + 1 + k as u64;
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            run_trial(model, physics, s, Some(Push::draw(&mut rng)), make)
        },
        |d, n, eta, _| {
            if d % 50 == 0 || d == n {
                let el = start.elapsed().as_secs_f64();
                eprintln!("  {d}/{n} trials, {el:.0} s, eta {eta:.0} s");
            }
        },
    );
    let fell = trials.iter().filter(|t| t.fell).count() as f64 / trials.len().max(1) as f64;
    let drifts: Vec<f64> = trials
        .iter()
        .filter(|t| !t.fell)
        .map(|t| (t.end_xy[0] - reference.end_xy[0]).hypot(t.end_xy[1] - reference.end_xy[1]))
        .collect();
    let mean = drifts.iter().sum::<f64>() / drifts.len().max(1) as f64;
    let sd = (drifts.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / drifts.len().max(1) as f64)
        .sqrt();
    Summary {
        trials,
        fell,
        drift_mean: mean,
        drift_sd: sd,
        reference_end: reference.end_xy,
        wall_s: start.elapsed().as_secs_f64(),
    }
}

/// The trials as CSV.
pub fn csv(s: &Summary) -> String {
    let mut out = String::from(
        "seed,force_n,direction_rad,duration_s,start_s,fell,end_x_m,end_y_m,drift_m\n",
    );
    for t in &s.trials {
        let p = t.push.expect("pushed trials");
        let drift = (t.end_xy[0] - s.reference_end[0]).hypot(t.end_xy[1] - s.reference_end[1]);
        out.push_str(&format!(
            "{},{:.2},{:.4},{:.3},{:.3},{},{:.4},{:.4},{:.4}\n",
            t.seed,
            p.force_n,
            p.direction_rad,
            p.duration_s,
            p.start_s,
            u8::from(t.fell),
            t.end_xy[0],
            t.end_xy[1],
            drift
        ));
    }
    out
}

/// A plot of falls against push force (SVG): the share of trials that fell per 12.5 N bin.
pub fn svg(s: &Summary, controller: &str) -> String {
    let bins = 6;
    let mut fell = vec![0usize; bins];
    let mut total = vec![0usize; bins];
    for t in &s.trials {
        let f = t.push.expect("pushed").force_n;
        let b = (((f - 25.0) / 75.0) * bins as f64)
            .floor()
            .clamp(0.0, bins as f64 - 1.0) as usize;
        total[b] += 1;
        fell[b] += usize::from(t.fell);
    }
    let mut svg = String::from("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"480\" height=\"300\" font-family=\"sans-serif\" font-size=\"12\">\n");
    svg.push_str(&format!("<text x=\"10\" y=\"20\">force-tolerance: share fallen by push force ({controller}, {} trials)</text>\n", s.trials.len()));
    svg.push_str("<line x1=\"50\" y1=\"260\" x2=\"460\" y2=\"260\" stroke=\"black\"/><line x1=\"50\" y1=\"40\" x2=\"50\" y2=\"260\" stroke=\"black\"/>\n");
    for b in 0..bins {
        let share = if total[b] > 0 {
            fell[b] as f64 / total[b] as f64
        } else {
            0.0
        };
        let h = share * 200.0;
        let x = 60.0 + b as f64 * 65.0;
        svg.push_str(&format!(
            "<rect x=\"{x:.0}\" y=\"{:.0}\" width=\"50\" height=\"{h:.0}\" fill=\"steelblue\"/>\n",
            260.0 - h
        ));
        svg.push_str(&format!(
            "<text x=\"{x:.0}\" y=\"278\">{:.0}-{:.0} N</text>\n",
            25.0 + b as f64 * 12.5,
            37.5 + b as f64 * 12.5
        ));
        svg.push_str(&format!(
            "<text x=\"{x:.0}\" y=\"{:.0}\">{:.2}</text>\n",
            255.0 - h,
            share
        ));
    }
    svg.push_str("</svg>\n");
    svg
}

/// Times one model-based controller step (median, p99 in microseconds) on the states of a
/// 4 s walk, and one physics step of the same walk as the baseline.
pub fn bench_controller_step() -> ((f64, f64), (f64, f64)) {
    let model = model();
    let mut robot = SimRobot::new(&model, PhysicsConfig::default());
    let mut sensors = Sensors::new(SensorNoise::default(), ChaCha8Rng::seed_from_u64(1));
    let mut ctrl = ModelBased::new(&model, ModelBasedConfig::default());
    let dt = robot.config().dt_s;
    let command = VelocityCommand {
        vx_m_s: 0.5,
        ..Default::default()
    };
    let (mut ctrl_us, mut phys_us) = (Vec::new(), Vec::new());
    for _ in 0..(4.0 / dt) as usize {
        let state = sensors.low_state(&robot);
        let t0 = Instant::now();
        let low = ctrl.step(&state, &command, None, dt);
        ctrl_us.push(t0.elapsed().as_secs_f64() * 1e6);
        let cmds = MotorCommand::from_low_cmd(&low).unwrap_or([MotorCommand::DAMPING; 12]);
        let t1 = Instant::now();
        robot.step(&cmds);
        phys_us.push(t1.elapsed().as_secs_f64() * 1e6);
    }
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (
            crate::localisation::percentile(v, 50.0),
            crate::localisation::percentile(v, 99.0),
        )
    };
    (stats(&mut ctrl_us), stats(&mut phys_us))
}

/// Times one policy step of the learned controller's runtime (velocity estimator + actor at
/// the paper's sizes, untrained pseudo-random weights), median and p99 in microseconds.
pub fn bench_policy_step() -> (f64, f64) {
    use locomotion::policy::{LearnedPolicy, Mlp};
    let model = model();
    let robot = SimRobot::new(&model, PhysicsConfig::default());
    let mut sensors = Sensors::new(SensorNoise::default(), ChaCha8Rng::seed_from_u64(1));
    let state = sensors.low_state(&robot);
    let mut policy = LearnedPolicy::from_networks(
        Mlp::pseudo_random(&[48, 512, 256, 128, 12], 1),
        Mlp::pseudo_random(&[42, 128, 128, 3], 2),
        model.default_pose,
    );
    let command = VelocityCommand {
        vx_m_s: 0.5,
        ..Default::default()
    };
    let mut us = Vec::new();
    for _ in 0..2000 {
        let t0 = Instant::now();
        // A full policy period, so every call runs both networks.
        std::hint::black_box(policy.step(&state, &command, None, LearnedPolicy::POLICY_DT_S));
        us.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    us.sort_by(f64::total_cmp);
    (
        crate::localisation::percentile(&us, 50.0),
        crate::localisation::percentile(&us, 99.0),
    )
}
