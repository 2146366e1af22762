//! `eval tug-detection`: tells LEFT from RIGHT in the simulation, the paper's way.
//!
//! (a) The paper's simulation protocol: walking at 0.5 m/s, one push per trial starting 2 to
//! 3 s in and lasting 0.25 to 0.5 s, Fx uniform in +-50 N and |Fy| at a fixed level (25 to
//! 60 N), the side drawn at random; the detector is queried every 25 samples (2 Hz).
//! (b) A participant protocol like the paper's hardware test: a LEFT tug in the first half
//! of a 10 s walk and a RIGHT tug in the second, from an "expert" or a "beginner"
//! [`Profile`].
//!
//! A tug is detected when a query within its window (from its start to 1 s after its end)
//! names its side. A trial has a false positive when any query names a tug outside every
//! tug's window, or names the wrong side inside one. Both detectors run on every trial:
//! the force estimator's lateral value (delta 0.25) and the raw lateral accelerometer
//! (averaged over each 20 ms sample; its delta is in m/s^2).

use crate::force_tolerance::MakeController;
use force_estimator::{Estimator, ForceCnn};
use intent::{Side, TugDetector, TugDetectorConfig};
use ipc_types::VelocityCommand;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use sim::sensors::{SensorNoise, Sensors};
use sim::{Condition, SimRobot, TrialSim};

/// How a tug's force rises and falls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// On at full force for its duration (the paper's simulated pushes).
    Square,
    /// A half sine: a person's pull that builds and eases.
    HalfSine,
}

/// One tug on the trunk, in the robot's yaw frame (x forward, y left).
#[derive(Debug, Clone, Copy)]
pub struct TugPush {
    pub start_s: f64,
    pub duration_s: f64,
    pub fx_n: f64,
    pub fy_n: f64,
    pub shape: Shape,
}

impl TugPush {
    pub fn side(&self) -> Side {
        if self.fy_n > 0.0 {
            Side::Left
        } else {
            Side::Right
        }
    }

    pub fn force_at(&self, t: f64) -> Option<(f64, f64)> {
        let u = (t - self.start_s) / self.duration_s;
        if !(0.0..1.0).contains(&u) {
            return None;
        }
        let k = match self.shape {
            Shape::Square => 1.0,
            Shape::HalfSine => (std::f64::consts::PI * u).sin(),
        };
        Some((self.fx_n * k, self.fy_n * k))
    }

    /// When a query may name this tug: from its start to 1 s after its end.
    pub fn window(&self) -> (f64, f64) {
        (self.start_s, self.start_s + self.duration_s + 1.0)
    }
}

/// A person's way of tugging (the participant protocol).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Profile {
    pub name: &'static str,
    /// |Fy| uniform in this range, N.
    pub fy_n: (f64, f64),
    /// Fx uniform in this range, N (negative: the leash also pulls back).
    pub fx_n: (f64, f64),
    pub duration_s: (f64, f64),
    pub shape: Shape,
}

/// Crisp, deliberate tugs: 0.25 to 0.4 s, 45 to 60 N sideways, little backward pull,
/// full force at once.
pub const EXPERT: Profile = Profile {
    name: "expert",
    fy_n: (45.0, 60.0),
    fx_n: (-10.0, 0.0),
    duration_s: (0.25, 0.4),
    shape: Shape::Square,
};

/// A newcomer's tugs: weaker (25 to 50 N at the peak), slower (0.4 to 0.9 s), building and
/// easing like a hesitant pull, with more of it backward (-25 to +5 N).
pub const BEGINNER: Profile = Profile {
    name: "beginner",
    fy_n: (25.0, 50.0),
    fx_n: (-25.0, 5.0),
    duration_s: (0.4, 0.9),
    shape: Shape::HalfSine,
};

/// A trial: the tugs, and how long to walk.
#[derive(Debug, Clone)]
pub struct TrialPlan {
    pub seed: u64,
    pub walk_s: f64,
    pub tugs: Vec<TugPush>,
}

/// The paper's simulation trial at one |Fy| level.
pub fn paper_trial(seed: u64, fy_level_n: f64) -> TrialPlan {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let tug = TugPush {
        start_s: rng.random_range(2.0..=3.0),
        duration_s: rng.random_range(0.25..=0.5),
        fx_n: rng.random_range(-50.0..=50.0),
        fy_n: sign * fy_level_n,
        shape: Shape::Square,
    };
    TrialPlan {
        seed,
        walk_s: tug.window().1,
        tugs: vec![tug],
    }
}

/// The participant trial: LEFT in the first half of a 10 s walk, RIGHT in the second.
pub fn participant_trial(seed: u64, p: &Profile) -> TrialPlan {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tug = |side: f64, from: f64| TugPush {
        start_s: rng.random_range(from..=from + 2.0),
        duration_s: rng.random_range(p.duration_s.0..=p.duration_s.1),
        fx_n: rng.random_range(p.fx_n.0..=p.fx_n.1),
        fy_n: side * rng.random_range(p.fy_n.0..=p.fy_n.1),
        shape: p.shape,
    };
    let left = tug(1.0, 1.5);
    let right = tug(-1.0, 6.5);
    TrialPlan {
        seed,
        // Long enough for the RIGHT tug's whole window (a late, slow tug ends past 10 s).
        walk_s: right.window().1.max(10.0),
        tugs: vec![left, right],
    }
}

/// What one detector made of a trial.
#[derive(Debug, Clone, Copy, Default)]
pub struct Verdict {
    /// Per tug of the plan (at most 2): detected on its side within its window.
    pub detected: [bool; 2],
    pub false_positive: bool,
}

#[derive(Debug, Clone)]
pub struct TrialResult {
    pub plan: TrialPlan,
    pub fell: bool,
    pub estimator: Verdict,
    /// The estimator through [`Detectors::tuned`].
    pub tuned: Verdict,
    pub accelerometer: Verdict,
    /// The estimate's largest |value[1]| within each tug's window (signal units).
    pub peak_estimate: [f32; 2],
}

fn judge(plan: &TrialPlan, detections: &[(f64, Side)]) -> Verdict {
    let mut v = Verdict::default();
    for &(t, side) in detections {
        let mut explained = false;
        for (k, tug) in plan.tugs.iter().enumerate() {
            let (a, b) = tug.window();
            if t >= a && t <= b && side == tug.side() {
                v.detected[k] = true;
                explained = true;
            }
        }
        if !explained {
            v.false_positive = true;
        }
    }
    v
}

/// The detectors every trial runs.
#[derive(Debug, Clone, Copy)]
pub struct Detectors {
    /// On the estimate, the paper's settings.
    pub estimator: TugDetectorConfig,
    /// On the estimate, settings chosen for our estimator (a larger delta for its units and
    /// noise, a refractory period against the recovery's rebound).
    pub tuned: TugDetectorConfig,
    /// On the lateral accelerometer.
    pub accelerometer: TugDetectorConfig,
}

/// Which detector to score.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    Estimator,
    Tuned,
    Accelerometer,
}

impl Which {
    pub const ALL: [Which; 3] = [Which::Estimator, Which::Tuned, Which::Accelerometer];

    pub fn name(self) -> &'static str {
        match self {
            Which::Estimator => "force-estimator",
            Which::Tuned => "force-estimator-tuned",
            Which::Accelerometer => "accelerometer",
        }
    }
}

/// Runs one trial with `make`'s controller (the model-based one:
/// [`crate::force_tolerance::model_based`]) walking at 0.5 m/s.
pub fn run_trial(
    model: &RobotModel,
    sim: &TrialSim,
    cnn: &ForceCnn,
    plan: &TrialPlan,
    detectors: Detectors,
    make: &MakeController,
) -> TrialResult {
    let mut robot = SimRobot::new(model, sim.physics);
    let mut sensors = Sensors::with_errors(
        SensorNoise::default(),
        sim.sensor_errors,
        ChaCha8Rng::seed_from_u64(plan.seed ^ 0xACC),
    );
    let mut ctrl = make(model);
    let mut est = Estimator::new(cnn.clone(), model.default_pose);
    let mut det_est = TugDetector::new(detectors.estimator);
    let mut det_tuned = TugDetector::new(detectors.tuned);
    let mut det_acc = TugDetector::new(detectors.accelerometer);
    let mut hits_tuned = Vec::new();
    let dt = robot.config().dt_s;
    robot.settle_in_default_pose(0.5);
    let command = VelocityCommand {
        vx_m_s: 0.5,
        ..Default::default()
    };
    let (mut hits_est, mut hits_acc) = (Vec::new(), Vec::new());
    let mut peak_estimate = [0.0f32; 2];
    let mut fell = false;
    // The accelerometer baseline sees the lateral acceleration averaged over each 20 ms
    // sample, as the estimator's state does (a single 2 ms reading aliases the footfalls).
    let (mut acc_sum, mut acc_n) = (0.0f32, 0u32);
    for i in 0..(plan.walk_s / dt).round() as usize {
        let t = i as f64 * dt;
        let yaw = robot.base().orientation.euler_angles().2;
        let (s, c) = yaw.sin_cos();
        let f = plan
            .tugs
            .iter()
            .find_map(|p| p.force_at(t))
            .map(|(fx, fy)| Vector3::new(c * fx - s * fy, s * fx + c * fy, 0.0))
            .unwrap_or_else(Vector3::zeros);
        robot.set_external_force(f);
        let state = sensors.low_state(&robot);
        acc_sum += state.imu_accel_m_s2[1];
        acc_n += 1;
        if let Some(fe) = est.on_low_state(&state, &command, dt) {
            let sample_t = t;
            if fe.valid == 1 {
                for (k, tug) in plan.tugs.iter().enumerate() {
                    let (a, b) = tug.window();
                    if sample_t >= a && sample_t <= b {
                        peak_estimate[k] = peak_estimate[k].max(fe.value[1].abs());
                    }
                }
            }
            let v = if fe.valid == 1 { fe.value[1] } else { 0.0 };
            if let Some(tug) = det_est.push(v) {
                hits_est.push((sample_t, tug.side));
            }
            if let Some(tug) = det_tuned.push(v) {
                hits_tuned.push((sample_t, tug.side));
            }
            if let Some(tug) = det_acc.push(acc_sum / acc_n.max(1) as f32) {
                hits_acc.push((sample_t, tug.side));
            }
            (acc_sum, acc_n) = (0.0, 0);
        }
        let low = ctrl.step(&state, &command, None, dt);
        est.on_low_cmd(&low);
        robot.step_low_cmd(&low);
        if robot.non_foot_contact() {
            fell = true;
            break;
        }
    }
    TrialResult {
        plan: plan.clone(),
        fell,
        estimator: judge(plan, &hits_est),
        tuned: judge(plan, &hits_tuned),
        accelerometer: judge(plan, &hits_acc),
        peak_estimate,
    }
}

/// Runs `plans` on `threads` threads, printing progress every 10%, each on the condition's
/// simulated robot for the plan's seed.
#[allow(clippy::too_many_arguments)]
pub fn run_all(
    model: &RobotModel,
    condition: Condition,
    cnn: &ForceCnn,
    plans: &[TrialPlan],
    detectors: Detectors,
    threads: usize,
    what: &str,
    make: &MakeController,
) -> Vec<TrialResult> {
    crate::run_trials_with_progress(plans.len(), threads, what, |k| {
        let sim = condition.trial(plans[k].seed);
        run_trial(model, &sim, cnn, &plans[k], detectors, make)
    })
}

/// Accuracy (share of tugs detected on their side) and false-positive rate (share of trials
/// with a false detection) of one detector over results.
pub fn score(results: &[TrialResult], which: Which) -> (f64, f64) {
    let (mut tugs, mut hits, mut fps) = (0usize, 0usize, 0usize);
    for r in results {
        let v = match which {
            Which::Estimator => r.estimator,
            Which::Tuned => r.tuned,
            Which::Accelerometer => r.accelerometer,
        };
        for k in 0..r.plan.tugs.len().min(2) {
            tugs += 1;
            hits += usize::from(v.detected[k]);
        }
        fps += usize::from(v.false_positive);
    }
    (
        hits as f64 / tugs.max(1) as f64,
        fps as f64 / results.len().max(1) as f64,
    )
}

/// The paper's simulated accuracies at 25, 30, ..., 60 N (DeFazio et al., CoRL 2023).
pub const PAPER_ACCURACY: [(f64, f64); 8] = [
    (25.0, 0.42),
    (30.0, 0.57),
    (35.0, 0.70),
    (40.0, 0.80),
    (45.0, 0.86),
    (50.0, 0.90),
    (55.0, 0.92),
    (60.0, 0.93),
];

/// The results as CSV, one row per trial and tug.
pub fn csv(rows: &[(String, TrialResult)]) -> String {
    let mut s = String::from(
        "protocol,seed,tug,start_s,duration_s,fx_n,fy_n,fell,estimator_detected,estimator_false_positive,tuned_detected,tuned_false_positive,accelerometer_detected,accelerometer_false_positive,peak_estimate\n",
    );
    for (protocol, r) in rows {
        for (k, t) in r.plan.tugs.iter().enumerate() {
            s.push_str(&format!(
                "{protocol},{},{k},{:.3},{:.3},{:.2},{:.2},{},{},{},{},{},{},{},{:.4}\n",
                r.plan.seed,
                t.start_s,
                t.duration_s,
                t.fx_n,
                t.fy_n,
                u8::from(r.fell),
                u8::from(r.estimator.detected[k]),
                u8::from(r.estimator.false_positive),
                u8::from(r.tuned.detected[k]),
                u8::from(r.tuned.false_positive),
                u8::from(r.accelerometer.detected[k]),
                u8::from(r.accelerometer.false_positive),
                r.peak_estimate[k]
            ));
        }
    }
    s
}

/// One force level's scores: |Fy|, and (accuracy, fpr) per detector in [`Which::ALL`] order.
pub type LevelScores = (f64, [(f64, f64); 3]);

/// Accuracy against |Fy| for both detectors and the paper (SVG), like the paper's figure.
pub fn svg(levels: &[LevelScores]) -> String {
    let (w, h, left, bottom) = (560.0, 340.0, 50.0, 300.0);
    let x = |fy: f64| left + (fy - 20.0) / 45.0 * (w - left - 20.0);
    let y = |a: f64| bottom - a * (bottom - 30.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"10\" y=\"18\">tug detection accuracy by |Fy| (simulation, 0.5 m/s)</text>\n"
    );
    s.push_str(&format!("<line x1=\"{left}\" y1=\"{bottom}\" x2=\"{}\" y2=\"{bottom}\" stroke=\"black\"/>\n<line x1=\"{left}\" y1=\"{bottom}\" x2=\"{left}\" y2=\"30\" stroke=\"black\"/>\n", w - 20.0));
    for a in [0.0, 0.25, 0.5, 0.75, 1.0] {
        s.push_str(&format!(
            "<text x=\"12\" y=\"{:.1}\">{a:.2}</text>\n",
            y(a) + 4.0
        ));
    }
    for (fy, _) in PAPER_ACCURACY {
        s.push_str(&format!(
            "<text x=\"{:.1}\" y=\"{}\">{fy:.0}</text>\n",
            x(fy) - 6.0,
            bottom + 15.0
        ));
    }
    type Series<'a> = (&'a str, &'a str, Vec<(f64, f64)>);
    let mut series: Vec<Series> =
        vec![("paper (force estimator)", "gray", PAPER_ACCURACY.to_vec())];
    for (k, colour) in ["blue", "green", "orange"].into_iter().enumerate() {
        series.push((
            Which::ALL[k].name(),
            colour,
            levels.iter().map(|l| (l.0, l.1[k].0)).collect(),
        ));
    }
    for (i, (name, colour, pts)) in series.iter().enumerate() {
        let path: Vec<String> = pts
            .iter()
            .map(|(fy, a)| format!("{:.1},{:.1}", x(*fy), y(*a)))
            .collect();
        s.push_str(&format!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\"/>\n",
            path.join(" ")
        ));
        s.push_str(&format!(
            "<text x=\"{}\" y=\"{}\" fill=\"{colour}\">{name}</text>\n",
            left + 10.0,
            45.0 + 14.0 * i as f64
        ));
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan_with(tugs: Vec<TugPush>) -> TrialPlan {
        TrialPlan {
            seed: 0,
            walk_s: 10.0,
            tugs,
        }
    }

    fn push(start_s: f64, fy_n: f64) -> TugPush {
        TugPush {
            start_s,
            duration_s: 0.4,
            fx_n: 0.0,
            fy_n,
            shape: Shape::Square,
        }
    }

    #[test]
    fn a_detection_counts_only_on_its_side_within_the_window() {
        let plan = plan_with(vec![push(2.0, 40.0), push(7.0, -40.0)]);
        let v = judge(&plan, &[(2.5, Side::Left), (7.9, Side::Right)]);
        assert_eq!(v.detected, [true, true]);
        assert!(!v.false_positive);
        // The right side too late (window ends 1 s after the tug), the wrong side in time.
        let v = judge(&plan, &[(3.5, Side::Left), (7.2, Side::Left)]);
        assert_eq!(v.detected, [false, false]);
        assert!(v.false_positive);
        // Nothing said: nothing detected, nothing false.
        let v = judge(&plan, &[]);
        assert_eq!(v.detected, [false, false]);
        assert!(!v.false_positive);
    }

    #[test]
    fn protocols_draw_what_they_promise() {
        for seed in 0..50 {
            let p = paper_trial(seed, 35.0);
            let t = p.tugs[0];
            assert!((2.0..=3.0).contains(&t.start_s) && (0.25..=0.5).contains(&t.duration_s));
            assert!(t.fx_n.abs() <= 50.0 && (t.fy_n.abs() - 35.0).abs() < 1e-12);
            let q = participant_trial(seed, &BEGINNER);
            assert_eq!(
                (q.tugs[0].side(), q.tugs[1].side()),
                (Side::Left, Side::Right)
            );
            assert!(q.tugs[0].window().1 < q.tugs[1].start_s && q.tugs[1].window().1 <= q.walk_s);
        }
    }

    #[test]
    fn half_sine_tugs_build_and_ease() {
        let t = TugPush {
            shape: Shape::HalfSine,
            ..push(1.0, 30.0)
        };
        let mid = t.force_at(1.2).unwrap().1;
        let early = t.force_at(1.02).unwrap().1;
        assert!((mid - 30.0).abs() < 1e-9 && early < 5.0);
        assert!(t.force_at(0.99).is_none() && t.force_at(1.45).is_none());
    }
}
