//! PPO's parts for the learned controller (issue 8, second part; the loop that runs them over
//! `policy_env` is still to come): the paper's hyper-parameters as a TOML table, generalised
//! advantage estimation, the clipped surrogate and value losses, the KL-adaptive learning
//! rate, and the three networks in candle with the tensor names the run-time controller
//! (`locomotion::policy::LearnedPolicy`) loads: `actor.{0,2,4,6}`, `velocity_estimator.{0,2,4}`
//! (PyTorch's `nn.Sequential` numbering), plus `critic.*` and `log_std`, which it ignores.

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::VarMap;
use locomotion::policy::LearnedPolicy;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The paper's PPO settings (DeFazio et al., CoRL 2023; the authors' public rsl_rl config).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    pub envs: usize,
    pub steps_per_env: usize,
    pub iterations: usize,
    pub clip: f64,
    pub value_coef: f64,
    pub clip_value: bool,
    pub entropy_coef: f64,
    pub epochs: usize,
    pub minibatches: usize,
    pub learning_rate: f64,
    /// The learning rate adapts to keep the KL divergence near this (0: fixed).
    pub desired_kl: f64,
    pub gamma: f64,
    pub lambda: f64,
    pub max_grad_norm: f64,
    pub init_action_std: f64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            envs: 2048,
            steps_per_env: 48,
            iterations: 1500,
            clip: 0.2,
            value_coef: 1.0,
            clip_value: true,
            entropy_coef: 0.01,
            epochs: 5,
            minibatches: 4,
            learning_rate: 1e-3,
            desired_kl: 0.01,
            gamma: 0.99,
            lambda: 0.95,
            max_grad_norm: 1.0,
            init_action_std: 1.0,
        }
    }
}

impl stack_config::Validate for PpoConfig {
    fn validate(&self, p: &mut Vec<stack_config::Invalid>) {
        use stack_config::Invalid;
        for (k, v) in [
            ("envs", self.envs),
            ("steps_per_env", self.steps_per_env),
            ("iterations", self.iterations),
            ("epochs", self.epochs),
            ("minibatches", self.minibatches),
        ] {
            if v == 0 {
                p.push(Invalid::new(k, "must be at least 1"));
            }
        }
        for (k, v) in [
            ("clip", self.clip),
            ("learning_rate", self.learning_rate),
            ("max_grad_norm", self.max_grad_norm),
            ("init_action_std", self.init_action_std),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                p.push(Invalid::new(k, "must be positive"));
            }
        }
        for (k, v) in [("gamma", self.gamma), ("lambda", self.lambda)] {
            if !(0.0..=1.0).contains(&v) {
                p.push(Invalid::new(k, "must be in [0, 1]"));
            }
        }
        for (k, v) in [
            ("value_coef", self.value_coef),
            ("entropy_coef", self.entropy_coef),
            ("desired_kl", self.desired_kl),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                p.push(Invalid::new(k, "must not be negative"));
            }
        }
    }
}

/// Generalised advantage estimation over one environment's `T` steps: `dones[t]` ends the
/// episode after step t (no bootstrapping across it); `last_value` is the critic's value of
/// the state after the last step. Returns (advantages, returns = advantages + values).
pub fn gae(
    rewards: &[f64],
    values: &[f64],
    dones: &[bool],
    last_value: f64,
    gamma: f64,
    lambda: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = rewards.len();
    let mut adv = vec![0.0; n];
    let mut next_adv = 0.0;
    for t in (0..n).rev() {
        let next_value = if t + 1 < n { values[t + 1] } else { last_value };
        let live = if dones[t] { 0.0 } else { 1.0 };
        let delta = rewards[t] + gamma * next_value * live - values[t];
        next_adv = delta + gamma * lambda * live * next_adv;
        adv[t] = next_adv;
    }
    let ret = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, ret)
}

/// The KL-adaptive rule: divide by 1.5 when the KL is over twice the target, multiply by 1.5
/// when under half, within [1e-5, 1e-2].
pub fn adapt_learning_rate(lr: f64, kl: f64, desired_kl: f64) -> f64 {
    if desired_kl <= 0.0 || !kl.is_finite() {
        return lr;
    }
    if kl > 2.0 * desired_kl {
        (lr / 1.5).max(1e-5)
    } else if kl < desired_kl / 2.0 && kl > 0.0 {
        (lr * 1.5).min(1e-2)
    } else {
        lr
    }
}

/// An MLP over a VarMap, ELU between layers; tensors `prefix.{2k}.weight` / `.bias`.
pub struct MlpNet {
    layers: Vec<(Tensor, Tensor)>,
}

/// Adds an MLP's tensors to `varmap`, initialised as PyTorch initialises Linear (uniform in
/// +-1/sqrt(fan_in)) from `rng`.
pub fn init_mlp(
    varmap: &VarMap,
    prefix: &str,
    dims: &[usize],
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> candle_core::Result<()> {
    let mut data = varmap.data().lock().expect("varmap lock");
    for (k, w) in dims.windows(2).enumerate() {
        let (n_in, n_out) = (w[0], w[1]);
        let bound = 1.0 / (n_in as f32).sqrt();
        let mut draw =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-bound..bound)).collect() };
        let weight = Tensor::from_vec(draw(n_in * n_out), (n_out, n_in), device)?;
        let bias = Tensor::from_vec(draw(n_out), n_out, device)?;
        data.insert(
            format!("{prefix}.{}.weight", 2 * k),
            Var::from_tensor(&weight)?,
        );
        data.insert(format!("{prefix}.{}.bias", 2 * k), Var::from_tensor(&bias)?);
    }
    Ok(())
}

impl MlpNet {
    pub fn new(varmap: &VarMap, prefix: &str, layers: usize) -> candle_core::Result<Self> {
        let data = varmap.data().lock().expect("varmap lock");
        let get = |n: String| -> candle_core::Result<Tensor> {
            data.get(&n)
                .map(|v| v.as_tensor().clone())
                .ok_or_else(|| candle_core::Error::Msg(format!("no tensor {n}")))
        };
        let layers = (0..layers)
            .map(|k| {
                Ok((
                    get(format!("{prefix}.{}.weight", 2 * k))?,
                    get(format!("{prefix}.{}.bias", 2 * k))?,
                ))
            })
            .collect::<candle_core::Result<Vec<_>>>()?;
        Ok(Self { layers })
    }

    /// `x`: [batch, in] -> [batch, out].
    pub fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mut h = x.clone();
        for (i, (w, b)) in self.layers.iter().enumerate() {
            h = h.matmul(&w.t()?)?.broadcast_add(b)?;
            if i + 1 < self.layers.len() {
                h = h.elu(1.0)?;
            }
        }
        Ok(h)
    }
}

/// The paper's critic: 48-512-256-128-1.
pub const CRITIC_DIMS: [usize; 5] = [48, 512, 256, 128, 1];

/// The three networks and the action noise, in one VarMap (one optimiser, one checkpoint).
pub struct ActorCritic {
    pub varmap: VarMap,
    pub actor: MlpNet,
    pub critic: MlpNet,
    pub velocity_estimator: MlpNet,
    pub log_std: Tensor,
}

impl ActorCritic {
    /// Fresh networks from `seed`; the action std starts at `init_action_std`.
    pub fn new(seed: u64, init_action_std: f64, device: &Device) -> candle_core::Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let varmap = VarMap::new();
        init_mlp(
            &varmap,
            "actor",
            &LearnedPolicy::ACTOR_DIMS,
            &mut rng,
            device,
        )?;
        init_mlp(&varmap, "critic", &CRITIC_DIMS, &mut rng, device)?;
        init_mlp(
            &varmap,
            "velocity_estimator",
            &LearnedPolicy::VELOCITY_ESTIMATOR_DIMS,
            &mut rng,
            device,
        )?;
        {
            let ls = Tensor::full(init_action_std.ln() as f32, 12, device)?;
            varmap
                .data()
                .lock()
                .expect("varmap lock")
                .insert("log_std".into(), Var::from_tensor(&ls)?);
        }
        Self::from_varmap(varmap)
    }

    pub fn from_varmap(varmap: VarMap) -> candle_core::Result<Self> {
        let log_std = varmap
            .data()
            .lock()
            .expect("varmap lock")
            .get("log_std")
            .map(|v| v.as_tensor().clone())
            .ok_or_else(|| candle_core::Error::Msg("no tensor log_std".into()))?;
        Ok(Self {
            actor: MlpNet::new(&varmap, "actor", LearnedPolicy::ACTOR_DIMS.len() - 1)?,
            critic: MlpNet::new(&varmap, "critic", CRITIC_DIMS.len() - 1)?,
            velocity_estimator: MlpNet::new(
                &varmap,
                "velocity_estimator",
                LearnedPolicy::VELOCITY_ESTIMATOR_DIMS.len() - 1,
            )?,
            log_std,
            varmap,
        })
    }
}

/// Log-density of `actions` under independent Gaussians (`mean` [batch, 12], `log_std` [12]),
/// summed over the action: [batch].
pub fn gaussian_log_prob(
    actions: &Tensor,
    mean: &Tensor,
    log_std: &Tensor,
) -> candle_core::Result<Tensor> {
    let var = log_std.affine(2.0, 0.0)?.exp()?;
    let z = actions
        .sub(mean)?
        .sqr()?
        .broadcast_div(&var.affine(2.0, 0.0)?)?;
    let per = z
        .broadcast_add(log_std)?
        .affine(-1.0, -0.5 * (2.0 * std::f64::consts::PI).ln())?;
    per.sum(1)
}

/// Entropy of the action distribution (independent Gaussians), summed over the action.
pub fn gaussian_entropy(log_std: &Tensor) -> candle_core::Result<Tensor> {
    log_std
        .affine(1.0, 0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln())?
        .sum_all()
}

/// PPO's clipped surrogate (to minimise): mean of max(-A r, -A clip(r, 1 - c, 1 + c)).
pub fn surrogate_loss(
    ratio: &Tensor,
    advantages: &Tensor,
    clip: f64,
) -> candle_core::Result<Tensor> {
    let unclipped = ratio.mul(advantages)?.neg()?;
    let clipped = ratio
        .clamp(1.0 - clip, 1.0 + clip)?
        .mul(advantages)?
        .neg()?;
    unclipped.maximum(&clipped)?.mean_all()
}

/// The value loss, clipped around the old values as the paper's PPO does (or plain MSE).
pub fn value_loss(
    values: &Tensor,
    old_values: &Tensor,
    returns: &Tensor,
    clip: f64,
    clip_value: bool,
) -> candle_core::Result<Tensor> {
    let plain = values.sub(returns)?.sqr()?;
    if !clip_value {
        return plain.mean_all();
    }
    let clipped_v = old_values.add(&values.sub(old_values)?.clamp(-clip, clip)?)?;
    let clipped = clipped_v.sub(returns)?.sqr()?;
    plain.maximum(&clipped)?.mean_all()
}

/// The run-time controller's file: `actor.*` and `velocity_estimator.*` (and the rest, which it
/// ignores), saved as safetensors.
pub fn save(ac: &ActorCritic, path: &std::path::Path) -> candle_core::Result<()> {
    ac.varmap.save(path)
}

/// Scalar of a one-element tensor, as f64.
pub fn scalar(t: &Tensor) -> candle_core::Result<f64> {
    t.to_dtype(DType::F64)?.to_scalar::<f64>()
}
