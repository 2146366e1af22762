//! `eval force-tolerance`: the paper's protocol (DeFazio et al., CoRL 2023, Table 2) in-process on the
//! simulation. Each trial commands 0.5 m/s forward for 5 s and pushes the trunk once: 25 to
//! 100 N in a random horizontal direction, for 0.25 to 0.5 s, starting 1 to 2 s in. A fall is
//! any part other than a foot touching the ground (`fell_contact`); the authors' health check
//! (`fell_tilt`) is recorded beside it. Drift is the distance between where the pushed robot
//! ends and where the same controller ends without a push. [`PushKind`] adds the held-out
//! disturbances `eval robustness` judges on.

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
use sim::{MotorCommand, PhysicsConfig, SimRobot, TrialSim};

/// One push on the trunk: a force of `force_n` for `duration_s` from `start_s`, heading
/// `direction_rad` in the world's horizontal plane and tilted up by `elevation_rad`; at the
/// trunk's centre of mass, or with `at_handle` at the handle's attachment point (where a
/// leash pulls, so the push also turns the trunk).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    pub force_n: f64,
    pub direction_rad: f64,
    pub elevation_rad: f64,
    pub duration_s: f64,
    pub start_s: f64,
    pub at_handle: bool,
}

impl Push {
    /// The paper's push: 25 to 100 N, any horizontal direction, 0.25 to 0.5 s, 1 to 2 s in.
    pub fn draw(rng: &mut ChaCha8Rng) -> Push {
        Push {
            force_n: rng.random_range(25.0..=100.0),
            direction_rad: rng.random_range(0.0..std::f64::consts::TAU),
            elevation_rad: 0.0,
            duration_s: rng.random_range(0.25..=0.5),
            start_s: rng.random_range(1.0..=2.0),
            at_handle: false,
        }
    }

    /// The force at time `t`, if the push is on.
    pub fn force_at(&self, t: f64) -> Option<Vector3<f64>> {
        (t >= self.start_s && t < self.start_s + self.duration_s).then(|| {
            let (se, ce) = self.elevation_rad.sin_cos();
            Vector3::new(
                ce * self.direction_rad.cos(),
                ce * self.direction_rad.sin(),
                se,
            ) * self.force_n
        })
    }
}

/// Which disturbance a trial meets. `paper` is the paper's protocol, which the shipped
/// controllers were tuned and trained on; the other three are held out: no training or
/// tuning command may use them (docs/robustness.md, "Push kinds").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum PushKind {
    /// The paper's trunk push while walking straight at 0.5 m/s.
    Paper,
    /// A leash pull at the handle's attachment point (behind and above the trunk's centre),
    /// 25 to 100 N with an upward component of 10 to 35 degrees, walking straight.
    Handle,
    /// The paper's push while turning (0.4 m/s and +-0.6 rad/s) or walking sideways
    /// (+-0.3 m/s), starting 1.5 to 2.5 s in, once the gait has settled into the motion.
    Turning,
    /// Two of the paper's pushes in independent directions, the second 0.2 to 0.6 s after
    /// the first ends, before the robot has recovered.
    Double,
    /// No push: the paper's 5 s walk alone, the baseline that says whether a controller
    /// walks on a condition at all (not among the default kinds).
    None,
}

/// The motions `turning` draws from: (vx, vy, yaw rate).
const TURNING_COMMANDS: [(f32, f32, f32); 4] = [
    (0.4, 0.0, 0.6),
    (0.4, 0.0, -0.6),
    (0.0, 0.3, 0.0),
    (0.0, -0.3, 0.0),
];

impl PushKind {
    pub const ALL: [PushKind; 4] = [
        PushKind::Paper,
        PushKind::Handle,
        PushKind::Turning,
        PushKind::Double,
    ];

    pub fn name(self) -> &'static str {
        match self {
            PushKind::Paper => "paper",
            PushKind::Handle => "handle",
            PushKind::Turning => "turning",
            PushKind::Double => "double",
            PushKind::None => "none",
        }
    }

    /// Every command a trial of this kind may walk with.
    pub fn commands(self) -> Vec<VelocityCommand> {
        match self {
            PushKind::Turning => TURNING_COMMANDS.iter().map(|c| command(*c)).collect(),
            _ => vec![command((0.5, 0.0, 0.0))],
        }
    }

    /// Draws one trial's plan. The paper's kind draws exactly what it always drew, so its
    /// trials repeat older runs push for push.
    pub fn plan(self, rng: &mut ChaCha8Rng) -> Plan {
        let straight = command((0.5, 0.0, 0.0));
        match self {
            PushKind::Paper => Plan {
                command: straight,
                pushes: [Some(Push::draw(rng)), None],
            },
            PushKind::Handle => {
                let mut p = Push::draw(rng);
                p.elevation_rad = rng.random_range(10f64.to_radians()..=35f64.to_radians());
                p.at_handle = true;
                Plan {
                    command: straight,
                    pushes: [Some(p), None],
                }
            }
            PushKind::Turning => {
                let mut p = Push::draw(rng);
                p.start_s = rng.random_range(1.5..=2.5);
                let c = TURNING_COMMANDS[rng.random_range(0..TURNING_COMMANDS.len())];
                Plan {
                    command: command(c),
                    pushes: [Some(p), None],
                }
            }
            PushKind::None => Plan {
                command: straight,
                pushes: [None, None],
            },
            PushKind::Double => {
                let first = Push::draw(rng);
                let mut second = Push::draw(rng);
                second.start_s = first.start_s + first.duration_s + rng.random_range(0.2..=0.6);
                Plan {
                    command: straight,
                    pushes: [Some(first), Some(second)],
                }
            }
        }
    }
}

fn command((vx, vy, wz): (f32, f32, f32)) -> VelocityCommand {
    VelocityCommand {
        vx_m_s: vx,
        vy_m_s: vy,
        wz_rad_s: wz,
        ..Default::default()
    }
}

/// What one trial does: the command it walks with and its pushes.
#[derive(Debug, Clone, Copy)]
pub struct Plan {
    pub command: VelocityCommand,
    pub pushes: [Option<Push>; 2],
}

impl Plan {
    /// The same walk without its pushes (the drift reference).
    pub fn unpushed(&self) -> Plan {
        Plan {
            command: self.command,
            pushes: [None, None],
        }
    }

    /// The first push (every pushed plan has one).
    pub fn first_push(&self) -> Option<Push> {
        self.pushes[0]
    }
}

/// The authors' health check (their evaluation script): a trunk rolled more than 0.4 rad,
/// pitched more than 0.2 rad, or higher than 0.35 m is not healthy.
pub const TILT_ROLL_RAD: f64 = 0.4;
pub const TILT_PITCH_RAD: f64 = 0.2;
pub const TILT_HEIGHT_M: f64 = 0.35;

#[derive(Debug, Clone, Copy)]
pub struct Trial {
    pub seed: u64,
    pub plan: Plan,
    /// A part other than a foot touched the ground (the project's criterion; the trial
    /// stops there).
    pub fell: bool,
    /// The authors' health check failed at some step ([`TILT_ROLL_RAD`] and friends).
    pub fell_tilt: bool,
    pub peak_roll_rad: f64,
    pub peak_pitch_rad: f64,
    pub end_xy: [f64; 2],
    /// Distance from where the same walk ends unpushed (None: it fell, or the reference did).
    pub drift_m: Option<f64>,
}

impl Trial {
    /// The trial's (first) push.
    pub fn push(&self) -> Option<Push> {
        self.plan.first_push()
    }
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

/// One trial of the controller `make` builds, on the simulated robot `sim` describes (a
/// [`sim::Condition`]'s, usually), its sensors seeded with `seed`. `drift_m` is left for the
/// caller, who knows the reference.
pub fn run_trial(
    model: &RobotModel,
    sim: &TrialSim,
    seed: u64,
    plan: &Plan,
    make: &MakeController,
) -> Trial {
    let mut robot = SimRobot::new(model, sim.physics);
    let mut sensors = Sensors::with_errors(
        SensorNoise::default(),
        sim.sensor_errors,
        ChaCha8Rng::seed_from_u64(seed),
    );
    let mut ctrl = make(model);
    let dt = robot.config().dt_s;
    let handle = sim::leash::PersonConfig::default().handle_m;
    let handle = Vector3::new(handle[0], handle[1], handle[2]);
    robot.settle_in_default_pose(0.5);
    let (mut fell, mut fell_tilt) = (false, false);
    let (mut peak_roll, mut peak_pitch) = (0.0f64, 0.0f64);
    for i in 0..(5.0 / dt) as usize {
        let t = i as f64 * dt;
        let mut centre = Vector3::zeros();
        for p in plan.pushes.iter().flatten() {
            if let Some(f) = p.force_at(t) {
                if p.at_handle {
                    robot.add_force_at_trunk_point(f, handle);
                } else {
                    centre += f;
                }
            }
        }
        robot.set_external_force(centre);
        let state = sensors.low_state(&robot);
        let low = ctrl.step(&state, &plan.command, None, dt);
        robot.step_low_cmd(&low);
        let base = robot.base();
        let (roll, pitch, _) = base.orientation.euler_angles();
        peak_roll = peak_roll.max(roll.abs());
        peak_pitch = peak_pitch.max(pitch.abs());
        fell_tilt |= roll.abs() > TILT_ROLL_RAD
            || pitch.abs() > TILT_PITCH_RAD
            || base.position_m.z > TILT_HEIGHT_M;
        if robot.non_foot_contact() {
            fell = true;
            break;
        }
    }
    let p = robot.base().position_m;
    Trial {
        seed,
        plan: *plan,
        fell,
        fell_tilt: fell_tilt || fell,
        peak_roll_rad: peak_roll,
        peak_pitch_rad: peak_pitch,
        end_xy: [p.x, p.y],
        drift_m: None,
    }
}

pub struct Summary {
    pub trials: Vec<Trial>,
    /// Share of trials with a non-foot contact (`fell_contact`).
    pub fell: f64,
    /// Share that failed the authors' health check (or fell by contact).
    pub fell_tilt: f64,
    pub drift_mean: f64,
    pub drift_sd: f64,
    pub wall_s: f64,
}

impl Summary {
    pub fn fell_count(&self) -> usize {
        self.trials.iter().filter(|t| t.fell).count()
    }
    pub fn fell_tilt_count(&self) -> usize {
        self.trials.iter().filter(|t| t.fell_tilt).count()
    }
    /// Mean of the trials' peak |roll| and |pitch|.
    pub fn peak_roll_pitch_mean(&self) -> (f64, f64) {
        let n = self.trials.len().max(1) as f64;
        (
            self.trials.iter().map(|t| t.peak_roll_rad).sum::<f64>() / n,
            self.trials.iter().map(|t| t.peak_pitch_rad).sum::<f64>() / n,
        )
    }
}

/// Runs `n` trials of one controller from `seed` on `threads` threads, printing progress, on
/// the condition's simulated robot and with pushes of `kind`. Every controller meets the
/// same pushes and robots: trial k's depend only on `seed`, k and the condition.
pub fn evaluate(
    n: usize,
    seed: u64,
    threads: usize,
    condition: sim::Condition,
    kind: PushKind,
    make: &MakeController,
) -> Summary {
    evaluate_on(
        n,
        seed,
        threads,
        &|s| condition.trial(s),
        condition.drawn_per_trial(),
        kind,
        make,
    )
}

/// [`evaluate`] on any simulated robots: `sim_of(trial seed)`; with `drawn_per_trial` each
/// trial's drift is measured against its own unpushed twin, else against one unpushed walk
/// per command.
pub fn evaluate_on(
    n: usize,
    seed: u64,
    threads: usize,
    sim_of: &(dyn Fn(u64) -> TrialSim + Sync),
    drawn_per_trial: bool,
    kind: PushKind,
    make: &MakeController,
) -> Summary {
    let model = model();
    let start = Instant::now();
    let references: Vec<(VelocityCommand, Trial)> = if drawn_per_trial {
        Vec::new()
    } else {
        kind.commands()
            .into_iter()
            .map(|c| {
                let plan = Plan {
                    command: c,
                    pushes: [None, None],
                };
                (c, run_trial(&model, &sim_of(seed), seed, &plan, make))
            })
            .collect()
    };
    let model = &model;
    let references = &references;
    let trials: Vec<Trial> = crate::run_parallel(
        n,
        threads,
        |k| {
            let s = seed + 1 + k as u64;
            let mut rng = ChaCha8Rng::seed_from_u64(s);
            let plan = kind.plan(&mut rng);
            let sim = sim_of(s);
            let mut t = run_trial(model, &sim, s, &plan, make);
            let reference = if drawn_per_trial {
                // A trial that fell has no drift: its twin would be walked for nothing.
                (!t.fell).then(|| run_trial(model, &sim, s, &plan.unpushed(), make))
            } else {
                references
                    .iter()
                    .find(|(c, _)| *c == plan.command)
                    .map(|(_, r)| *r)
            };
            t.drift_m = match reference {
                Some(r) if !t.fell && !r.fell => {
                    Some((t.end_xy[0] - r.end_xy[0]).hypot(t.end_xy[1] - r.end_xy[1]))
                }
                _ => None,
            };
            t
        },
        |d, n, eta, _| {
            if d % 50 == 0 || d == n {
                let el = start.elapsed().as_secs_f64();
                eprintln!("  {d}/{n} trials, {el:.0} s, eta {eta:.0} s");
            }
        },
    );
    let share = |f: &dyn Fn(&Trial) -> bool| {
        trials.iter().filter(|t| f(t)).count() as f64 / trials.len().max(1) as f64
    };
    let (fell, fell_tilt) = (share(&|t| t.fell), share(&|t| t.fell_tilt));
    let drifts: Vec<f64> = trials.iter().filter_map(|t| t.drift_m).collect();
    // No trial stayed up: no drift to report (NaN, not a zero that reads as "no drift").
    let mean = drifts.iter().sum::<f64>() / drifts.len() as f64;
    let sd = (drifts.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / drifts.len() as f64).sqrt();
    Summary {
        trials,
        fell,
        fell_tilt,
        drift_mean: mean,
        drift_sd: sd,
        wall_s: start.elapsed().as_secs_f64(),
    }
}

/// The trials as CSV (the first push's parameters; `paired` reads it by column name).
pub fn csv(s: &Summary) -> String {
    let mut out = String::from(
        "seed,force_n,direction_rad,duration_s,start_s,fell,end_x_m,end_y_m,drift_m,fell_tilt,peak_roll_rad,peak_pitch_rad,vx_m_s,vy_m_s,wz_rad_s,second_push\n",
    );
    for t in &s.trials {
        // An unpushed trial (`none`) has no push columns.
        let p = t.push();
        let field = |f: &dyn Fn(&Push) -> String| p.as_ref().map(f).unwrap_or_default();
        let drift = t.drift_m.map(|d| format!("{d:.4}")).unwrap_or_default();
        out.push_str(&format!(
            "{},{},{},{},{},{},{:.4},{:.4},{},{},{:.4},{:.4},{},{},{},{}\n",
            t.seed,
            field(&|p| format!("{:.2}", p.force_n)),
            field(&|p| format!("{:.4}", p.direction_rad)),
            field(&|p| format!("{:.3}", p.duration_s)),
            field(&|p| format!("{:.3}", p.start_s)),
            u8::from(t.fell),
            t.end_xy[0],
            t.end_xy[1],
            drift,
            u8::from(t.fell_tilt),
            t.peak_roll_rad,
            t.peak_pitch_rad,
            t.plan.command.vx_m_s,
            t.plan.command.vy_m_s,
            t.plan.command.wz_rad_s,
            u8::from(t.plan.pushes[1].is_some()),
        ));
    }
    out
}

/// A plot of falls against push force (SVG): the share of trials that fell per 12.5 N bin.
pub fn svg(s: &Summary, controller: &str) -> String {
    let bins = 6;
    let mut fell = vec![0usize; bins];
    let mut total = vec![0usize; bins];
    for t in s.trials.iter().filter(|t| t.push().is_some()) {
        let f = t.push().expect("pushed").force_n;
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
    use locomotion::policy::LearnedPolicy;
    use neural_net::Mlp;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_kinds_draw_what_they_say() {
        for seed in 0..200u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let paper = PushKind::Paper.plan(&mut rng);
            // The paper's kind draws exactly Push::draw's sequence (older runs repeat).
            let mut again = ChaCha8Rng::seed_from_u64(seed);
            assert_eq!(paper.pushes[0], Some(Push::draw(&mut again)));
            assert!(paper.pushes[1].is_none() && paper.command.vx_m_s == 0.5);

            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let h = PushKind::Handle.plan(&mut rng).pushes[0].unwrap();
            assert!(h.at_handle);
            assert!((10f64.to_radians()..=35f64.to_radians()).contains(&h.elevation_rad));
            let f = h.force_at(h.start_s).unwrap();
            assert!(f.z > 0.0 && (f.norm() - h.force_n).abs() < 1e-9);

            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let d = PushKind::Double.plan(&mut rng);
            let (a, b) = (d.pushes[0].unwrap(), d.pushes[1].unwrap());
            let gap = b.start_s - (a.start_s + a.duration_s);
            assert!((0.2..=0.6).contains(&gap), "gap {gap}");
            // Never both at once: the second is a second push, not a bigger one.
            assert!(a.force_at(b.start_s).is_none());

            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let t = PushKind::Turning.plan(&mut rng);
            assert!(PushKind::Turning.commands().contains(&t.command));
            assert!(t.command.wz_rad_s != 0.0 || t.command.vy_m_s != 0.0);
            assert!((1.5..=2.5).contains(&t.pushes[0].unwrap().start_s));
        }
    }
}
