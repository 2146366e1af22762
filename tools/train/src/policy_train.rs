//! `train policy`'s loop: PPO over `PolicyEnv`s stepped on threads, the velocity estimator
//! trained on every minibatch and the force estimator (the paper's CNN) on windows with
//! tug labels, and checkpoints that resume exactly.
//!
//! Exact resume without saving physics worlds: every environment starts a new episode at
//! each checkpoint iteration (seeded from the run's seed, the iteration and the env index),
//! and every random draw of an iteration comes from a generator seeded the same way. A
//! checkpoint then holds all the run's state: the networks, both optimisers' moments and
//! step counts, the learning rate and the iteration.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::VarMap;
use ipc_types::VelocityCommand;
use neural_net::cnn::{HISTORY, OUTPUTS};
use neural_net::observation::STATE_LEN;
use neural_net::StateWindow;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;
use serde::{Deserialize, Serialize};

use crate::force_train::{self, clip_grad_norm, ForceNet};
use crate::policy_env::{PolicyEnv, PolicyEnvConfig, RewardTerms};
use crate::ppo::{
    adapt_learning_rate, gae, gaussian_entropy, gaussian_log_prob, surrogate_loss, value_loss,
    ActorCritic, PpoConfig,
};

/// What the policy reads as the force estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ForceInput {
    /// The co-trained CNN's estimate (the paper's `learned`).
    Estimate,
    /// Zero always (the paper's `learned-no-est`); the CNN is not trained.
    Zero,
}

/// Settings of one training run beside the environment and PPO tables. (Fields missing from
/// an older checkpoint's JSON take their defaults.)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RunSettings {
    pub seed: u64,
    /// Threads stepping the environments.
    pub threads: usize,
    pub force_input: ForceInput,
    /// A checkpoint (and new episodes everywhere) every this many iterations.
    pub checkpoint_every: usize,
    /// The force estimator's minibatch and learning rate (the paper's: 64, 1e-3).
    pub force_batch: usize,
    pub force_learning_rate: f64,
    /// Share of the force estimator's training windows that may carry a zero label.
    pub force_max_zero_fraction: f64,
    /// Weight of an imitation term in PPO's loss: the actor's mean squared error against
    /// the warm start's expert labels ([`Trainer::set_imitation`]), on a minibatch of them
    /// beside each PPO minibatch; 0: PPO alone (the paper). It keeps a warm-started gait
    /// while PPO learns from the reward (without it, learned-v3 resumed to 2,500 iterations
    /// drifted into standing still: docs/locomotion.md).
    pub imitation_coef: f64,
    /// The imitation weight's factor per PPO iteration.
    pub imitation_decay: f64,
    /// The iteration the weight and its decay count from: 0, or the checkpoint's iteration
    /// where a resume retuned them ([`Trainer::load_checkpoint_retuning_imitation`]). Part of
    /// the run's history, so a plain resume takes it from the checkpoint.
    pub imitation_from_iteration: usize,
    /// The first this many environments act with the actor's mean (no exploration noise),
    /// and when non-zero only their windows train the force estimator: under the rollouts'
    /// noise (std ~0.37 at learned-v9) a fresh CNN learns next to nothing of the tug, on
    /// mean-action walks it learns (`examples/force_probe --action-std`). 0: every
    /// environment explores and trains the estimator (the paper's). Their steps still go to
    /// PPO. A resume may change it ([`Trainer::set_force_clean_envs`]).
    pub force_clean_envs: usize,
    /// When non-zero, the force estimator trains on minibatches drawn from a ring of the
    /// last this many selected windows rather than on the rollout's alone: one rollout of our
    /// few environments holds a handful of tugs, consecutive windows of each, and a CNN
    /// stepped through them in order chases the latest few (the paper's 4,096 environments
    /// give thousands an iteration). The ring travels in the checkpoints. 0: the rollout's
    /// windows only (the paper's). A resume may change it ([`Trainer::set_force_replay`]).
    pub force_replay_windows: usize,
    /// With a ring: minibatches drawn from it per iteration (0: as many as the rollout's
    /// selected windows make, about 3 from 24 clean environments). A resume may change it.
    pub force_replay_batches: usize,
    /// Weight of a mirror-symmetry term in PPO's loss: the mean squared difference between
    /// the actor's mean on each minibatch observation mirrored left-right and the mirror of
    /// its mean on the observation (`neural_net::observation::mirror_observation`). The A1 is
    /// symmetric, the learned policies were not (learned-v9 to v11 crabbed and turned right
    /// more weakly than left, v15 yaws walking straight, docs/locomotion-history.md). 0: none (the paper's). A
    /// resume may change it ([`Trainer::set_symmetry_coef`]).
    pub symmetry_coef: f64,
}

impl Default for RunSettings {
    fn default() -> Self {
        Self {
            seed: 1,
            threads: 2,
            force_input: ForceInput::Estimate,
            checkpoint_every: 50,
            force_batch: 64,
            force_learning_rate: 1e-3,
            force_max_zero_fraction: 0.2,
            imitation_coef: 0.0,
            imitation_decay: 1.0,
            imitation_from_iteration: 0,
            force_clean_envs: 0,
            force_replay_windows: 0,
            force_replay_batches: 0,
            symmetry_coef: 0.0,
        }
    }
}

/// Adam whose state is tensors with names, so a checkpoint can hold it.
pub struct Adam {
    pub learning_rate: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    pub steps: u64,
    params: Vec<(String, Var)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
}

/// The trainable tensors of a VarMap, sorted by name (all but `norm.*`).
pub fn named_trainable(varmap: &VarMap) -> Vec<(String, Var)> {
    let data = varmap.data().lock().expect("varmap lock");
    let mut named: Vec<(String, Var)> = data
        .iter()
        .filter(|(n, _)| !n.starts_with("norm."))
        .map(|(n, v)| (n.clone(), v.clone()))
        .collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    named
}

impl Adam {
    pub fn new(params: Vec<(String, Var)>, learning_rate: f64) -> candle_core::Result<Self> {
        let zeros = |p: &Var| p.as_tensor().zeros_like();
        let m = params
            .iter()
            .map(|(_, p)| zeros(p))
            .collect::<candle_core::Result<Vec<_>>>()?;
        let v = params
            .iter()
            .map(|(_, p)| zeros(p))
            .collect::<candle_core::Result<Vec<_>>>()?;
        Ok(Self {
            learning_rate,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            steps: 0,
            params,
            m,
            v,
        })
    }

    pub fn vars(&self) -> Vec<Var> {
        self.params.iter().map(|(_, v)| v.clone()).collect()
    }

    pub fn step(&mut self, grads: &candle_core::backprop::GradStore) -> candle_core::Result<()> {
        self.steps += 1;
        let t = self.steps as i32;
        let c1 = 1.0 - self.beta1.powi(t);
        let c2 = 1.0 - self.beta2.powi(t);
        for (k, (_, p)) in self.params.iter().enumerate() {
            let Some(g) = grads.get(p.as_tensor()) else {
                continue;
            };
            // A variable's gradient is not detached by candle's backward: it still refers to
            // the forward pass's activations. Moments built from it would hold every past
            // step's graph through the one before (40 MB an iteration with the force ring).
            let g = &g.detach();
            let m = ((&self.m[k] * self.beta1)? + (g * (1.0 - self.beta1))?)?;
            let v = ((&self.v[k] * self.beta2)? + (g.sqr()? * (1.0 - self.beta2))?)?;
            let update = ((&m / c1)? / ((&v / c2)?.sqrt()? + self.eps)?)?;
            p.set(&(p.as_tensor() - (update * self.learning_rate)?)?)?;
            self.m[k] = m;
            self.v[k] = v;
        }
        Ok(())
    }

    /// The moments as named tensors (`PREFIX.m.NAME`, `PREFIX.v.NAME`).
    fn save_into(&self, prefix: &str, out: &mut HashMap<String, Tensor>) {
        for (k, (name, _)) in self.params.iter().enumerate() {
            out.insert(format!("{prefix}.m.{name}"), self.m[k].clone());
            out.insert(format!("{prefix}.v.{name}"), self.v[k].clone());
        }
    }

    fn load_from(&mut self, prefix: &str, map: &HashMap<String, Tensor>) -> Result<(), TrainError> {
        for (k, (name, _)) in self.params.iter().enumerate() {
            for (which, slot) in [("m", &mut self.m[k]), ("v", &mut self.v[k])] {
                let key = format!("{prefix}.{which}.{name}");
                let t = map
                    .get(&key)
                    .ok_or_else(|| TrainError::Checkpoint(format!("no tensor {key}")))?;
                if t.dims() != slot.dims() {
                    return Err(TrainError::Checkpoint(format!(
                        "{key}: shape {:?}, expected {:?}",
                        t.dims(),
                        slot.dims()
                    )));
                }
                *slot = t.clone();
            }
        }
        Ok(())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// One iteration's figures (a CSV row).
#[derive(Debug, Clone, Default, Serialize)]
pub struct IterationStats {
    pub iteration: usize,
    pub env_steps: u64,
    pub steps_per_s: f64,
    /// Over the episodes that ended in this iteration (NaN when none did).
    pub episodes: usize,
    pub mean_return: f64,
    pub mean_episode_s: f64,
    pub falls: usize,
    /// Each reward term summed over an episode, averaged over the episodes that ended.
    pub terms: [f64; 9],
    pub surrogate_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub velocity_loss: f64,
    pub force_loss: f64,
    pub kl: f64,
    pub learning_rate: f64,
    pub action_std: f64,
    /// Mean |command - true velocity| over the rollout's steps (x, y planar and yaw rate).
    pub tracking_error_m_s: f64,
    /// The imitation term's mean squared error (NaN when the run has none) and its weight.
    pub imitation_loss: f64,
    pub imitation_coef: f64,
    /// The symmetry term's mean squared error, before its weight (NaN when the run has none).
    pub symmetry_loss: f64,
    /// Where the iteration's time went (not in the CSV, whose columns resumed runs share):
    /// the rollout's environment steps on the worker threads, its network passes on the
    /// main thread (`steps_per_s` counts the whole rollout), and the updates after it.
    pub rollout_env_s: f64,
    pub rollout_nets_s: f64,
    pub update_s: f64,
}

impl IterationStats {
    pub fn csv_header() -> String {
        let mut h = vec![
            "iteration",
            "env_steps",
            "steps_per_s",
            "episodes",
            "mean_return",
            "mean_episode_s",
            "falls",
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
        h.extend(RewardTerms::NAMES.iter().map(|n| format!("term_{n}")));
        h.extend(
            [
                "surrogate_loss",
                "value_loss",
                "entropy",
                "velocity_loss",
                "force_loss",
                "kl",
                "learning_rate",
                "action_std",
                "tracking_error_m_s",
                "imitation_loss",
                "imitation_coef",
                "symmetry_loss",
            ]
            .map(String::from),
        );
        h.join(",")
    }

    pub fn csv_row(&self) -> String {
        let mut v = vec![
            self.iteration.to_string(),
            self.env_steps.to_string(),
            format!("{:.1}", self.steps_per_s),
            self.episodes.to_string(),
            format!("{:.5}", self.mean_return),
            format!("{:.3}", self.mean_episode_s),
            self.falls.to_string(),
        ];
        v.extend(self.terms.iter().map(|t| format!("{t:.6}")));
        v.extend(
            [
                self.surrogate_loss,
                self.value_loss,
                self.entropy,
                self.velocity_loss,
                self.force_loss,
                self.kl,
                self.learning_rate,
                self.action_std,
                self.tracking_error_m_s,
                self.imitation_loss,
                self.imitation_coef,
                self.symmetry_loss,
            ]
            .map(|x| format!("{x:.6e}")),
        );
        v.join(",")
    }
}

/// The means over an update's minibatches (NaN for a term the run has not).
struct UpdateMeans {
    surrogate: f64,
    value: f64,
    entropy: f64,
    velocity: f64,
    kl: f64,
    imitation: f64,
    symmetry: f64,
}

/// The left-right mirrors as matrices acting on rows: observations (48 x 48) and actions
/// (12 x 12), row i the mirror of the i-th unit vector (both mirrors are linear), so that
/// `obs.matmul(m)` mirrors every row of a minibatch.
fn mirror_matrices(device: &Device) -> candle_core::Result<(Tensor, Tensor)> {
    use neural_net::observation::mirror_action;
    use neural_net::observation::mirror_observation;
    fn matrix<const N: usize>(
        mirror: fn(&[f32; N]) -> [f32; N],
        device: &Device,
    ) -> candle_core::Result<Tensor> {
        let rows: Vec<f32> = (0..N)
            .flat_map(|i| {
                let mut e = [0.0f32; N];
                e[i] = 1.0;
                mirror(&e)
            })
            .collect();
        Tensor::from_vec(rows, (N, N), device)
    }
    Ok((
        matrix(mirror_observation, device)?,
        matrix(mirror_action, device)?,
    ))
}

/// What a checkpoint's JSON beside its tensors says.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointInfo {
    pub iteration: usize,
    pub env_steps: u64,
    pub learning_rate: f64,
    pub adam_steps: u64,
    pub velocity_adam_steps: u64,
    pub force_adam_steps: u64,
    pub force_normalisation_set: bool,
    pub settings: RunSettings,
    /// The environment the run was in (a warm-started run fine-tunes in the warm start's
    /// command ranges).
    pub env_config: PolicyEnvConfig,
    /// The force replay ring's write position (its windows are tensors beside the weights).
    #[serde(default)]
    pub force_replay_next: usize,
}

/// The force estimator's ring of selected windows ([`RunSettings::force_replay_windows`]).
#[derive(Default)]
struct ForceReplay {
    /// `HISTORY * STATE_LEN` values a window.
    windows: Vec<f32>,
    labels: Vec<[f32; OUTPUTS]>,
    /// Where the next window goes once the ring is full.
    next: usize,
}

impl ForceReplay {
    fn push(&mut self, window: &[f32], label: [f32; OUTPUTS], capacity: usize) {
        let w = window.len();
        if self.labels.len() < capacity {
            self.windows.extend_from_slice(window);
            self.labels.push(label);
        } else {
            let k = self.next % self.labels.len();
            self.windows[k * w..(k + 1) * w].copy_from_slice(window);
            self.labels[k] = label;
            self.next = (k + 1) % self.labels.len();
        }
    }
}

/// An environment slot: the env, its episode's running sums and its force history.
struct Slot {
    env: PolicyEnv,
    episode_return: f64,
    episode_terms: [f64; 9],
    episode_steps: u64,
    history: StateWindow,
    /// Episodes begun in this slot since the last checkpoint (their seeds).
    episodes_begun: u64,
}

/// One environment's step, as the worker thread that took it hands it back.
struct Stepped {
    step: crate::policy_env::Step,
    command: VelocityCommand,
    /// The estimators' state after the step (the ended episode's last, when it ended).
    after: [f32; STATE_LEN],
    /// When the step ended the episode: the next episode's first state.
    next_episode: Option<[f32; STATE_LEN]>,
}

/// One rollout's samples, flat: index `t * envs + e`.
#[derive(Default)]
struct Rollout {
    obs: Vec<f32>,
    est_state: Vec<f32>,
    actions: Vec<f32>,
    mean: Vec<f32>,
    log_prob: Vec<f64>,
    values: Vec<f64>,
    rewards: Vec<f64>,
    dones: Vec<bool>,
    velocity_labels: Vec<f32>,
    /// Force windows (HISTORY x STATE_LEN each) and their labels.
    force_windows: Vec<f32>,
    force_labels: Vec<[f32; OUTPUTS]>,
}

pub struct Trainer {
    model: RobotModel,
    pub env_config: PolicyEnvConfig,
    pub ppo: PpoConfig,
    pub settings: RunSettings,
    pub net: ActorCritic,
    /// Actor, critic and action noise (KL-adaptive learning rate).
    pub adam: Adam,
    /// The velocity estimator, at a fixed learning rate: sharing the KL-adapted one, it
    /// learned nothing once the KL had pushed the rate to its floor.
    pub velocity_adam: Adam,
    pub force_varmap: VarMap,
    pub force_adam: Adam,
    force_norm_set: bool,
    force_replay: ForceReplay,
    slots: Vec<Slot>,
    /// The imitation term's data: observations (48 a row) and expert labels (12 a row).
    imitation: Option<(Vec<f32>, Vec<f32>)>,
    pub iteration: usize,
    pub env_steps: u64,
    device: Device,
}

fn seed_for(seed: u64, iteration: usize, env: usize, episode: u64) -> u64 {
    // SplitMix-style mixing: nearby (iteration, env, episode) triples give unrelated seeds.
    let mut z = seed
        ^ (iteration as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (env as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9)
        ^ episode.wrapping_mul(0x94D0_49BB_1331_11EB);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    sim::seeds::training_stream(z ^ (z >> 31))
}

/// Rows `index` of a flat buffer of `width`-value rows, in that order.
pub fn gather_rows(src: &[f32], width: usize, index: &[usize]) -> Vec<f32> {
    index
        .iter()
        .flat_map(|&i| src[i * width..(i + 1) * width].iter().copied())
        .collect()
}

/// Fisher-Yates, from `rng` (the order a seed gives is part of an exact resume).
pub fn shuffle<T>(v: &mut [T], rng: &mut ChaCha8Rng) {
    for k in (1..v.len()).rev() {
        let j = rng.random_range(0..=k);
        v.swap(k, j);
    }
}

/// A checkpoint written before the environment named its simulated robot and physics ran
/// on the ideal robot at 2 ms with two solver iterations: an exact resume keeps them, where
/// the missing fields would otherwise take today's defaults.
fn with_physics_of_older_checkpoints(info: &mut serde_json::Value) {
    if let Some(env) = info
        .get_mut("env_config")
        .and_then(serde_json::Value::as_object_mut)
    {
        for (key, before) in [
            ("condition", serde_json::json!("ideal")),
            ("solver_iterations", serde_json::json!(2)),
            ("physics_dt_s", serde_json::json!(0.002)),
        ] {
            env.entry(key).or_insert(before);
        }
    }
}

/// `f(index, item)` for every item, on `threads` threads each taking a contiguous block; the
/// results in the items' order (so they do not depend on the thread count).
pub fn map_parallel<T: Send, R: Send>(
    items: &mut [T],
    threads: usize,
    f: impl Fn(usize, &mut T) -> R + Sync,
) -> Vec<R> {
    let per = items.len().div_ceil(threads.max(1)).max(1);
    let f = &f;
    std::thread::scope(|sc| {
        let handles: Vec<_> = items
            .chunks_mut(per)
            .enumerate()
            .map(|(c, block)| {
                sc.spawn(move || {
                    block
                        .iter_mut()
                        .enumerate()
                        .map(|(k, item)| f(c * per + k, item))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("worker thread"))
            .collect()
    })
}

/// PPO's optimiser (everything but the velocity estimator) and the velocity estimator's.
fn policy_optimisers(
    net: &ActorCritic,
    policy_lr: f64,
    velocity_lr: f64,
) -> candle_core::Result<(Adam, Adam)> {
    let (velocity, policy): (Vec<_>, Vec<_>) = named_trainable(&net.varmap)
        .into_iter()
        .partition(|(n, _)| n.starts_with("velocity_estimator."));
    Ok((
        Adam::new(policy, policy_lr)?,
        Adam::new(velocity, velocity_lr)?,
    ))
}

/// A standard normal draw (Box-Muller).
pub fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

impl Trainer {
    pub fn new(
        model: &RobotModel,
        env_config: PolicyEnvConfig,
        ppo: PpoConfig,
        settings: RunSettings,
    ) -> Result<Self, TrainError> {
        let device = Device::Cpu;
        let net = ActorCritic::new(settings.seed, ppo.init_action_std, &device)?;
        let (adam, velocity_adam) = policy_optimisers(&net, ppo.learning_rate, ppo.learning_rate)?;
        let force_varmap = force_train::init_varmap(settings.seed.wrapping_add(7), &device)?;
        {
            // The estimate starts at exactly zero (a zero output layer): the policy is not fed
            // an untrained network's noise, and a warm-started policy, which never saw a
            // force input, sees what it was trained on until the estimator learns.
            let data = force_varmap.data().lock().expect("varmap lock");
            for name in ["head.weight", "head.bias"] {
                let v = &data[name];
                v.set(&v.as_tensor().zeros_like()?)?;
            }
        }
        let force_adam = Adam::new(named_trainable(&force_varmap), settings.force_learning_rate)?;
        let mut t = Self {
            model: model.clone(),
            env_config,
            ppo,
            settings,
            net,
            adam,
            velocity_adam,
            force_varmap,
            force_adam,
            force_norm_set: false,
            force_replay: ForceReplay::default(),
            slots: Vec::new(),
            imitation: None,
            iteration: 0,
            env_steps: 0,
            device,
        };
        t.new_episodes();
        Ok(t)
    }

    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// After a warm start: the PPO optimiser starts afresh over the warm-started weights at
    /// `learning_rate` (the paper's 1e-3 moved a warm-started actor by a KL of 16 in its
    /// first minibatches), with the action noise at `action_std` (the paper's 1.0 would bury
    /// a walking policy's actions, 0.25 rad of noise on every joint), in `env_config` (the
    /// warm start's command ranges, with the pushes).
    pub fn after_warm_start(
        &mut self,
        action_std: f64,
        learning_rate: f64,
        env_config: PolicyEnvConfig,
    ) -> Result<(), TrainError> {
        let ls = Tensor::full(action_std.ln() as f32, 12, &self.device)?;
        self.varmap_var("log_std")?.set(&ls)?;
        (self.adam, self.velocity_adam) =
            policy_optimisers(&self.net, learning_rate, self.ppo.learning_rate)?;
        self.env_config = env_config;
        self.new_episodes();
        Ok(())
    }

    /// How the pushes reach the trunk from the next episode on (a resumed run's checkpoint
    /// keeps its environment otherwise); the next checkpoint records it.
    /// Changes [`RunSettings::force_clean_envs`] (after a resume: a new stage, not an exact
    /// continuation; the run's later checkpoints keep the new value).
    pub fn set_force_clean_envs(&mut self, envs: usize) {
        self.settings.force_clean_envs = envs;
    }

    /// Starts the co-trained force estimator afresh (after a resume: a new stage): new weights
    /// from `seed` with the zero output layer of a new run, new optimiser moments, and its
    /// input standardisation taken again from the next rollout; the policy and the replay
    /// ring stay. learned-v9's estimator, started from it, does not learn even from windows
    /// a fresh CNN learns from (`examples/force_probe --init`).
    pub fn reinit_force_estimator(&mut self, seed: u64) -> Result<(), TrainError> {
        let fresh = force_train::init_varmap(seed, &self.device)?;
        let fresh = fresh.data().lock().expect("varmap lock");
        let data = self.force_varmap.data().lock().expect("varmap lock");
        for (name, v) in data.iter() {
            let t = fresh
                .get(name)
                .ok_or_else(|| TrainError::Checkpoint(format!("no fresh tensor {name}")))?
                .as_tensor();
            if name.starts_with("head.") {
                v.set(&t.zeros_like()?)?;
            } else {
                v.set(t)?;
            }
        }
        drop(data);
        self.force_adam = Adam::new(
            named_trainable(&self.force_varmap),
            self.settings.force_learning_rate,
        )?;
        self.force_norm_set = false;
        Ok(())
    }

    /// Changes [`RunSettings::force_replay_batches`] (after a resume: a new stage).
    pub fn set_force_replay_batches(&mut self, batches: usize) {
        self.settings.force_replay_batches = batches;
    }

    /// Changes [`RunSettings::force_replay_windows`] (after a resume: a new stage). A smaller
    /// ring keeps its newest windows.
    pub fn set_force_replay(&mut self, windows: usize) {
        self.settings.force_replay_windows = windows;
        let r = &mut self.force_replay;
        if r.labels.len() > windows {
            let w = HISTORY * STATE_LEN;
            let n = r.labels.len();
            let order: Vec<usize> = (0..n).map(|i| (r.next + i) % n).skip(n - windows).collect();
            let windows_kept = gather_rows(&r.windows, w, &order);
            let labels_kept = order.iter().map(|&i| r.labels[i]).collect();
            *r = ForceReplay {
                windows: windows_kept,
                labels: labels_kept,
                next: 0,
            };
        }
    }

    /// Changes [`RunSettings::symmetry_coef`] (after a resume: a new stage, not an exact
    /// continuation). The run's later checkpoints keep it.
    pub fn set_symmetry_coef(&mut self, coef: f64) {
        self.settings.symmetry_coef = coef;
    }

    pub fn set_push_medium(&mut self, kind: crate::policy_env::PushMedium) {
        self.env_config.pushes.kind = kind;
    }

    /// Replaces the command draws (after a resume: a new stage, not an exact continuation).
    /// The environments draw from it at their next command; the checkpoints keep it.
    /// The simulated robot and physics from here on (a resume's new stage: the shipped
    /// policy continued on the `hard` robot, say); what `simulation` leaves unset stays.
    pub fn set_simulation(&mut self, simulation: crate::policy_env::Simulation) {
        simulation.apply(&mut self.env_config);
    }

    pub fn set_command(&mut self, command: crate::policy_env::CommandConfig) {
        self.env_config.command = command;
    }

    /// Replaces the reward's scales (after a resume: a new stage, not an exact continuation;
    /// the critic learnt the old reward's values and relearns). The checkpoints keep it.
    pub fn set_rewards(&mut self, rewards: crate::policy_env::RewardConfig) {
        self.env_config.rewards = rewards;
    }

    /// The data of the imitation term (`RunSettings::imitation_coef`): the warm start's
    /// observations and expert labels (`dagger::Samples`). Kept in checkpoints.
    pub fn set_imitation(
        &mut self,
        observations: &[f32],
        labels: &[f32],
    ) -> Result<(), TrainError> {
        if !observations.len().is_multiple_of(48)
            || !labels.len().is_multiple_of(12)
            || observations.len() / 48 != labels.len() / 12
            || labels.is_empty()
        {
            return Err(TrainError::Checkpoint(format!(
                "imitation data: {} observation values and {} label values are not rows of 48 and 12 alike",
                observations.len(),
                labels.len()
            )));
        }
        self.imitation = Some((observations.to_vec(), labels.to_vec()));
        Ok(())
    }

    /// The imitation term's weight in this iteration (0 without data).
    fn imitation_coef_now(&self) -> f64 {
        match self.imitation {
            Some(_) => {
                let since = self
                    .iteration
                    .saturating_sub(self.settings.imitation_from_iteration);
                self.settings.imitation_coef * self.settings.imitation_decay.powi(since as i32)
            }
            None => 0.0,
        }
    }

    fn varmap_var(&self, name: &str) -> Result<Var, TrainError> {
        self.net
            .varmap
            .data()
            .lock()
            .expect("varmap lock")
            .get(name)
            .cloned()
            .ok_or_else(|| TrainError::Checkpoint(format!("no tensor {name}")))
    }

    fn new_env(&self, env: usize, episode: u64) -> PolicyEnv {
        PolicyEnv::new(
            &self.model,
            self.env_config,
            seed_for(self.settings.seed, self.iteration, env, episode),
        )
    }

    /// Every environment starts a new episode (at checkpoints; see the module's comment).
    fn new_episodes(&mut self) {
        self.slots = (0..self.ppo.envs)
            .map(|e| {
                let env = self.new_env(e, 0);
                let mut history = StateWindow::default();
                history.push(env.estimator_state());
                Slot {
                    env,
                    episode_return: 0.0,
                    episode_terms: [0.0; 9],
                    episode_steps: 0,
                    history,
                    episodes_begun: 1,
                }
            })
            .collect();
    }

    /// Every env's observation now (the estimators' outputs in it) and estimator state.
    fn observe(&mut self, force_net: &ForceNet) -> Result<(Vec<f32>, Vec<f32>), TrainError> {
        let n = self.slots.len();
        let est_flat: Vec<f32> = self
            .slots
            .iter()
            .flat_map(|s| s.env.estimator_state())
            .collect();
        let v_est = Self::rows(&self.net.velocity_estimator.forward(&self.tensor(
            est_flat.clone(),
            n,
            STATE_LEN,
        )?)?)?;
        let mut f_est = vec![[0.0f32; OUTPUTS]; n];
        if self.settings.force_input == ForceInput::Estimate && self.force_norm_set {
            let full: Vec<usize> = (0..n)
                .filter(|e| self.slots[*e].history.is_full())
                .collect();
            if !full.is_empty() {
                let mut x = Vec::with_capacity(full.len() * HISTORY * STATE_LEN);
                for &e in &full {
                    for s in self.slots[e].history.window().expect("full") {
                        x.extend_from_slice(&s);
                    }
                }
                let xt = Tensor::from_vec(x, (full.len(), HISTORY, STATE_LEN), &self.device)?;
                let out = Self::rows(&force_net.forward(&xt)?)?;
                for (k, &e) in full.iter().enumerate() {
                    f_est[e] = [out[k][0], out[k][1], out[k][2]];
                }
            }
        }
        let mut obs = Vec::with_capacity(n * 48);
        for (e, s) in self.slots.iter_mut().enumerate() {
            let v = [v_est[e][0], v_est[e][1], v_est[e][2]];
            obs.extend_from_slice(&s.env.observation(v, f_est[e]));
        }
        Ok((obs, est_flat))
    }

    fn tensor(&self, data: Vec<f32>, rows: usize, cols: usize) -> candle_core::Result<Tensor> {
        Tensor::from_vec(data, (rows, cols), &self.device)
    }

    fn rows(t: &Tensor) -> candle_core::Result<Vec<Vec<f32>>> {
        t.to_dtype(DType::F32)?.to_vec2::<f32>()
    }

    /// One iteration: a rollout of `steps_per_env` steps in every env, then PPO's epochs.
    pub fn iteration(&mut self) -> Result<IterationStats, TrainError> {
        let started = std::time::Instant::now();
        if self.iteration > 0
            && self
                .iteration
                .is_multiple_of(self.settings.checkpoint_every)
        {
            self.new_episodes();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed_for(
            self.settings.seed ^ 0xA5A5,
            self.iteration,
            usize::MAX,
            0,
        ));
        let n = self.ppo.envs;
        let steps = self.ppo.steps_per_env;
        let mut ro = Rollout::default();
        let mut stats = IterationStats {
            iteration: self.iteration,
            ..Default::default()
        };
        let (mut ended_return, mut ended_len, mut ended_terms) = (0.0, 0.0, [0.0; 9]);
        let mut tracking_sum = 0.0;
        let std: Vec<f32> = self.net.log_std.exp()?.to_vec1::<f32>()?;
        let log_std = self.net.log_std.clone();
        let dt = self.env_config.policy_dt_s;
        let use_force = self.settings.force_input == ForceInput::Estimate;
        let clean = self.settings.force_clean_envs.min(n);
        let force_net = ForceNet::new(&self.force_varmap)?;
        let (mut nets_s, mut env_s) = (0.0, 0.0);
        for _t in 0..steps {
            let nets_started = std::time::Instant::now();
            let (obs, est_flat) = self.observe(&force_net)?;
            let obs_t = self.tensor(obs.clone(), n, 48)?;
            let mean_t = self.net.actor.forward(&obs_t)?;
            let value: Vec<f32> = self.net.critic.forward(&obs_t)?.squeeze(1)?.to_vec1()?;
            let mean = Self::rows(&mean_t)?;
            let mut actions = Vec::with_capacity(n * 12);
            for (e, m) in mean.iter().enumerate() {
                for (k, mu) in m.iter().enumerate() {
                    actions.push(if e < clean {
                        *mu
                    } else {
                        mu + std[k] * normal(&mut rng) as f32
                    });
                }
            }
            let act_t = self.tensor(actions.clone(), n, 12)?;
            let logp: Vec<f32> = gaussian_log_prob(&act_t, &mean_t, &log_std)?.to_vec1()?;
            nets_s += nets_started.elapsed().as_secs_f64();
            let env_started = std::time::Instant::now();
            let (model, env_config) = (&self.model, self.env_config);
            let (seed, iteration) = (self.settings.seed, self.iteration);
            // The next episode starts on the worker too: a new robot settles for 0.2 s,
            // which on the main thread cost as much as stepping while a young policy fell
            // every half second.
            let results = map_parallel(&mut self.slots, self.settings.threads, |e, s| {
                let a: [f32; 12] = actions[e * 12..(e + 1) * 12]
                    .try_into()
                    .expect("12 actions");
                let step = s.env.step(&a);
                let command = s.env.command;
                let after = s.env.estimator_state();
                let next_episode = (step.terminated || step.truncated).then(|| {
                    let k = s.episodes_begun;
                    s.episodes_begun += 1;
                    s.env = PolicyEnv::new(model, env_config, seed_for(seed, iteration, e, k));
                    s.env.estimator_state()
                });
                Stepped {
                    step,
                    command,
                    after,
                    next_episode,
                }
            });
            env_s += env_started.elapsed().as_secs_f64();
            for (e, stepped) in results.iter().enumerate() {
                let r = &stepped.step;
                let slot = &mut self.slots[e];
                let mut reward = r.reward;
                // A time-out is not a failure: bootstrap it with the state's value.
                if r.truncated && !r.terminated {
                    reward += self.ppo.gamma * value[e] as f64;
                }
                let c = stepped.command;
                let vb = r.velocity_label;
                tracking_sum +=
                    ((c.vx_m_s - vb[0]).powi(2) + (c.vy_m_s - vb[1]).powi(2)).sqrt() as f64;
                slot.episode_return += r.reward;
                for (a, b) in slot.episode_terms.iter_mut().zip(r.terms.values()) {
                    *a += b;
                }
                slot.episode_steps += 1;
                // The window ending at the state after the step, labelled with that step's
                // push: the force estimator's data (`force_data`) is laid out the same way.
                slot.history.push(stepped.after);
                if use_force && (clean == 0 || e < clean) {
                    if let Some(w) = slot.history.window() {
                        for s in w {
                            ro.force_windows.extend_from_slice(&s);
                        }
                        ro.force_labels.push(r.force_label);
                    }
                }
                let done = r.terminated || r.truncated;
                ro.rewards.push(reward);
                ro.dones.push(done);
                ro.values.push(value[e] as f64);
                ro.log_prob.push(logp[e] as f64);
                ro.velocity_labels.extend_from_slice(&r.velocity_label);
                if done {
                    stats.episodes += 1;
                    stats.falls += usize::from(r.terminated);
                    ended_return += slot.episode_return;
                    ended_len += slot.episode_steps as f64 * dt;
                    for (a, b) in ended_terms.iter_mut().zip(slot.episode_terms) {
                        *a += b;
                    }
                    slot.episode_return = 0.0;
                    slot.episode_terms = [0.0; 9];
                    slot.episode_steps = 0;
                    slot.history.clear();
                    slot.history
                        .push(stepped.next_episode.expect("a new episode"));
                }
            }
            ro.obs.extend_from_slice(&obs);
            ro.est_state.extend_from_slice(&est_flat);
            ro.actions.extend_from_slice(&actions);
            for m in &mean {
                ro.mean.extend_from_slice(m);
            }
        }
        // The value of the state after the last step, for GAE's bootstrap.
        let (last_obs, _) = self.observe(&force_net)?;
        let last_value: Vec<f32> = self
            .net
            .critic
            .forward(&self.tensor(last_obs, n, 48)?)?
            .squeeze(1)?
            .to_vec1()?;
        let rollout_s = started.elapsed().as_secs_f64();
        stats.rollout_env_s = env_s;
        stats.rollout_nets_s = nets_s;
        let batch = n * steps;
        self.env_steps += batch as u64;
        stats.env_steps = self.env_steps;
        stats.steps_per_s = batch as f64 / rollout_s.max(1e-9);
        stats.tracking_error_m_s = tracking_sum / batch as f64;
        if stats.episodes > 0 {
            let k = stats.episodes as f64;
            stats.mean_return = ended_return / k;
            stats.mean_episode_s = ended_len / k;
            stats.terms = ended_terms.map(|x| x / k);
        } else {
            stats.mean_return = f64::NAN;
            stats.mean_episode_s = f64::NAN;
            stats.terms = [f64::NAN; 9];
        }

        // GAE per env (the rollout is time-major).
        let mut advantages = vec![0.0; batch];
        let mut returns = vec![0.0; batch];
        for (e, last) in last_value.iter().enumerate() {
            let idx: Vec<usize> = (0..steps).map(|t| t * n + e).collect();
            let r: Vec<f64> = idx.iter().map(|&i| ro.rewards[i]).collect();
            let v: Vec<f64> = idx.iter().map(|&i| ro.values[i]).collect();
            let d: Vec<bool> = idx.iter().map(|&i| ro.dones[i]).collect();
            let (a, ret) = gae(&r, &v, &d, *last as f64, self.ppo.gamma, self.ppo.lambda);
            for (k, &i) in idx.iter().enumerate() {
                advantages[i] = a[k];
                returns[i] = ret[k];
            }
        }
        let mean_adv = advantages.iter().sum::<f64>() / batch as f64;
        let std_adv = (advantages
            .iter()
            .map(|a| (a - mean_adv).powi(2))
            .sum::<f64>()
            / batch as f64)
            .sqrt()
            + 1e-8;
        for a in &mut advantages {
            *a = (*a - mean_adv) / std_adv;
        }

        let update_started = std::time::Instant::now();
        let updates = self.ppo_update(&mut rng, &ro, &advantages, &returns)?;
        stats.surrogate_loss = updates.surrogate;
        stats.value_loss = updates.value;
        stats.entropy = updates.entropy;
        stats.velocity_loss = updates.velocity;
        stats.kl = updates.kl;
        stats.imitation_loss = updates.imitation;
        stats.symmetry_loss = updates.symmetry;
        stats.imitation_coef = self.imitation_coef_now();
        if use_force {
            stats.force_loss = self.force_update(&mut rng, &ro)?;
        }
        stats.update_s = update_started.elapsed().as_secs_f64();
        stats.learning_rate = self.adam.learning_rate;
        stats.action_std = {
            let s: Vec<f32> = self.net.log_std.exp()?.to_vec1()?;
            s.iter().map(|x| *x as f64).sum::<f64>() / s.len() as f64
        };
        self.iteration += 1;
        Ok(stats)
    }

    /// PPO's epochs over the rollout; the means of its losses over the minibatches.
    fn ppo_update(
        &mut self,
        rng: &mut ChaCha8Rng,
        ro: &Rollout,
        advantages: &[f64],
        returns: &[f64],
    ) -> Result<UpdateMeans, TrainError> {
        let batch = advantages.len();
        let mb = (batch / self.ppo.minibatches.max(1)).max(1);
        let old_log_std: Vec<f32> = self.net.log_std.to_vec1()?;
        let imitation_coef = self.imitation_coef_now();
        let mut sums = [0.0f64; 5];
        let (mut imitation_sum, mut imitation_count) = (0.0, 0usize);
        let symmetry_coef = self.settings.symmetry_coef;
        let mirrors = if symmetry_coef > 0.0 {
            Some(mirror_matrices(&self.device)?)
        } else {
            None
        };
        let mut symmetry_sum = 0.0;
        let mut count = 0usize;
        let mut order: Vec<usize> = (0..batch).collect();
        let vars = self.adam.vars();
        let velocity_vars = self.velocity_adam.vars();
        for _ in 0..self.ppo.epochs {
            shuffle(&mut order, rng);
            for chunk in order.chunks(mb) {
                let m = chunk.len();
                let gather = |src: &[f32], w: usize| gather_rows(src, w, chunk);
                let gather64 =
                    |src: &[f64]| -> Vec<f32> { chunk.iter().map(|&i| src[i] as f32).collect() };
                let obs = self.tensor(gather(&ro.obs, 48), m, 48)?;
                let act = self.tensor(gather(&ro.actions, 12), m, 12)?;
                let old_mean = self.tensor(gather(&ro.mean, 12), m, 12)?;
                let est = self.tensor(gather(&ro.est_state, STATE_LEN), m, STATE_LEN)?;
                let vel = self.tensor(gather(&ro.velocity_labels, 3), m, 3)?;
                let dev = &self.device;
                let adv = Tensor::from_vec(gather64(advantages), m, dev)?;
                let ret = Tensor::from_vec(gather64(returns), m, dev)?;
                let old_v = Tensor::from_vec(gather64(&ro.values), m, dev)?;
                let old_lp = Tensor::from_vec(gather64(&ro.log_prob), m, dev)?;

                let mean = self.net.actor.forward(&obs)?;
                let lp = gaussian_log_prob(&act, &mean, &self.net.log_std)?;
                let ratio = (lp - old_lp)?.exp()?;
                let surr = surrogate_loss(&ratio, &adv, self.ppo.clip)?;
                let v = self.net.critic.forward(&obs)?.squeeze(1)?;
                let vl = value_loss(&v, &old_v, &ret, self.ppo.clip, self.ppo.clip_value)?;
                let ent = gaussian_entropy(&self.net.log_std)?;
                let vel_loss =
                    candle_nn::loss::mse(&self.net.velocity_estimator.forward(&est)?, &vel)?;
                let loss =
                    ((&surr + (&vl * self.ppo.value_coef)?)? - (&ent * self.ppo.entropy_coef)?)?;
                let mut loss = (loss + &vel_loss)?;
                if let (true, Some((im_obs, im_lab))) = (imitation_coef > 0.0, &self.imitation) {
                    let rows = im_lab.len() / 12;
                    let pick: Vec<usize> = (0..m.min(rows))
                        .map(|_| rng.random_range(0..rows))
                        .collect();
                    let k = pick.len();
                    let o = self.tensor(gather_rows(im_obs, 48, &pick), k, 48)?;
                    let l = self.tensor(gather_rows(im_lab, 12, &pick), k, 12)?;
                    let im = candle_nn::loss::mse(&self.net.actor.forward(&o)?, &l)?;
                    imitation_sum += crate::ppo::scalar(&im)?;
                    imitation_count += 1;
                    loss = (loss + (im * imitation_coef)?)?;
                }
                if let Some((obs_mirror, action_mirror)) = &mirrors {
                    let on_mirrored = self.net.actor.forward(&obs.matmul(obs_mirror)?)?;
                    let sym = candle_nn::loss::mse(&on_mirrored, &mean.matmul(action_mirror)?)?;
                    symmetry_sum += crate::ppo::scalar(&sym)?;
                    loss = (loss + (sym * symmetry_coef)?)?;
                }

                // KL(old || new) of the diagonal Gaussians, mean over the minibatch.
                let kl = {
                    let new_ls = self.net.log_std.detach();
                    let old_ls = Tensor::from_vec(old_log_std.clone(), 12, dev)?;
                    let new_var = new_ls.affine(2.0, 0.0)?.exp()?;
                    let old_var = old_ls.affine(2.0, 0.0)?.exp()?;
                    let d2 = old_mean.sub(&mean.detach())?.sqr()?;
                    let term = d2
                        .broadcast_add(&old_var)?
                        .broadcast_div(&new_var.affine(2.0, 0.0)?)?
                        .broadcast_add(&new_ls.sub(&old_ls)?)?
                        .affine(1.0, -0.5)?;
                    crate::ppo::scalar(&term.sum(1)?.mean_all()?)?
                };
                if self.ppo.desired_kl > 0.0 {
                    self.adam.learning_rate =
                        adapt_learning_rate(self.adam.learning_rate, kl, self.ppo.desired_kl);
                }
                let mut grads = loss.backward()?;
                // The two parameter sets are disjoint: one backward pass serves both.
                clip_grad_norm(&mut grads, &vars, self.ppo.max_grad_norm)?;
                clip_grad_norm(&mut grads, &velocity_vars, self.ppo.max_grad_norm)?;
                self.adam.step(&grads)?;
                self.velocity_adam.step(&grads)?;
                for (s, x) in sums.iter_mut().zip([
                    crate::ppo::scalar(&surr)?,
                    crate::ppo::scalar(&vl)?,
                    crate::ppo::scalar(&ent)?,
                    crate::ppo::scalar(&vel_loss)?,
                    kl,
                ]) {
                    *s += x;
                }
                count += 1;
            }
        }
        let c = count.max(1) as f64;
        let imitation = if imitation_count > 0 {
            imitation_sum / imitation_count as f64
        } else {
            f64::NAN
        };
        Ok(UpdateMeans {
            surrogate: sums[0] / c,
            value: sums[1] / c,
            entropy: sums[2] / c,
            velocity: sums[3] / c,
            kl: sums[4] / c,
            imitation,
            symmetry: if mirrors.is_some() && count > 0 {
                symmetry_sum / c
            } else {
                f64::NAN
            },
        })
    }

    /// One pass of the force CNN over the rollout's windows: every window with a tug label,
    /// and zero-labelled ones up to the allowed share. The mean MSE (NaN without tugs).
    fn force_update(&mut self, rng: &mut ChaCha8Rng, ro: &Rollout) -> Result<f64, TrainError> {
        let labels = &ro.force_labels;
        if labels.is_empty() {
            return Ok(f64::NAN);
        }
        let w = HISTORY * STATE_LEN;
        if !self.force_norm_set {
            // The input standardisation from the first rollout's windows (their newest state).
            let (mut sum, mut sq) = ([0.0f64; STATE_LEN], [0.0f64; STATE_LEN]);
            for i in 0..labels.len() {
                let s = &ro.force_windows[i * w + (HISTORY - 1) * STATE_LEN..(i + 1) * w];
                for (j, v) in s.iter().enumerate() {
                    sum[j] += *v as f64;
                    sq[j] += (*v as f64).powi(2);
                }
            }
            let k = labels.len() as f64;
            let mean: Vec<f32> = sum.iter().map(|s| (s / k) as f32).collect();
            let std: Vec<f32> = sum
                .iter()
                .zip(&sq)
                .map(|(s, q)| ((q / k - (s / k).powi(2)).max(0.0).sqrt().max(1e-3)) as f32)
                .collect();
            let data = self.force_varmap.data().lock().expect("varmap lock");
            data["norm.mean"].set(&Tensor::from_vec(mean, STATE_LEN, &self.device)?)?;
            data["norm.std"].set(&Tensor::from_vec(std, STATE_LEN, &self.device)?)?;
            drop(data);
            self.force_norm_set = true;
        }
        let (mut tug, mut zero): (Vec<usize>, Vec<usize>) =
            (0..labels.len()).partition(|&i| labels[i].iter().any(|v| v.abs() > 1e-6));
        if tug.is_empty() {
            return Ok(f64::NAN);
        }
        let f = self.settings.force_max_zero_fraction;
        let allowed = ((tug.len() as f64) * f / (1.0 - f).max(1e-6)).floor() as usize;
        shuffle(&mut zero, rng);
        zero.truncate(allowed);
        tug.extend(zero);
        shuffle(&mut tug, rng);
        let capacity = self.settings.force_replay_windows;
        let b = self.settings.force_batch.max(1);
        // With a ring: `force_replay_batches` minibatches (or as many as the rollout's windows
        // make), each drawn from the whole ring, this rollout's windows in it already.
        let (source_windows, source_labels, batches): (&[f32], &[[f32; OUTPUTS]], Vec<Vec<usize>>) =
            if capacity > 0 {
                for &i in &tug {
                    self.force_replay.push(
                        &ro.force_windows[i * w..(i + 1) * w],
                        labels[i],
                        capacity,
                    );
                }
                let n = self.force_replay.labels.len();
                let count = match self.settings.force_replay_batches {
                    0 => tug.len().div_ceil(b),
                    k => k,
                };
                let batches = (0..count)
                    .map(|_| (0..b.min(n)).map(|_| rng.random_range(0..n)).collect())
                    .collect();
                (
                    &self.force_replay.windows,
                    &self.force_replay.labels,
                    batches,
                )
            } else {
                (
                    &ro.force_windows,
                    labels,
                    tug.chunks(b).map(|c| c.to_vec()).collect(),
                )
            };
        let net = ForceNet::new(&self.force_varmap)?;
        let vars = self.force_adam.vars();
        let (mut sum, mut count) = (0.0, 0);
        for chunk in &batches {
            let x = gather_rows(source_windows, w, chunk);
            let y: Vec<f32> = chunk.iter().flat_map(|&i| source_labels[i]).collect();
            let xt = Tensor::from_vec(x, (chunk.len(), HISTORY, STATE_LEN), &self.device)?;
            let yt = Tensor::from_vec(y, (chunk.len(), OUTPUTS), &self.device)?;
            let loss = candle_nn::loss::mse(&net.forward(&xt)?, &yt)?;
            let mut grads = loss.backward()?;
            clip_grad_norm(&mut grads, &vars, 1.0)?;
            self.force_adam.step(&grads)?;
            sum += crate::ppo::scalar(&loss)?;
            count += 1;
        }
        Ok(sum / count.max(1) as f64)
    }

    /// Writes `DIR/iter_NNNNNN.safetensors` and `.json`; returns the tensors' path.
    pub fn save_checkpoint(&self, dir: &Path) -> Result<std::path::PathBuf, TrainError> {
        std::fs::create_dir_all(dir)?;
        let mut map = HashMap::new();
        for (name, v) in self.net.varmap.data().lock().expect("varmap lock").iter() {
            map.insert(format!("policy.{name}"), v.as_tensor().clone());
        }
        for (name, v) in self.force_varmap.data().lock().expect("varmap lock").iter() {
            map.insert(format!("force.{name}"), v.as_tensor().clone());
        }
        self.adam.save_into("adam", &mut map);
        self.velocity_adam.save_into("velocity_adam", &mut map);
        self.force_adam.save_into("force_adam", &mut map);
        let replay = &self.force_replay;
        if !replay.labels.is_empty() {
            let n = replay.labels.len();
            map.insert(
                "force_replay.windows".into(),
                Tensor::from_vec(
                    replay.windows.clone(),
                    (n, HISTORY * STATE_LEN),
                    &self.device,
                )?,
            );
            map.insert(
                "force_replay.labels".into(),
                Tensor::from_vec(
                    replay
                        .labels
                        .iter()
                        .flatten()
                        .copied()
                        .collect::<Vec<f32>>(),
                    (n, OUTPUTS),
                    &self.device,
                )?,
            );
        }
        if let Some((obs, lab)) = &self.imitation {
            let rows = lab.len() / 12;
            map.insert(
                "imitation.observations".into(),
                self.tensor(obs.clone(), rows, 48)?,
            );
            map.insert(
                "imitation.labels".into(),
                self.tensor(lab.clone(), rows, 12)?,
            );
        }
        let stem = dir.join(format!("iter_{:06}", self.iteration));
        let path = stem.with_extension("safetensors");
        candle_core::safetensors::save(&map, &path)?;
        let info = CheckpointInfo {
            iteration: self.iteration,
            env_steps: self.env_steps,
            learning_rate: self.adam.learning_rate,
            adam_steps: self.adam.steps,
            velocity_adam_steps: self.velocity_adam.steps,
            force_adam_steps: self.force_adam.steps,
            force_normalisation_set: self.force_norm_set,
            settings: self.settings,
            env_config: self.env_config,
            force_replay_next: self.force_replay.next,
        };
        let json = serde_json::to_string_pretty(&info).map_err(std::io::Error::other)?;
        std::fs::write(stem.with_extension("json"), json)?;
        Ok(path)
    }

    /// Continues from a checkpoint written by [`save_checkpoint`] (its settings must be this
    /// trainer's; the environment comes from the checkpoint, PPO's table is the caller's to
    /// keep the same).
    pub fn load_checkpoint(&mut self, path: &Path) -> Result<(), TrainError> {
        self.load(path, false)
    }

    /// Like [`load_checkpoint`](Self::load_checkpoint), except that the imitation weight and
    /// its decay are this trainer's, not the checkpoint's: they count from the checkpoint's
    /// iteration on. A new stage of a run (say, loosening the warm start's hold on a gait
    /// PPO has taken over), not an exact continuation; everything else must match as ever.
    pub fn load_checkpoint_retuning_imitation(&mut self, path: &Path) -> Result<(), TrainError> {
        self.load(path, true)
    }

    fn load(&mut self, path: &Path, retune_imitation: bool) -> Result<(), TrainError> {
        let info: CheckpointInfo = {
            let json = std::fs::read_to_string(path.with_extension("json"))?;
            let mut value: serde_json::Value = serde_json::from_str(&json)
                .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", path.display())))?;
            with_physics_of_older_checkpoints(&mut value);
            serde_json::from_value(value)
                .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", path.display())))?
        };
        // The clean envs are the checkpoint's unless the caller sets them anew afterwards.
        let mut mine = RunSettings {
            imitation_from_iteration: info.settings.imitation_from_iteration,
            force_clean_envs: info.settings.force_clean_envs,
            force_replay_windows: info.settings.force_replay_windows,
            force_replay_batches: info.settings.force_replay_batches,
            symmetry_coef: info.settings.symmetry_coef,
            ..self.settings
        };
        let retuned = retune_imitation
            && (mine.imitation_coef != info.settings.imitation_coef
                || mine.imitation_decay != info.settings.imitation_decay);
        if retune_imitation {
            mine.imitation_coef = info.settings.imitation_coef;
            mine.imitation_decay = info.settings.imitation_decay;
        }
        if info.settings != mine {
            return Err(TrainError::Checkpoint(format!(
                "{}: written with other settings than this run's ({}; the rest must match \
                 for an exact resume)",
                path.display(),
                settings_differences(&info.settings, &mine)
            )));
        }
        self.settings.force_clean_envs = info.settings.force_clean_envs;
        self.settings.force_replay_windows = info.settings.force_replay_windows;
        self.settings.force_replay_batches = info.settings.force_replay_batches;
        self.settings.symmetry_coef = info.settings.symmetry_coef;
        self.settings.imitation_from_iteration = if retuned {
            info.iteration
        } else {
            info.settings.imitation_from_iteration
        };
        if !info
            .iteration
            .is_multiple_of(self.settings.checkpoint_every)
        {
            return Err(TrainError::Checkpoint(format!(
                "{}: iteration {} is not a checkpoint iteration",
                path.display(),
                info.iteration
            )));
        }
        let map = candle_core::safetensors::load(path, &self.device)?;
        for (prefix, varmap) in [("policy", &self.net.varmap), ("force", &self.force_varmap)] {
            let data = varmap.data().lock().expect("varmap lock");
            for (name, v) in data.iter() {
                let key = format!("{prefix}.{name}");
                let t = map
                    .get(&key)
                    .ok_or_else(|| TrainError::Checkpoint(format!("no tensor {key}")))?;
                v.set(t)
                    .map_err(|e| TrainError::Checkpoint(format!("{key}: {e}")))?;
            }
        }
        self.adam.load_from("adam", &map)?;
        self.velocity_adam.load_from("velocity_adam", &map)?;
        self.velocity_adam.steps = info.velocity_adam_steps;
        self.force_adam.load_from("force_adam", &map)?;
        self.adam.learning_rate = info.learning_rate;
        self.adam.steps = info.adam_steps;
        self.force_adam.steps = info.force_adam_steps;
        self.force_norm_set = info.force_normalisation_set;
        self.force_replay = match (
            map.get("force_replay.windows"),
            map.get("force_replay.labels"),
        ) {
            (Some(wt), Some(lt)) => {
                let labels: Vec<f32> = lt.flatten_all()?.to_vec1()?;
                ForceReplay {
                    windows: wt.flatten_all()?.to_vec1()?,
                    labels: labels
                        .chunks(OUTPUTS)
                        .map(|c| core::array::from_fn(|k| c[k]))
                        .collect(),
                    next: info.force_replay_next,
                }
            }
            _ => ForceReplay::default(),
        };
        self.imitation = match (
            map.get("imitation.observations"),
            map.get("imitation.labels"),
        ) {
            (Some(o), Some(l)) => Some((o.flatten_all()?.to_vec1()?, l.flatten_all()?.to_vec1()?)),
            _ => None,
        };
        if self.settings.imitation_coef > 0.0 && self.imitation.is_none() {
            return Err(TrainError::Checkpoint(format!(
                "{}: the run has an imitation term but the checkpoint holds no imitation data",
                path.display()
            )));
        }
        self.env_config = info.env_config;
        self.iteration = info.iteration;
        self.env_steps = info.env_steps;
        // No new episodes here: the next `iteration()` starts them, as it does at every
        // checkpoint iteration (building them twice costs a world per environment).
        Ok(())
    }

    /// The policy's file (`actor.*`, `velocity_estimator.*`, `critic.*`, `log_std`): what
    /// `locomotion --controller learned --policy FILE` loads.
    pub fn save_policy(&self, path: &Path) -> Result<(), TrainError> {
        Ok(self.net.varmap.save(path)?)
    }

    /// The co-trained force estimator, in the file format the force-estimator process loads.
    pub fn save_force_estimator(&self, path: &Path) -> Result<(), TrainError> {
        Ok(self.force_varmap.save(path)?)
    }
}

/// A checkpoint's weights as the files a finished run writes: its `policy.*` tensors as
/// `policy` (what `locomotion --controller learned --policy` and `eval --learned` load) and
/// its `force.*` tensors as `force_estimator`, so any checkpoint can be measured, not only a
/// run's last iteration. Returns how many tensors went into each.
pub fn checkpoint_weights(
    checkpoint: &Path,
    policy: &Path,
    force_estimator: &Path,
) -> Result<(usize, usize), TrainError> {
    let map = candle_core::safetensors::load(checkpoint, &Device::Cpu)
        .map_err(|e| TrainError::Checkpoint(format!("{}: {e}", checkpoint.display())))?;
    let mut counts = (0, 0);
    for (prefix, out, count) in [
        ("policy.", policy, &mut counts.0),
        ("force.", force_estimator, &mut counts.1),
    ] {
        let part: HashMap<String, Tensor> = map
            .iter()
            .filter_map(|(k, v)| k.strip_prefix(prefix).map(|n| (n.to_string(), v.clone())))
            .collect();
        if part.is_empty() {
            return Err(TrainError::Checkpoint(format!(
                "{}: no `{prefix}*` tensors: not a `train policy` checkpoint",
                checkpoint.display()
            )));
        }
        *count = part.len();
        candle_core::safetensors::save(&part, out)?;
    }
    Ok(counts)
}

/// Drops the rows of a run's `progress.csv` from `from_iteration` on (those a stopped run wrote
/// past the checkpoint it is resumed from, which the resume computes again), keeping the header
/// and every row before; returns how many rows went. A missing file is no rows. A file an
/// older version wrote, whose header is the start of today's, gets today's header and its
/// rows NaN in the columns added since, so the rows the resume appends line up.
pub fn truncate_progress_csv(path: &Path, from_iteration: usize) -> std::io::Result<usize> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e),
    };
    let header = IterationStats::csv_header();
    let written = text.lines().next().unwrap_or("");
    let missing = if written != header && header.starts_with(&format!("{written},")) {
        header[written.len()..].split(',').count() - 1
    } else {
        0
    };
    let mut kept = String::with_capacity(text.len());
    let mut dropped = 0;
    for (i, line) in text.lines().enumerate() {
        let iteration = line.split(',').next().and_then(|f| f.parse::<usize>().ok());
        match iteration {
            Some(it) if i > 0 && it >= from_iteration => dropped += 1,
            _ if i == 0 && missing > 0 => {
                kept.push_str(&header);
                kept.push('\n');
            }
            _ => {
                kept.push_str(line);
                kept.push_str(&",NaN".repeat(if i > 0 { missing } else { 0 }));
                kept.push('\n');
            }
        }
    }
    if dropped > 0 || missing > 0 {
        std::fs::write(path, kept)?;
    }
    Ok(dropped)
}

/// `field: checkpoint A, this run B` for each setting that differs, so a refused resume says
/// which flag to change rather than printing both structs.
fn settings_differences(checkpoint: &RunSettings, this_run: &RunSettings) -> String {
    let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) = (
        serde_json::to_value(checkpoint),
        serde_json::to_value(this_run),
    ) else {
        return format!("checkpoint {checkpoint:?}, this run {this_run:?}");
    };
    a.iter()
        .filter(|(k, v)| b.get(*k) != Some(*v))
        .map(|(k, v)| {
            let mine = b.get(k).map_or("none".to_string(), ToString::to_string);
            format!("{k}: checkpoint {v}, this run {mine}")
        })
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checkpoint from before the environment named its robot and physics resumes on what
    /// it was trained on (the ideal robot, 2 ms, two iterations), not on today's defaults;
    /// one that names them keeps its own.
    #[test]
    fn older_checkpoints_resume_on_the_physics_they_were_written_with() {
        let env_of = |info: serde_json::Value| -> PolicyEnvConfig {
            let mut info = info;
            with_physics_of_older_checkpoints(&mut info);
            serde_json::from_value(info["env_config"].clone()).unwrap()
        };
        let mut before = serde_json::to_value(PolicyEnvConfig::default()).unwrap();
        for key in ["condition", "solver_iterations", "physics_dt_s"] {
            before.as_object_mut().unwrap().remove(key);
        }
        let old = env_of(serde_json::json!({ "env_config": before }));
        assert_eq!(old.condition, sim::condition::Condition::Ideal);
        assert_eq!((old.solver_iterations, old.physics_dt_s), (2, 0.002));
        let now = PolicyEnvConfig {
            condition: sim::condition::Condition::Hard,
            ..PolicyEnvConfig::default()
        };
        let kept = env_of(serde_json::json!({ "env_config": now }));
        assert_eq!(kept, now);
        assert_ne!(
            (now.solver_iterations, now.physics_dt_s),
            (2, 0.002),
            "the defaults moved on; else this test shows nothing"
        );
    }

    /// The moments Adam keeps are plain values: were they built from the gradient as candle
    /// hands it over (still linked to the forward pass), each step's moments would hold the
    /// step before's, and every graph since the start with them, a leak of about 2.5 MB a
    /// force-estimator step that took a training past 18 GB.
    #[test]
    fn adam_keeps_its_moments_apart_from_the_graphs_they_came_from() {
        let dev = Device::Cpu;
        let varmap = crate::force_train::init_varmap(1, &dev).unwrap();
        let mut adam = Adam::new(named_trainable(&varmap), 1e-3).unwrap();
        let net = ForceNet::new(&varmap).unwrap();
        let x = Tensor::ones((4, HISTORY, STATE_LEN), DType::F32, &dev).unwrap();
        let loss = net.forward(&x).unwrap().sqr().unwrap().mean_all().unwrap();
        let grads = loss.backward().unwrap();
        assert!(
            adam.params
                .iter()
                .any(|(_, p)| grads.get(p.as_tensor()).is_some_and(|g| g.track_op())),
            "candle now detaches a variable's gradient: this test no longer guards anything"
        );
        adam.step(&grads).unwrap();
        assert!(adam.m.iter().chain(&adam.v).all(|t| !t.track_op()));
    }
}
