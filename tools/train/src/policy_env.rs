//! The learned controller's training environment (issue 8's first part): one simulated A1
//! stepped at the policy's 50 Hz, with the paper's command sampling, reward terms and scales,
//! terminations, push schedules, friction randomisation and observation noise
//! (DeFazio et al., CoRL 2023; the authors' public legged_gym configuration). Every number sits in [`PolicyEnvConfig`], a TOML table whose
//! defaults are the paper's (`config/train/policy.toml` spells them out).
//!
//! The observation is `neural_net::observation::observation`, the one the `learned` controller
//! builds at run time; its last six values are the estimators' outputs, which the trainer
//! supplies ([`PolicyEnv::observation`]), so that what the policy learns on is what it gets.
//! The labels for the estimators come with each step: the true base velocity (body frame) and
//! the tug push (the force estimator's label, as in `force_data`).

use ipc_types::{LowCmd, LowState, VelocityCommand};
use nalgebra::UnitQuaternion;
use neural_net::observation::action_to_low_cmd;
use neural_net::observation::observation;
use neural_net::observation::MeanAcceleration;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use serde::{Deserialize, Serialize};
use sim::condition::Condition;
use sim::pushes::{PushSchedule, PushScheduleConfig};
use sim::sensors::{SensorNoise, Sensors};
use sim::{PhysicsConfig, SimRobot};

/// Commands: uniform in the ranges, resampled every `resample_s`; planar commands under
/// `zero_below_m_s` are zeroed.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandConfig {
    pub vx_m_s: [f64; 2],
    pub vy_m_s: [f64; 2],
    pub wz_rad_s: [f64; 2],
    pub resample_s: f64,
    pub zero_below_m_s: f64,
    /// Share of the draws that are a zero command, standing (0, the paper's: its draws stand
    /// only when the planar part falls under `zero_below_m_s`, and then still turn).
    pub standing_share: f64,
    /// Share of the draws that move along one axis only (vx, vy or wz, picked evenly, drawn
    /// from its range, the other two zero): 0, the paper's. Its draws crab straight sideways
    /// (|vx|, |wz| < 0.1) in about 1% and turn in place in under 1%, so PPO hardly sees
    /// what a sideways or turning walk asks.
    pub single_axis_share: f64,
}

impl Default for CommandConfig {
    fn default() -> Self {
        Self {
            vx_m_s: [-1.0, 1.0],
            vy_m_s: [-1.0, 1.0],
            wz_rad_s: [-1.0, 1.0],
            resample_s: 10.0,
            zero_below_m_s: 0.1,
            standing_share: 0.0,
            single_axis_share: 0.0,
        }
    }
}

/// A finite `[low, high]` range with low <= high.
fn is_range(r: [f64; 2]) -> bool {
    r[0] <= r[1] && r.iter().all(|v| v.is_finite())
}

/// A `[command]` table alone is a file too: `train policy --resume-command` reads one to
/// replace a checkpoint's draws.
impl stack_config::Validate for CommandConfig {
    fn validate(&self, p: &mut Vec<stack_config::Invalid>) {
        use stack_config::Invalid;
        if !(self.resample_s > 0.0 && self.resample_s.is_finite()) {
            p.push(Invalid::new("resample_s", "must be positive"));
        }
        if !(self.zero_below_m_s >= 0.0 && self.zero_below_m_s.is_finite()) {
            p.push(Invalid::new("zero_below_m_s", "must not be negative"));
        }
        for (k, r) in [
            ("vx_m_s", self.vx_m_s),
            ("vy_m_s", self.vy_m_s),
            ("wz_rad_s", self.wz_rad_s),
        ] {
            if !is_range(r) {
                p.push(Invalid::new(k, "needs [low, high] with low <= high"));
            }
        }
        for (k, v) in [
            ("standing_share", self.standing_share),
            ("single_axis_share", self.single_axis_share),
        ] {
            if !(0.0..=1.0).contains(&v) {
                p.push(Invalid::new(k, "must be within [0, 1]"));
            }
        }
        if self.standing_share + self.single_axis_share > 1.0 {
            p.push(Invalid::new(
                "single_axis_share",
                "with standing_share must not exceed 1",
            ));
        }
    }
}

/// Reward scales (each term is multiplied by its scale and the policy step).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// exp(-|c_xy - v_xy|^2 / sigma)
    pub tracking_lin_vel: f64,
    /// exp(-(c_w - w_z)^2 / sigma)
    pub tracking_ang_vel: f64,
    pub tracking_sigma: f64,
    /// v_z^2
    pub lin_vel_z: f64,
    /// |w_xy|^2
    pub ang_vel_xy: f64,
    /// |tau|^2
    pub torques: f64,
    /// joint acceleration^2
    pub dof_acc: f64,
    /// (t_air - air_time_target_s) at each touchdown, while commanded to move
    pub feet_air_time: f64,
    pub air_time_target_s: f64,
    /// |a - a_prev|^2
    pub action_rate: f64,
    /// how far the joints are beyond `soft_limit` of their range
    pub dof_pos_limits: f64,
    pub soft_limit: f64,
    /// Negative totals become zero (the paper's `only_positive_rewards`).
    pub only_positive: bool,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            tracking_lin_vel: 1.0,
            tracking_ang_vel: 0.5,
            tracking_sigma: 0.25,
            lin_vel_z: -2.0,
            ang_vel_xy: -0.05,
            torques: -2e-4,
            dof_acc: -2.5e-7,
            feet_air_time: 1.0,
            air_time_target_s: 0.5,
            action_rate: -0.01,
            dof_pos_limits: -10.0,
            soft_limit: 0.9,
            only_positive: true,
        }
    }
}

/// A `[rewards]` table alone is a file too: `train policy --resume-rewards` reads one to
/// replace a checkpoint's reward (a tighter `tracking_sigma`, say).
impl stack_config::Validate for RewardConfig {
    fn validate(&self, p: &mut Vec<stack_config::Invalid>) {
        use stack_config::Invalid;
        for (k, v) in [
            ("tracking_lin_vel", self.tracking_lin_vel),
            ("tracking_ang_vel", self.tracking_ang_vel),
            ("lin_vel_z", self.lin_vel_z),
            ("ang_vel_xy", self.ang_vel_xy),
            ("torques", self.torques),
            ("dof_acc", self.dof_acc),
            ("feet_air_time", self.feet_air_time),
            ("air_time_target_s", self.air_time_target_s),
            ("action_rate", self.action_rate),
            ("dof_pos_limits", self.dof_pos_limits),
        ] {
            if !v.is_finite() {
                p.push(Invalid::new(k, "must be a finite number"));
            }
        }
        if !(self.tracking_sigma > 0.0 && self.tracking_sigma.is_finite()) {
            p.push(Invalid::new("tracking_sigma", "must be positive"));
        }
        if !(self.soft_limit > 0.0 && self.soft_limit <= 1.0) {
            p.push(Invalid::new("soft_limit", "must be in (0, 1]"));
        }
    }
}

/// Uniform observation noise, in the quantities' own units (before the observation's scales).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    pub accel_m_s2: f64,
    pub joint_position_rad: f64,
    pub joint_velocity_rad_s: f64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            accel_m_s2: 0.25,
            joint_position_rad: 0.01,
            joint_velocity_rad_s: 0.075,
        }
    }
}

/// How the schedules' pushes reach the trunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum PushMedium {
    /// The paper's: the trunk's velocity overwritten with the push velocity at each policy
    /// step the push lasts.
    #[default]
    VelocityOverwrite,
    /// The same draws as a force on the trunk, `newtons_per_m_s` per m/s drawn, held for the
    /// push's policy steps (as `force_data::PushKind::Force`; the label keeps the drawn
    /// numbers). The eval's pushes are forces, and the model-based expert falls under these
    /// far less often than under the overwrites, so a warm start can show pushed states.
    Force,
}

/// The push schedules (see `sim::pushes`); by default base-velocity overwrites like the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PushConfig {
    pub enabled: bool,
    pub kind: PushMedium,
    /// With `kind = "force"`: newtons per m/s of the drawn push (100: a 0.75 m/s tug is 75 N).
    pub newtons_per_m_s: f64,
    pub tug_interval_s: f64,
    pub tug_max_xy_m_s: f64,
    pub tug_max_z_m_s: f64,
    pub tug_hold_steps: [u32; 2],
    pub leash_interval_s: f64,
    pub leash_duration_s: f64,
    pub leash_speed_m_s: f64,
}

impl PushConfig {
    /// The medium and its scale as the force estimator's data generator takes them: one
    /// place applies a push either way (`force_data::PushKind::step`).
    pub fn push_kind(&self) -> crate::force_data::PushKind {
        match self.kind {
            PushMedium::VelocityOverwrite => crate::force_data::PushKind::VelocityOverwrite,
            PushMedium::Force => crate::force_data::PushKind::Force {
                newtons_per_m_s: self.newtons_per_m_s,
            },
        }
    }
}

impl Default for PushConfig {
    fn default() -> Self {
        let p = PushScheduleConfig::default();
        Self {
            enabled: true,
            kind: PushMedium::VelocityOverwrite,
            newtons_per_m_s: 100.0,
            tug_interval_s: p.tug_interval_s,
            tug_max_xy_m_s: p.tug_max_xy_m_s,
            tug_max_z_m_s: p.tug_max_z_m_s,
            tug_hold_steps: [p.tug_hold_steps.0, p.tug_hold_steps.1],
            leash_interval_s: p.leash_interval_s,
            leash_duration_s: p.leash_duration_s,
            leash_speed_m_s: p.leash_speed_m_s,
        }
    }
}

/// One environment's settings; the defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicyEnvConfig {
    pub episode_s: f64,
    /// The policy's step (the physics runs at the simulation's own rate within it).
    pub policy_dt_s: f64,
    /// Ground friction uniform in this range, drawn per episode.
    pub friction: [f64; 2],
    /// Terminate below this trunk height ...
    pub min_base_height_m: f64,
    /// ... or when anything but a foot touches the ground (base, hips, thighs, calves).
    pub terminate_on_body_contact: bool,
    pub command: CommandConfig,
    pub rewards: RewardConfig,
    pub noise: NoiseConfig,
    pub pushes: PushConfig,
    /// The simulated robot each episode walks (`sim::condition`): `ideal` (the paper's
    /// comparison, what every shipped policy so far trained on) or any other condition, whose
    /// draws (`hard`: actuators' strength, payload and its place, delay, sensor biases) are
    /// made per episode from the episode's seed. The ground friction is always `friction`'s
    /// draw (for `hard` the same range).
    pub condition: Condition,
    /// The physics solver's iterations (substeps) per step: 1 walks and takes pushes as 2,
    /// 4 and 8 do, at a third of 2's cost (docs/benchmarks.md, "Training throughput"); the
    /// evaluations and the stack keep `sim`'s own setting (2).
    pub solver_iterations: usize,
    /// The physics (and motor PD) step inside each policy step: the paper's 5 ms
    /// (decimation 4), where the stack's `sim` runs 2 ms as the robot's 500 Hz board does; a
    /// policy trained on the coarser PD walks on the finer (docs/benchmarks.md).
    pub physics_dt_s: f64,
}

impl Default for PolicyEnvConfig {
    fn default() -> Self {
        Self {
            episode_s: 20.0,
            policy_dt_s: 0.02,
            friction: [0.5, 1.25],
            min_base_height_m: 0.25,
            terminate_on_body_contact: true,
            command: CommandConfig::default(),
            rewards: RewardConfig::default(),
            noise: NoiseConfig::default(),
            pushes: PushConfig::default(),
            condition: Condition::Ideal,
            solver_iterations: 1,
            physics_dt_s: 0.005,
        }
    }
}

/// The command line's overrides of the simulated robot and its physics (each unset one
/// leaves the table's, or a resumed checkpoint's, as it is).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Simulation {
    pub condition: Option<Condition>,
    pub physics_dt_s: Option<f64>,
    pub solver_iterations: Option<usize>,
}

impl Simulation {
    pub fn apply(&self, env: &mut PolicyEnvConfig) {
        if let Some(c) = self.condition {
            env.condition = c;
        }
        if let Some(dt) = self.physics_dt_s {
            env.physics_dt_s = dt;
        }
        if let Some(n) = self.solver_iterations {
            env.solver_iterations = n;
        }
    }
}

use stack_config::validate_table;

impl stack_config::Validate for PolicyEnvConfig {
    fn validate(&self, p: &mut Vec<stack_config::Invalid>) {
        use stack_config::Invalid;
        validate_table(p, "command", &self.command);
        validate_table(p, "rewards", &self.rewards);
        let pos = |v: f64| v > 0.0 && v.is_finite();
        for (k, v) in [
            ("episode_s", self.episode_s),
            ("policy_dt_s", self.policy_dt_s),
        ] {
            if !pos(v) {
                p.push(Invalid::new(k, "must be positive"));
            }
        }
        if !is_range(self.friction) {
            p.push(Invalid::new(
                "friction",
                "needs [low, high] with low <= high",
            ));
        }
        if self.friction[0] < 0.0 {
            p.push(Invalid::new("friction", "must not be negative"));
        }
        if !pos(self.pushes.newtons_per_m_s) {
            p.push(Invalid::new("pushes.newtons_per_m_s", "must be positive"));
        }
        if self.pushes.tug_hold_steps[0] > self.pushes.tug_hold_steps[1] {
            p.push(Invalid::new("pushes.tug_hold_steps", "needs [low, high]"));
        }
        if !(self.physics_dt_s > 0.0 && self.physics_dt_s <= self.policy_dt_s) {
            p.push(Invalid::new(
                "physics_dt_s",
                "must be positive and no longer than policy_dt_s",
            ));
        }
        if !(1..=50).contains(&self.solver_iterations) {
            p.push(Invalid::new("solver_iterations", "must be 1 to 50"));
        }
    }
}

/// Each reward term of one step, already scaled and multiplied by the policy step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RewardTerms {
    pub tracking_lin_vel: f64,
    pub tracking_ang_vel: f64,
    pub lin_vel_z: f64,
    pub ang_vel_xy: f64,
    pub torques: f64,
    pub dof_acc: f64,
    pub feet_air_time: f64,
    pub action_rate: f64,
    pub dof_pos_limits: f64,
}

impl RewardTerms {
    pub const NAMES: [&'static str; 9] = [
        "tracking_lin_vel",
        "tracking_ang_vel",
        "lin_vel_z",
        "ang_vel_xy",
        "torques",
        "dof_acc",
        "feet_air_time",
        "action_rate",
        "dof_pos_limits",
    ];

    pub fn values(&self) -> [f64; 9] {
        [
            self.tracking_lin_vel,
            self.tracking_ang_vel,
            self.lin_vel_z,
            self.ang_vel_xy,
            self.torques,
            self.dof_acc,
            self.feet_air_time,
            self.action_rate,
            self.dof_pos_limits,
        ]
    }

    pub fn sum(&self) -> f64 {
        self.values().iter().sum()
    }
}

/// What one policy step gave.
#[derive(Debug, Clone)]
pub struct Step {
    pub reward: f64,
    pub terms: RewardTerms,
    /// The episode ended by a fall (a body contact or a low trunk).
    pub terminated: bool,
    /// The episode reached its length.
    pub truncated: bool,
    /// Labels for the estimators: the true base velocity (body frame) and the tug push in
    /// the yaw frame (zero outside tugs), as the force estimator's training labels it.
    pub velocity_label: [f32; 3],
    pub force_label: [f32; 3],
}

pub struct PolicyEnv {
    pub config: PolicyEnvConfig,
    model: RobotModel,
    robot: SimRobot,
    sensors: Sensors,
    rng: ChaCha8Rng,
    pushes: Option<PushSchedule>,
    state: LowState,
    pub command: VelocityCommand,
    last_action: [f32; 12],
    last_dq: [f64; 12],
    air_time_s: [f64; 4],
    in_contact: [bool; 4],
    step_in_episode: u64,
    physics_per_step: usize,
    push_label: [f32; 3],
    /// The newest state with the accelerometer's mean over the last policy step
    /// (`neural_net::observation::MeanAcceleration`): what the observation and the estimators
    /// read, as the run-time policy and `StateSampler` give it.
    observed: LowState,
}

impl PolicyEnv {
    /// An environment standing at the start of an episode.
    pub fn new(model: &RobotModel, config: PolicyEnvConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let trial = config.condition.trial(seed);
        let physics = PhysicsConfig {
            ground_friction: rng.random_range(config.friction[0]..=config.friction[1]),
            solver_iterations: config.solver_iterations,
            dt_s: config.physics_dt_s,
            ..trial.physics
        };
        let physics_per_step = (config.policy_dt_s / physics.dt_s).round().max(1.0) as usize;
        let mut robot = SimRobot::new(model, physics);
        robot.settle_in_default_pose(0.2);
        let mut sensors = Sensors::with_errors(
            SensorNoise::default(),
            trial.sensor_errors,
            ChaCha8Rng::seed_from_u64(seed ^ 0x5eed),
        );
        let state = sensors.low_state(&robot);
        let pushes = config.pushes.enabled.then(|| {
            let p = config.pushes;
            PushSchedule::new(
                PushScheduleConfig {
                    policy_dt_s: config.policy_dt_s,
                    tug_interval_s: p.tug_interval_s,
                    tug_max_xy_m_s: p.tug_max_xy_m_s,
                    tug_max_z_m_s: p.tug_max_z_m_s,
                    tug_hold_steps: (p.tug_hold_steps[0], p.tug_hold_steps[1]),
                    leash_interval_s: p.leash_interval_s,
                    leash_duration_s: p.leash_duration_s,
                    leash_speed_m_s: p.leash_speed_m_s,
                },
                seed.wrapping_add(17),
            )
        });
        let mut env = Self {
            config,
            model: model.clone(),
            last_dq: robot.joint_velocities(),
            robot,
            sensors,
            rng,
            pushes,
            state,
            command: VelocityCommand::default(),
            last_action: [0.0; 12],
            air_time_s: [0.0; 4],
            in_contact: [true; 4],
            step_in_episode: 0,
            physics_per_step,
            push_label: [0.0; 3],
            observed: state,
        };
        env.command = env.sample_command();
        env
    }

    /// A command drawn from the config's ranges (planar commands under the threshold zeroed).
    pub fn sample_command(&mut self) -> VelocityCommand {
        let c = self.config.command;
        // Drawn only when asked for, so that runs without it keep their random streams.
        // One uniform number picks standing, single-axis or the paper's draw, so that a
        // standing share alone draws as it always did.
        let pick = if c.standing_share > 0.0 || c.single_axis_share > 0.0 {
            self.rng.random::<f64>()
        } else {
            1.0
        };
        if pick < c.standing_share {
            return VelocityCommand::default();
        }
        let single_axis = if pick < c.standing_share + c.single_axis_share {
            Some(self.rng.random_range(0..3))
        } else {
            None
        };
        let mut draw = |r: [f64; 2]| {
            if r[0] == r[1] {
                r[0]
            } else {
                self.rng.random_range(r[0]..=r[1])
            }
        };
        let (vx, vy, wz) = if let Some(axis) = single_axis {
            match axis {
                0 => (draw(c.vx_m_s), 0.0, 0.0),
                1 => (0.0, draw(c.vy_m_s), 0.0),
                _ => (0.0, 0.0, draw(c.wz_rad_s)),
            }
        } else {
            (draw(c.vx_m_s), draw(c.vy_m_s), draw(c.wz_rad_s))
        };
        let planar = vx.hypot(vy) >= c.zero_below_m_s;
        VelocityCommand {
            vx_m_s: if planar { vx as f32 } else { 0.0 },
            vy_m_s: if planar { vy as f32 } else { 0.0 },
            wz_rad_s: wz as f32,
            ..Default::default()
        }
    }

    /// The policy's observation now, with the estimators' outputs (and the config's noise).
    pub fn observation(
        &mut self,
        velocity_estimate: [f32; 3],
        force_estimate: [f32; 3],
    ) -> [f32; 48] {
        let mut s = self.observed;
        let n = self.config.noise;
        let mut u = |a: f64| {
            if a > 0.0 {
                self.rng.random_range(-a..=a) as f32
            } else {
                0.0
            }
        };
        for v in &mut s.imu_accel_m_s2 {
            *v += u(n.accel_m_s2);
        }
        for v in &mut s.q_rad {
            *v += u(n.joint_position_rad);
        }
        for v in &mut s.dq_rad_s {
            *v += u(n.joint_velocity_rad_s);
        }
        observation(
            &s,
            &self.command,
            &self.model.default_pose,
            &self.last_action,
            velocity_estimate,
            force_estimate,
        )
    }

    /// The physics step inside each policy step.
    pub fn physics_dt_s(&self) -> f64 {
        self.robot.config().dt_s
    }

    /// The newest sensor state (with the sensors' noise).
    pub fn low_state(&self) -> &LowState {
        &self.state
    }

    pub fn robot(&self) -> &SimRobot {
        &self.robot
    }

    /// Applies an action (policy joint order) for one policy step.
    pub fn step(&mut self, action: &[f32; 12]) -> Step {
        let cmd = action_to_low_cmd(action, &self.model.default_pose);
        self.step_with(&mut |_| cmd, |_| *action)
    }

    /// One policy step whose motors take, at every physics step, the command `control` gives
    /// for the newest sensor state (another controller driving the robot: DAgger's expert);
    /// `action` then names the policy action that step stands for (the observation's
    /// previous action and the action-rate term), given the environment's count of physics
    /// steps.
    pub fn step_with(
        &mut self,
        control: &mut dyn FnMut(&LowState) -> LowCmd,
        action: impl FnOnce(usize) -> [f32; 12],
    ) -> Step {
        let dt = self.config.policy_dt_s;
        let yaw = self.robot.base().orientation.euler_angles().2;
        let push = self
            .pushes
            .as_mut()
            .and_then(|p| p.at(self.step_in_episode, yaw));
        self.push_label = match push {
            Some(p) => {
                let b = UnitQuaternion::from_euler_angles(0.0, 0.0, -yaw) * p.label_world_m_s;
                [b.x as f32, b.y as f32, b.z as f32]
            }
            None => [0.0; 3],
        };
        if let Some(f) = self
            .config
            .pushes
            .push_kind()
            .step(push.as_ref(), &mut self.robot)
        {
            self.robot.set_external_force(f);
        }
        let mut torque_sq = 0.0;
        let mut accel = MeanAcceleration::default();
        for _ in 0..self.physics_per_step {
            let cmd = control(&self.state);
            self.robot.step_low_cmd(&cmd);
            torque_sq += self
                .robot
                .joint_torques()
                .iter()
                .map(|t| t * t)
                .sum::<f64>();
            self.state = self.sensors.low_state(&self.robot);
            accel.push(&self.state);
        }
        self.observed = accel.take_into(&self.state);
        torque_sq /= self.physics_per_step as f64;
        let action = &action(self.physics_per_step);
        self.step_in_episode += 1;
        let terms = self.reward_terms(action, torque_sq, dt);
        let mut reward = terms.sum();
        if self.config.rewards.only_positive {
            reward = reward.max(0.0);
        }
        let b = self.robot.base();
        let terminated = b.position_m.z < self.config.min_base_height_m
            || (self.config.terminate_on_body_contact && self.robot.non_foot_contact());
        let truncated = self.step_in_episode as f64 * dt >= self.config.episode_s;
        let v_body = b.orientation.inverse() * b.linear_velocity_world_m_s;
        let resample_every = (self.config.command.resample_s / dt).round().max(1.0) as u64;
        if self.step_in_episode.is_multiple_of(resample_every) {
            self.command = self.sample_command();
        }
        self.last_action = *action;
        Step {
            reward,
            terms,
            terminated,
            truncated,
            velocity_label: [v_body.x as f32, v_body.y as f32, v_body.z as f32],
            force_label: self.push_label,
        }
    }

    fn reward_terms(&mut self, action: &[f32; 12], torque_sq: f64, dt: f64) -> RewardTerms {
        let r = self.config.rewards;
        let b = self.robot.base();
        let inv = b.orientation.inverse();
        let v = inv * b.linear_velocity_world_m_s;
        let w = inv * b.angular_velocity_world_rad_s;
        let c = &self.command;
        let lin_err = (c.vx_m_s as f64 - v.x).powi(2) + (c.vy_m_s as f64 - v.y).powi(2);
        let ang_err = (c.wz_rad_s as f64 - w.z).powi(2);
        let dq = self.robot.joint_velocities();
        let acc_sq: f64 = dq
            .iter()
            .zip(&self.last_dq)
            .map(|(a, b)| ((a - b) / dt).powi(2))
            .sum();
        self.last_dq = dq;
        let rate_sq: f64 = action
            .iter()
            .zip(&self.last_action)
            .map(|(a, b)| f64::from(a - b).powi(2))
            .sum();
        // Joint limits: the part of each joint's angle beyond `soft_limit` of its range.
        let q = self.robot.joint_positions();
        let beyond: f64 = self
            .model
            .joints
            .iter()
            .zip(q)
            .map(|(j, q)| {
                let mid = (j.lower_rad + j.upper_rad) / 2.0;
                let half = (j.upper_rad - j.lower_rad) / 2.0 * r.soft_limit;
                ((mid - half) - q).max(0.0) + (q - (mid + half)).max(0.0)
            })
            .sum();
        // Air time: rewarded at each touchdown, by how much longer than the target the foot
        // was in the air; only while commanded to move.
        let feet = self.robot.foot_forces_n();
        let moving = (c.vx_m_s as f64).hypot(c.vy_m_s as f64) > 0.1;
        let mut air = 0.0;
        for (k, f) in feet.iter().enumerate() {
            let contact = *f > 1.0;
            self.air_time_s[k] += dt;
            if contact && !self.in_contact[k] {
                air += self.air_time_s[k] - r.air_time_target_s;
            }
            if contact {
                self.air_time_s[k] = 0.0;
            }
            self.in_contact[k] = contact;
        }
        if !moving {
            air = 0.0;
        }
        RewardTerms {
            tracking_lin_vel: r.tracking_lin_vel * (-lin_err / r.tracking_sigma).exp() * dt,
            tracking_ang_vel: r.tracking_ang_vel * (-ang_err / r.tracking_sigma).exp() * dt,
            lin_vel_z: r.lin_vel_z * v.z * v.z * dt,
            ang_vel_xy: r.ang_vel_xy * (w.x * w.x + w.y * w.y) * dt,
            torques: r.torques * torque_sq * dt,
            dof_acc: r.dof_acc * acc_sq * dt,
            feet_air_time: r.feet_air_time * air * dt,
            action_rate: r.action_rate * rate_sq * dt,
            dof_pos_limits: r.dof_pos_limits * beyond * dt,
        }
    }

    /// The 42-value state the velocity and force estimators read (the observation's first
    /// 42 values, without noise).
    pub fn estimator_state(&self) -> [f32; 42] {
        neural_net::observation::state(
            &self.observed,
            &self.command,
            &self.model.default_pose,
            &self.last_action,
        )
    }
}
