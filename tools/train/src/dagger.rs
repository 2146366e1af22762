//! The warm start: DAgger from the model-based controller into the learned controller's own
//! network and observation, and the rollout that measures a policy (student only) in any
//! environment table.
//!
//! The expert runs in every environment at the physics rate on the sensor states, whether it
//! drives the robot or not; its label for a policy step is the mean over the step's physics
//! steps of [`neural_net::observation::equivalent_action`] (the PD target that gives its torque).
//! In iteration k the expert drives each policy step with probability beta_k (1 at first:
//! behaviour cloning), the student (the actor's mean) otherwise; every visited state is
//! labelled and kept, and the actor and the velocity estimator are fitted to everything
//! gathered so far.

use candle_core::{Device, Tensor};
use ipc_types::{LowCmd, LowState};
use locomotion::mpc::{ModelBased, ModelBasedConfig};
use locomotion::Controller;
use neural_net::observation::action_to_low_cmd;
use neural_net::observation::equivalent_action;
use neural_net::observation::STATE_LEN;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use serde::Serialize;

use crate::force_train::clip_grad_norm;
use crate::policy_env::{PolicyEnv, PolicyEnvConfig, PushConfig, PushMedium};
use crate::policy_train::{
    gather_rows, map_parallel, named_trainable, normal, shuffle, Adam, TrainError,
};
use crate::ppo::{scalar, ActorCritic};

/// DAgger's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DaggerConfig {
    pub iterations: usize,
    pub envs: usize,
    pub steps_per_env: usize,
    /// Passes over everything gathered, per iteration.
    pub epochs: usize,
    pub batch: usize,
    pub learning_rate: f64,
    /// The expert's share of the first iteration, and its factor per iteration.
    pub beta_start: f64,
    pub beta_decay: f64,
    /// The oldest samples are dropped beyond this many.
    pub max_samples: usize,
    pub seed: u64,
    pub threads: usize,
    pub expert: ExpertSettings,
    /// Share of the warm start's command draws that are standing
    /// (`CommandConfig::standing_share`; the paper's draws almost never stand still).
    pub standing_share: f64,
    /// The warm start's episodes carry the environment's push schedules as forces on the
    /// trunk (`PushMedium::Force`), so that the data show the expert recovering from pushes;
    /// off: no pushes. Through the held interface it falls 9/min under these, 21/min under
    /// the paper's overwrites of the same draws, 3/min without (tests/dagger.rs, 20 s).
    pub force_pushes: bool,
}

/// The expert as DAgger runs it: the model-based controller with a slower trot and softer
/// loops than it walks with on its own, so that a 50 Hz held PD target can follow it. Over
/// the expert's command range, its previous label held (8 envs x 400 steps, `cargo run
/// --release -p train --example interface_oracle -- -1 8 400` with PERIOD, GAIN, YAW, SWING
/// set): its own settings 2.8 falls/min, tracking error 0.147 m/s, step-to-step label change
/// (mean squared, action units) 3.37; these 0 falls/min, 0.095 m/s, 0.78, yaw-rate error
/// 0.23 rad/s (0.35 with the yaw loop softened like roll and pitch).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ExpertSettings {
    pub drive: ExpertDrive,
    /// When the student drives, the expert's gait clock follows the feet it puts down
    /// (`ModelBased::follow_contacts`).
    pub follow_contacts: bool,
    /// The trot's period (the model-based controller's own: 0.2 s).
    pub gait_period_s: f64,
    /// Factors on the orientation loop's gains (kp_orientation, kd_angular): roll and
    /// pitch, and yaw.
    pub orientation_gain_scale: f64,
    pub yaw_gain_scale: f64,
    /// Factor on the swing legs' gains (swing_kp, swing_kd).
    pub swing_gain_scale: f64,
    /// Held-label drive: the action the expert drives with is its label plus Gaussian noise
    /// of this std (action units, 0.25 rad each), the label staying clean, so that the data
    /// hold the expert recovering from the errors a student makes while its trot clock stays
    /// the robot's own (DART, Laskey et al. 2017); 0: none.
    pub drive_noise_std: f64,
}

impl Default for ExpertSettings {
    fn default() -> Self {
        Self {
            drive: ExpertDrive::HeldLabel,
            follow_contacts: false,
            gait_period_s: 0.4,
            orientation_gain_scale: 0.5,
            yaw_gain_scale: 2.0,
            swing_gain_scale: 0.5,
            drive_noise_std: 0.0,
        }
    }
}

impl ExpertSettings {
    /// The settings that go with a way of driving: the held expert's defaults, or the
    /// controller's own at the physics rate.
    pub fn for_drive(drive: ExpertDrive) -> Self {
        match drive {
            ExpertDrive::HeldLabel => Self::default(),
            ExpertDrive::PhysicsRate => Self::physics_rate(),
        }
    }

    /// The model-based controller as it runs on its own (the settings before this option).
    pub fn physics_rate() -> Self {
        let c = ModelBasedConfig::default();
        Self {
            drive: ExpertDrive::PhysicsRate,
            follow_contacts: false,
            gait_period_s: c.gait_period_s,
            orientation_gain_scale: 1.0,
            yaw_gain_scale: 1.0,
            swing_gain_scale: 1.0,
            drive_noise_std: 0.0,
        }
    }

    pub fn controller_config(&self) -> ModelBasedConfig {
        let mut c = ModelBasedConfig {
            gait_period_s: self.gait_period_s,
            ..ModelBasedConfig::default()
        };
        for k in 0..2 {
            c.kp_orientation[k] *= self.orientation_gain_scale;
            c.kd_angular[k] *= self.orientation_gain_scale;
        }
        c.kp_orientation[2] *= self.yaw_gain_scale;
        c.kd_angular[2] *= self.yaw_gain_scale;
        c.swing_kp *= self.swing_gain_scale;
        c.swing_kd *= self.swing_gain_scale;
        c
    }
}

/// How the expert drives the steps it drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default, clap::ValueEnum)]
pub enum ExpertDrive {
    /// Its previous step's label held as the policy's PD target for the step (the first step
    /// of an episode: its first command's equivalent action): the student's own interface, so
    /// the states it shows are those a student's held targets produce. Measured at 0.5 m/s
    /// (`cargo run --release -p train --example interface_oracle`): 1.5 falls/min, where the
    /// first command's equivalent action held falls 33/min.
    #[default]
    HeldLabel,
    /// Its own commands at the physics rate (torques and gains the policy cannot give).
    PhysicsRate,
}

impl Default for DaggerConfig {
    fn default() -> Self {
        Self {
            iterations: 20,
            envs: 16,
            steps_per_env: 100,
            epochs: 4,
            batch: 512,
            learning_rate: 1e-3,
            beta_start: 1.0,
            beta_decay: 0.7,
            max_samples: 400_000,
            seed: 1,
            threads: 2,
            expert: ExpertSettings::default(),
            standing_share: 0.0,
            force_pushes: false,
        }
    }
}

/// The environment the expert can be asked to walk: commands within its limits, no
/// velocity-overwrite pushes (which it does not survive), and the stack's physics, the
/// one its controller was tuned on and steps at (at 5 ms it falls on the ideal robot).
pub fn expert_env(mut env: PolicyEnvConfig) -> PolicyEnvConfig {
    let stack = sim::PhysicsConfig::default();
    env.physics_dt_s = stack.dt_s;
    env.solver_iterations = stack.solver_iterations;
    let m = ModelBasedConfig::default().max_command;
    let clip = |r: [f64; 2], lo: f64, hi: f64| [r[0].max(lo), r[1].min(hi)];
    env.command.vx_m_s = clip(env.command.vx_m_s, -0.5, m[0]);
    env.command.vy_m_s = clip(env.command.vy_m_s, -m[1], m[1]);
    env.command.wz_rad_s = clip(env.command.wz_rad_s, -m[2], m[2]);
    env.pushes.enabled = false;
    env
}

/// What a rollout measured.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct RolloutStats {
    pub steps: u64,
    /// Share of the policy steps the expert drove.
    pub expert_share: f64,
    pub mean_reward_per_step: f64,
    pub episodes_ended: usize,
    pub falls: usize,
    /// Falls per simulated minute (comparable across budgets).
    pub falls_per_min: f64,
    /// Mean |command - true velocity| (planar, m/s) and |command - yaw rate| (rad/s).
    pub tracking_error_m_s: f64,
    pub yaw_error_rad_s: f64,
}

/// One iteration of DAgger, as the CSV and the log show it.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct DaggerStats {
    pub iteration: usize,
    pub beta: f64,
    pub samples: usize,
    pub actor_loss: f64,
    pub velocity_loss: f64,
    pub rollout: RolloutStats,
}

struct Slot {
    env: PolicyEnv,
    expert: ModelBased,
    episodes: u64,
    /// The last step's label: what [`ExpertDrive::HeldLabel`] holds next.
    last_label: Option<[f32; 12]>,
}

/// Samples gathered: observations, labels (the expert's actions), estimator states, velocity
/// labels.
#[derive(Default)]
pub struct Samples {
    obs: Vec<f32>,
    labels: Vec<f32>,
    est: Vec<f32>,
    vel: Vec<f32>,
}

impl Samples {
    pub fn len(&self) -> usize {
        self.labels.len() / 12
    }

    /// Observations (48 a row) and the expert's labels (12 a row), in the order gathered.
    pub fn observations(&self) -> &[f32] {
        &self.obs
    }

    pub fn labels(&self) -> &[f32] {
        &self.labels
    }

    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    fn append(&mut self, other: Samples, max: usize) {
        self.obs.extend(other.obs);
        self.labels.extend(other.labels);
        self.est.extend(other.est);
        self.vel.extend(other.vel);
        let n = self.len();
        if n > max {
            let drop = n - max;
            self.obs.drain(..drop * 48);
            self.labels.drain(..drop * 12);
            self.est.drain(..drop * STATE_LEN);
            self.vel.drain(..drop * 3);
        }
    }
}

fn seed_for(seed: u64, iteration: usize, env: usize, episode: u64) -> u64 {
    sim::seeds::training_stream(
        seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (iteration as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9)
            ^ (env as u64).wrapping_mul(0x94D0_49BB_1331_11EB)
            ^ episode.wrapping_add(0xDA66),
    )
}

fn rows(t: &Tensor) -> candle_core::Result<Vec<Vec<f32>>> {
    t.to_vec2::<f32>()
}

/// Runs `envs` environments of `env_config` for `steps` policy steps, the expert driving each
/// step with probability `beta` and the network's actor (its mean, the velocity estimator's
/// output in the observation, a zero force estimate) otherwise; every state labelled (with
/// the expert as `expert` sets it).
#[allow(clippy::too_many_arguments)]
pub fn rollout(
    model: &RobotModel,
    net: &ActorCritic,
    env_config: PolicyEnvConfig,
    envs: usize,
    steps: usize,
    beta: f64,
    seed: u64,
    threads: usize,
    expert: &ExpertSettings,
) -> Result<(Samples, RolloutStats), TrainError> {
    let (follow, expert_drive, expert_config) = (
        expert.follow_contacts,
        expert.drive,
        expert.controller_config(),
    );
    let device = Device::Cpu;
    let mut slots: Vec<Slot> = (0..envs)
        .map(|e| Slot {
            env: PolicyEnv::new(model, env_config, seed_for(seed, 0, e, 0)),
            expert: ModelBased::new(model, expert_config),
            episodes: 1,
            last_label: None,
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xBE7A);
    let mut out = Samples::default();
    let mut stats = RolloutStats::default();
    let (mut reward, mut track, mut yaw, mut expert_steps) = (0.0, 0.0, 0.0, 0u64);
    let default_pose = model.default_pose;
    for _ in 0..steps {
        let est: Vec<f32> = slots.iter().flat_map(|s| s.env.estimator_state()).collect();
        let v = rows(&net.velocity_estimator.forward(&Tensor::from_vec(
            est.clone(),
            (envs, STATE_LEN),
            &device,
        )?)?)?;
        let mut obs = Vec::with_capacity(envs * 48);
        for (e, s) in slots.iter_mut().enumerate() {
            obs.extend_from_slice(&s.env.observation([v[e][0], v[e][1], v[e][2]], [0.0; 3]));
        }
        let mean = rows(&net.actor.forward(&Tensor::from_vec(
            obs.clone(),
            (envs, 48),
            &device,
        )?)?)?;
        let expert_drives: Vec<bool> = (0..envs).map(|_| rng.random::<f64>() < beta).collect();
        // Drawn only with noise on, so that runs without it keep their random streams.
        let drive_noise: Vec<[f32; 12]> = if expert.drive_noise_std > 0.0 {
            (0..envs)
                .map(|_| {
                    std::array::from_fn(|_| (expert.drive_noise_std * normal(&mut rng)) as f32)
                })
                .collect()
        } else {
            vec![[0.0; 12]; envs]
        };
        let results = map_parallel(&mut slots, threads, |e, s| {
            let drive = expert_drives[e];
            let student: [f32; 12] = mean[e].as_slice().try_into().expect("12 actions");
            let student_cmd = action_to_low_cmd(&student, &default_pose);
            let command = s.env.command;
            let dt = s.env.physics_dt_s();
            // Both closures below see the sum: a Cell, not two borrows.
            let sum = std::cell::Cell::new([0.0f32; 12]);
            let held_label = expert_drive == ExpertDrive::HeldLabel;
            // The held command, its label and the action it executes (the label plus noise).
            type Held = (LowCmd, [f32; 12], [f32; 12]);
            let held: std::cell::Cell<Option<Held>> = std::cell::Cell::new(None);
            let noise = drive_noise[e];
            let last_label = s.last_label;
            let expert = &mut s.expert;
            let mut control = |st: &LowState| -> LowCmd {
                if !drive && follow {
                    expert.follow_contacts(st.foot_force_n.map(|f| f > 10.0));
                }
                let c = expert.step(st, &command, None, dt);
                let mut acc = sum.get();
                for (a, b) in acc.iter_mut().zip(equivalent_action(&c, st, &default_pose)) {
                    *a += b;
                }
                sum.set(acc);
                if held_label {
                    // The held expert's decision for this step, whoever drives it.
                    let h = held.get().unwrap_or_else(|| {
                        let a =
                            last_label.unwrap_or_else(|| equivalent_action(&c, st, &default_pose));
                        let mut driven = a;
                        for (d, n) in driven.iter_mut().zip(noise) {
                            *d += n;
                        }
                        (action_to_low_cmd(&driven, &default_pose), a, driven)
                    });
                    held.set(Some(h));
                }
                if !drive {
                    student_cmd
                } else if let Some((cmd, _, _)) = held.get() {
                    cmd
                } else {
                    c
                }
            };
            let mut mean = [0.0f32; 12];
            let step = s.env.step_with(&mut control, |n| {
                mean = sum.get().map(|x| x / n as f32);
                match (drive, held.get()) {
                    (true, Some((_, _, driven))) => driven,
                    (true, None) => mean,
                    (false, _) => student,
                }
            });
            s.last_label = Some(mean);
            // Held: the label is what the held expert does in this state (its previous
            // step's mean); at the physics rate, this step's mean.
            let label = held.get().map_or(mean, |(_, a, _)| a);
            let yaw_rate = s.env.robot().base().angular_velocity_world_rad_s.z;
            (
                step,
                label,
                (command.wz_rad_s as f64 - yaw_rate).abs() as f32,
            )
        });
        for (e, (step, label, yaw_err)) in results.into_iter().enumerate() {
            let c = slots[e].env.command;
            let vb = step.velocity_label;
            track += ((c.vx_m_s - vb[0]).powi(2) + (c.vy_m_s - vb[1]).powi(2)).sqrt() as f64;
            yaw += yaw_err as f64;
            reward += step.reward;
            expert_steps += u64::from(expert_drives[e]);
            out.obs.extend_from_slice(&obs[e * 48..(e + 1) * 48]);
            out.labels.extend_from_slice(&label);
            out.est
                .extend_from_slice(&est[e * STATE_LEN..(e + 1) * STATE_LEN]);
            out.vel.extend_from_slice(&step.velocity_label);
            if step.terminated || step.truncated {
                stats.episodes_ended += 1;
                stats.falls += usize::from(step.terminated);
                let k = slots[e].episodes;
                slots[e] = Slot {
                    env: PolicyEnv::new(model, env_config, seed_for(seed, 0, e, k)),
                    expert: ModelBased::new(model, expert_config),
                    episodes: k + 1,
                    last_label: None,
                };
            }
        }
    }
    let n = (envs * steps) as f64;
    stats.steps = (envs * steps) as u64;
    stats.expert_share = expert_steps as f64 / n;
    stats.mean_reward_per_step = reward / n;
    stats.tracking_error_m_s = track / n;
    stats.yaw_error_rad_s = yaw / n;
    stats.falls_per_min = stats.falls as f64 / (n * env_config.policy_dt_s / 60.0);
    Ok((out, stats))
}

/// The actor's mean squared error against the expert's labels in `samples`.
pub fn imitation_loss(net: &ActorCritic, samples: &Samples) -> Result<f64, TrainError> {
    let n = samples.len();
    let device = Device::Cpu;
    let obs = Tensor::from_vec(samples.obs.clone(), (n, 48), &device)?;
    let lab = Tensor::from_vec(samples.labels.clone(), (n, 12), &device)?;
    Ok(scalar(&candle_nn::loss::mse(
        &net.actor.forward(&obs)?,
        &lab,
    )?)?)
}

/// The velocity estimator's mean squared error against the true velocities in `samples`.
pub fn velocity_loss(net: &ActorCritic, samples: &Samples) -> Result<f64, TrainError> {
    let n = samples.len();
    let device = Device::Cpu;
    let est = Tensor::from_vec(samples.est.clone(), (n, STATE_LEN), &device)?;
    let vel = Tensor::from_vec(samples.vel.clone(), (n, 3), &device)?;
    Ok(scalar(&candle_nn::loss::mse(
        &net.velocity_estimator.forward(&est)?,
        &vel,
    )?)?)
}

/// The environment the warm start walks: the expert's (its command limits, no pushes) with
/// `cfg`'s standing share, and with `cfg.force_pushes` the push schedules as forces.
pub fn warm_start_env(env_config: PolicyEnvConfig, cfg: &DaggerConfig) -> PolicyEnvConfig {
    let mut env = expert_env(env_config);
    env.command.standing_share = cfg.standing_share;
    if cfg.force_pushes {
        env.pushes = PushConfig {
            enabled: true,
            kind: PushMedium::Force,
            ..env_config.pushes
        };
    }
    env
}

/// DAgger into `net`'s actor and velocity estimator; `report` sees each iteration. Returns
/// each iteration's figures and everything gathered (what PPO's imitation term can keep).
pub fn warm_start(
    model: &RobotModel,
    net: &ActorCritic,
    env_config: PolicyEnvConfig,
    cfg: &DaggerConfig,
    mut report: impl FnMut(&DaggerStats),
) -> Result<(Vec<DaggerStats>, Samples), TrainError> {
    let device = Device::Cpu;
    let env = warm_start_env(env_config, cfg);
    let params: Vec<_> = named_trainable(&net.varmap)
        .into_iter()
        .filter(|(n, _)| n.starts_with("actor.") || n.starts_with("velocity_estimator."))
        .collect();
    let mut adam = Adam::new(params, cfg.learning_rate)?;
    let vars = adam.vars();
    let mut data = Samples::default();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xDA66E4);
    let mut all = Vec::new();
    for it in 0..cfg.iterations {
        let beta = cfg.beta_start * cfg.beta_decay.powi(it as i32);
        let (samples, rollout_stats) = rollout(
            model,
            net,
            env,
            cfg.envs,
            cfg.steps_per_env,
            beta,
            cfg.seed.wrapping_add(it as u64 * 7919),
            cfg.threads,
            &cfg.expert,
        )?;
        data.append(samples, cfg.max_samples);
        let n = data.len();
        let mut order: Vec<usize> = (0..n).collect();
        let (mut actor_sum, mut vel_sum, mut batches) = (0.0, 0.0, 0usize);
        for _ in 0..cfg.epochs {
            shuffle(&mut order, &mut rng);
            for chunk in order.chunks(cfg.batch.max(1)) {
                let m = chunk.len();
                let gather = |src: &[f32], w: usize| gather_rows(src, w, chunk);
                let obs = Tensor::from_vec(gather(&data.obs, 48), (m, 48), &device)?;
                let lab = Tensor::from_vec(gather(&data.labels, 12), (m, 12), &device)?;
                let est = Tensor::from_vec(gather(&data.est, STATE_LEN), (m, STATE_LEN), &device)?;
                let vel = Tensor::from_vec(gather(&data.vel, 3), (m, 3), &device)?;
                let actor_loss = candle_nn::loss::mse(&net.actor.forward(&obs)?, &lab)?;
                let vel_loss = candle_nn::loss::mse(&net.velocity_estimator.forward(&est)?, &vel)?;
                let loss = (&actor_loss + &vel_loss)?;
                let mut grads = loss.backward()?;
                clip_grad_norm(&mut grads, &vars, 1.0)?;
                adam.step(&grads)?;
                actor_sum += scalar(&actor_loss)?;
                vel_sum += scalar(&vel_loss)?;
                batches += 1;
            }
        }
        let s = DaggerStats {
            iteration: it,
            beta,
            samples: n,
            actor_loss: actor_sum / batches.max(1) as f64,
            velocity_loss: vel_sum / batches.max(1) as f64,
            rollout: rollout_stats,
        };
        report(&s);
        all.push(s);
    }
    Ok((all, data))
}
