//! The force estimator's data, from the simulation in-process: the model-based controller
//! walks the A1 under the paper's two push schedules (tug pushes: the labels; leash pushes:
//! labelled zero), with friction randomised and sensor noise on, and the 42-value state is
//! recorded at 50 Hz through the same [`StateSampler`] the process uses.

use force_estimator::{StateSampler, HISTORY};
use ipc_types::VelocityCommand;
use locomotion::mpc::{ModelBased, ModelBasedConfig};
use locomotion::Controller;
use nalgebra::UnitQuaternion;
use neural_net::observation::STATE_LEN;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use sim::pushes::{PushNow, PushSchedule, PushScheduleConfig};
use sim::sensors::{SensorNoise, Sensors};
use sim::{PhysicsConfig, SimRobot};

/// One episode's 50 Hz record.
#[derive(Debug, Clone, Default)]
pub struct Episode {
    pub states: Vec<[f32; STATE_LEN]>,
    /// The tug push velocity of the previous policy step (the paper's one-step lag), in the
    /// robot's yaw frame (x forward, y left), m/s; zero without a tug.
    pub labels: Vec<[f32; 3]>,
    pub fell: bool,
}

impl Episode {
    /// Ends of the windows of `HISTORY` states this episode holds (index of the newest).
    pub fn window_ends(&self) -> impl Iterator<Item = usize> + '_ {
        (HISTORY - 1)..self.states.len()
    }
}

/// Commands as a guide dog's planner gives them (it limits forward speed to about 0.5 m/s for
/// a person on the leash): forward 0 to 0.6 m/s, half the time with sideways +-0.2 m/s and
/// turning +-0.8 rad/s, a tenth of the time standing; planar commands under 0.1 zeroed. (The
/// paper's [-1, 1] on every axis, with its pushes, fells our controller within the first
/// tug in most episodes.)
pub fn sample_command(rng: &mut ChaCha8Rng) -> VelocityCommand {
    let mut c = VelocityCommand::default();
    let r: f64 = rng.random();
    if r < 0.1 {
        return c;
    }
    c.vx_m_s = rng.random_range(0.0..=0.6);
    if r > 0.55 {
        c.vy_m_s = rng.random_range(-0.2..=0.2);
        c.wz_rad_s = rng.random_range(-0.8..=0.8);
    }
    if c.vx_m_s.hypot(c.vy_m_s) < 0.1 {
        c.vx_m_s = 0.0;
        c.vy_m_s = 0.0;
    }
    c
}

/// How the schedule's pushes reach the trunk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PushKind {
    /// The paper's: the trunk's velocity overwritten with the push velocity once per policy
    /// step. Our model-based controller, with its gains before the roll fix, fell in 298 of
    /// 300 such episodes, so the data was mostly falling robot.
    VelocityOverwrite,
    /// The same draws as a force on the trunk, `newtons_per_m_s` per m/s of the drawn push
    /// (100: a 0.75 m/s tug is 75 N, the 0.25 m/s leash push 25 N), held for the push's
    /// policy steps. The label keeps the drawn numbers, so one label unit is 100 N and the
    /// paper's delta of 0.25 is a 25 N swing.
    Force { newtons_per_m_s: f64 },
}

impl PushKind {
    /// One policy step's push on the trunk: an overwrite is done here (None back); a force
    /// push returns the force it stands for, zero without a push, for the caller to apply
    /// (the simulation keeps a force until it is set again, so set it every step).
    pub fn step(
        self,
        push: Option<&PushNow>,
        robot: &mut SimRobot,
    ) -> Option<nalgebra::Vector3<f64>> {
        match self {
            PushKind::VelocityOverwrite => {
                if let Some(p) = push {
                    robot.set_base_linear_velocity(p.velocity_world_m_s);
                }
                None
            }
            PushKind::Force { newtons_per_m_s } => Some(
                push.map(|p| p.velocity_world_m_s * newtons_per_m_s)
                    .unwrap_or_default(),
            ),
        }
    }
}

/// What an episode does to the robot.
#[derive(Debug, Clone, Copy)]
pub struct EpisodeConfig {
    pub duration_s: f64,
    /// The push schedules (None: no pushes).
    pub pushes: Option<PushScheduleConfig>,
    pub push_kind: PushKind,
    /// Ground friction uniform in this range (the paper's: 0.5 to 1.25).
    pub friction: (f64, f64),
    /// Commands from [`sample_command`], or always this one.
    pub command: Option<VelocityCommand>,
    /// The share of episodes whose pushes (with [`PushKind::Force`]) act at the leash's
    /// handle (`sim::leash::PersonConfig`'s `handle_m`, behind and above the centre of mass)
    /// rather than at the centre of mass: a tug on the handle also yaws the trunk, and an
    /// estimator that never saw that misreads the side (measured on the demo's walks).
    pub handle_fraction: f64,
    /// Walk on this condition's simulated robot, drawn from the episode's seed (its friction
    /// in place of `friction`), with its sensor errors; None: the ideal robot.
    pub condition: Option<sim::Condition>,
    /// Each command is held for a time drawn uniformly from this range (s). The planner
    /// changes its command several times a second, and the trunk's swing as the turn rate
    /// changes is what an estimator trained on commands held for 10 s read as a tug.
    pub command_hold_s: (f64, f64),
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            duration_s: 20.0,
            pushes: Some(PushScheduleConfig::default()),
            push_kind: PushKind::Force {
                newtons_per_m_s: 100.0,
            },
            friction: (0.5, 1.25),
            command: None,
            handle_fraction: 0.0,
            condition: None,
            command_hold_s: (10.0, 10.0),
        }
    }
}

/// Walks one episode (ends early on a fall).
pub fn run_episode(model: &RobotModel, seed: u64, config: &EpisodeConfig) -> Episode {
    let duration_s = config.duration_s;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Drawn first in every case, so ideal episodes keep their old draws.
    let friction = rng.random_range(config.friction.0..=config.friction.1);
    let trial = match config.condition {
        Some(c) => c.trial(seed),
        None => sim::TrialSim {
            physics: PhysicsConfig {
                ground_friction: friction,
                ..PhysicsConfig::default()
            },
            sensor_errors: sim::sensors::SensorErrors::NONE,
        },
    };
    let mut robot = SimRobot::new(model, trial.physics);
    let mut sensors = Sensors::with_errors(
        SensorNoise::default(),
        trial.sensor_errors,
        ChaCha8Rng::seed_from_u64(seed ^ 0x5EED),
    );
    let mut ctrl = ModelBased::new(model, ModelBasedConfig::default());
    // Drawn only when asked for, so episodes without handle pushes keep their old draws.
    let at_handle =
        config.handle_fraction > 0.0 && rng.random_bool(config.handle_fraction.min(1.0));
    let handle = nalgebra::Vector3::from(sim::leash::PersonConfig::default().handle_m);
    let mut push_force = nalgebra::Vector3::zeros();
    let mut pushes = config
        .pushes
        .map(|c| PushSchedule::new(c, seed.wrapping_add(17)));
    let draw = |rng: &mut ChaCha8Rng| config.command.unwrap_or_else(|| sample_command(rng));
    let mut sampler = StateSampler::new(model.default_pose);
    let dt = robot.config().dt_s;
    robot.settle_in_default_pose(0.5);
    let mut ep = Episode::default();
    let mut command = draw(&mut rng);
    let hold = |rng: &mut ChaCha8Rng| {
        let (lo, hi) = config.command_hold_s;
        let s = if hi > lo {
            rng.random_range(lo..=hi)
        } else {
            lo
        };
        ((s / dt).round() as usize).max(1)
    };
    let mut next_command_at = hold(&mut rng);
    let mut policy_step = 0u64;
    let mut previous_label = [0.0f32; 3];
    let steps = (duration_s / dt) as usize;
    for i in 0..steps {
        if i == next_command_at {
            command = draw(&mut rng);
            next_command_at = i + hold(&mut rng);
        }
        let s = sensors.low_state(&robot);
        if let Some(st) = sampler.on_low_state(&s, &command, dt) {
            ep.states.push(st);
            ep.labels.push(previous_label);
            let yaw = robot.base().orientation.euler_angles().2;
            let push = pushes.as_mut().and_then(|p| p.at(policy_step, yaw));
            policy_step += 1;
            previous_label = match push {
                Some(p) => {
                    let body =
                        UnitQuaternion::from_euler_angles(0.0, 0.0, -yaw) * p.label_world_m_s;
                    [body.x as f32, body.y as f32, body.z as f32]
                }
                None => [0.0; 3],
            };
            // Overwritten once per policy step, as the paper's environment sets the root
            // state between policy steps; the physics substeps in between run free.
            if let Some(f) = config.push_kind.step(push.as_ref(), &mut robot) {
                push_force = f;
                if !at_handle {
                    robot.set_external_force(push_force);
                }
            }
        }
        let low = ctrl.step(&s, &command, None, dt);
        sampler.on_low_cmd(&low);
        if at_handle && push_force != nalgebra::Vector3::zeros() {
            robot.add_force_at_trunk_point(push_force, handle);
        }
        robot.step_low_cmd(&low);
        if robot.non_foot_contact() {
            ep.fell = true;
            break;
        }
    }
    if ep.fell {
        // The last half second is the robot going down, not walking under a push.
        let keep = ep.states.len().saturating_sub(FALL_TRIM_STATES);
        ep.states.truncate(keep);
        ep.labels.truncate(keep);
    }
    ep
}

/// States dropped before a fall (0.5 s at 50 Hz).
pub const FALL_TRIM_STATES: usize = 25;

/// Which windows to train on: every window whose label is not zero, and zero-labelled ones
/// (drawn at random) up to `max_zero_fraction` of the result. (episode, window end) pairs.
pub fn rebalance(
    episodes: &[Episode],
    max_zero_fraction: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<(usize, usize)> {
    let mut nonzero = Vec::new();
    let mut zero = Vec::new();
    for (e, ep) in episodes.iter().enumerate() {
        for t in ep.window_ends() {
            if ep.labels[t].iter().any(|v| *v != 0.0) {
                nonzero.push((e, t));
            } else {
                zero.push((e, t));
            }
        }
    }
    let f = max_zero_fraction.clamp(0.0, 0.99);
    let keep_zero = ((nonzero.len() as f64 * f / (1.0 - f)).floor() as usize).min(zero.len());
    // Partial Fisher-Yates: a uniform sample of zero windows.
    for k in 0..keep_zero {
        let j = rng.random_range(k..zero.len());
        zero.swap(k, j);
    }
    nonzero.extend_from_slice(&zero[..keep_zero]);
    nonzero
}
