//! The paper's force-estimator CNN in candle, trained with MSE and Adam on the rebalanced
//! windows; the tensor names are the ones [`force_estimator::cnn`] loads.

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{Conv1d, Conv1dConfig, Linear, Module, Optimizer, VarMap};
use neural_net::cnn::{tensor_shapes, CHANNELS, CONVS, HISTORY, OUTPUTS};
use neural_net::observation::STATE_LEN;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::force_data::Episode;

/// The network over a VarMap.
pub struct ForceNet {
    pub device: Device,
    mean: Tensor,
    std: Tensor,
    embed: Linear,
    convs: Vec<Conv1d>,
    head: Linear,
}

/// A VarMap holding the network's tensors, initialised as PyTorch initialises Linear and
/// Conv1d (uniform in +-1/sqrt(fan_in)), from `seed`, so a training is reproducible. The
/// input standardisation (`norm.*`) starts as the identity: see [`set_normalisation`].
pub fn init_varmap(seed: u64, device: &Device) -> candle_core::Result<VarMap> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let varmap = VarMap::new();
    {
        let mut data = varmap.data().lock().expect("varmap lock");
        for (name, shape) in tensor_shapes() {
            if name.starts_with("norm.") {
                let fill = if name == "norm.std" { 1.0f32 } else { 0.0 };
                let t = Tensor::full(fill, shape.as_slice(), device)?;
                data.insert(name, Var::from_tensor(&t)?);
                continue;
            }
            // A weight and its bias share the layer's fan-in.
            let fan_in = match name.split('.').next().unwrap_or("") {
                "embed" => STATE_LEN,
                "head" => CHANNELS,
                conv => {
                    let k = conv
                        .trim_start_matches("conv")
                        .parse::<usize>()
                        .ok()
                        .and_then(|i| CONVS.get(i.wrapping_sub(1)))
                        .map(|c| c.0)
                        .unwrap_or(1);
                    CHANNELS * k
                }
            };
            let bound = 1.0 / (fan_in as f32).sqrt();
            let n: usize = shape.iter().product();
            let values: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..bound)).collect();
            let t = Tensor::from_vec(values, shape.as_slice(), device)?;
            data.insert(name, Var::from_tensor(&t)?);
        }
    }
    Ok(varmap)
}

impl ForceNet {
    pub fn new(varmap: &VarMap) -> candle_core::Result<Self> {
        let data = varmap.data().lock().expect("varmap lock");
        let get = |n: &str| -> candle_core::Result<Tensor> {
            data.get(n)
                .map(|v| v.as_tensor().clone())
                .ok_or_else(|| candle_core::Error::Msg(format!("no tensor {n}")))
        };
        let convs = CONVS
            .iter()
            .enumerate()
            .map(|(i, &(_, stride))| {
                Ok(Conv1d::new(
                    get(&format!("conv{}.weight", i + 1))?,
                    Some(get(&format!("conv{}.bias", i + 1))?),
                    Conv1dConfig {
                        stride,
                        ..Default::default()
                    },
                ))
            })
            .collect::<candle_core::Result<Vec<_>>>()?;
        Ok(Self {
            device: get("norm.mean")?.device().clone(),
            mean: get("norm.mean")?,
            std: get("norm.std")?,
            embed: Linear::new(get("embed.weight")?, Some(get("embed.bias")?)),
            convs,
            head: Linear::new(get("head.weight")?, Some(get("head.bias")?)),
        })
    }

    /// `x`: [batch, 25, 42] -> [batch, 3].
    pub fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let x = x.broadcast_sub(&self.mean)?.broadcast_div(&self.std)?;
        let mut h = self
            .embed
            .forward(&x)?
            .elu(1.0)?
            .transpose(1, 2)?
            .contiguous()?;
        for c in &self.convs {
            h = c.forward(&h)?.elu(1.0)?;
        }
        self.head.forward(&h.squeeze(2)?)
    }
}

/// Windows gathered into a batch: ([n, 25, 42], [n, 3]).
pub fn batch(
    episodes: &[Episode],
    index: &[(usize, usize)],
    device: &Device,
) -> candle_core::Result<(Tensor, Tensor)> {
    let mut x = Vec::with_capacity(index.len() * HISTORY * STATE_LEN);
    let mut y = Vec::with_capacity(index.len() * OUTPUTS);
    for &(e, t) in index {
        let ep = &episodes[e];
        for s in &ep.states[t + 1 - HISTORY..=t] {
            x.extend_from_slice(s);
        }
        y.extend_from_slice(&ep.labels[t]);
    }
    Ok((
        Tensor::from_vec(x, (index.len(), HISTORY, STATE_LEN), device)?,
        Tensor::from_vec(y, (index.len(), OUTPUTS), device)?,
    ))
}

/// Mean squared error over `index`, in batches (no gradients), and that of answering zero.
pub fn evaluate(
    net: &ForceNet,
    episodes: &[Episode],
    index: &[(usize, usize)],
    device: &Device,
) -> candle_core::Result<(f64, f64)> {
    let (mut sum, mut zero, mut n) = (0.0f64, 0.0f64, 0usize);
    for chunk in index.chunks(1024) {
        let (x, y) = batch(episodes, chunk, device)?;
        let err = (net.forward(&x)? - &y)?
            .sqr()?
            .sum_all()?
            .to_scalar::<f32>()?;
        sum += f64::from(err);
        zero += f64::from(y.sqr()?.sum_all()?.to_scalar::<f32>()?);
        n += chunk.len() * OUTPUTS;
    }
    Ok((sum / n.max(1) as f64, zero / n.max(1) as f64))
}

/// Training settings (the paper's: batch 64, Adam 1e-3; it trains 5 epochs).
#[derive(Debug, Clone, Copy)]
pub struct TrainConfig {
    pub epochs: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// Gradients are scaled down to this global norm: without it a rare batch of extreme
    /// states threw the network back by several epochs.
    pub max_grad_norm: f64,
    pub seed: u64,
}

/// Scales the gradients of `vars` so that their global norm is at most `max_norm`.
pub fn clip_grad_norm(
    grads: &mut candle_core::backprop::GradStore,
    vars: &[Var],
    max_norm: f64,
) -> candle_core::Result<()> {
    let mut sq = 0.0f64;
    for v in vars {
        if let Some(g) = grads.get(v.as_tensor()) {
            sq += f64::from(g.sqr()?.sum_all()?.to_scalar::<f32>()?);
        }
    }
    let norm = sq.sqrt();
    if norm > max_norm && norm.is_finite() {
        let k = max_norm / norm;
        for v in vars {
            if let Some(g) = grads.remove(v.as_tensor()) {
                grads.insert(v.as_tensor(), (g * k)?);
            }
        }
    }
    Ok(())
}

/// The trainable tensors: all but the input standardisation.
pub fn trainable(varmap: &VarMap) -> Vec<Var> {
    let data = varmap.data().lock().expect("varmap lock");
    let mut named: Vec<(&String, &Var)> = data
        .iter()
        .filter(|(name, _)| !name.starts_with("norm."))
        .collect();
    named.sort_by(|a, b| a.0.cmp(b.0));
    named.into_iter().map(|(_, v)| v.clone()).collect()
}

/// A copy of every tensor's values, to come back to the best epoch.
pub fn snapshot(varmap: &VarMap) -> candle_core::Result<Vec<(String, Tensor)>> {
    let data = varmap.data().lock().expect("varmap lock");
    data.iter()
        .map(|(n, v)| Ok((n.clone(), v.as_tensor().copy()?)))
        .collect()
}

pub fn restore(varmap: &VarMap, snap: &[(String, Tensor)]) -> candle_core::Result<()> {
    let data = varmap.data().lock().expect("varmap lock");
    for (n, t) in snap {
        if let Some(v) = data.get(n) {
            v.set(t)?;
        }
    }
    Ok(())
}

/// One epoch over `train` in a shuffled order; the mean training loss.
pub fn train_epoch(
    net: &ForceNet,
    opt: &mut Optimiser,
    episodes: &[Episode],
    train: &mut [(usize, usize)],
    cfg: &TrainConfig,
    rng: &mut ChaCha8Rng,
    mut on_batch: impl FnMut(usize),
) -> candle_core::Result<f64> {
    crate::policy_train::shuffle(train, rng);
    let (mut sum, mut batches) = (0.0f64, 0usize);
    for chunk in train.chunks(cfg.batch_size) {
        let (x, y) = batch(episodes, chunk, &net.device)?;
        let loss = candle_nn::loss::mse(&net.forward(&x)?, &y)?;
        let mut grads = loss.backward()?;
        clip_grad_norm(&mut grads, &opt.params, cfg.max_grad_norm)?;
        opt.adam.step(&grads)?;
        sum += f64::from(loss.to_scalar::<f32>()?);
        batches += 1;
        on_batch(chunk.len());
    }
    Ok(sum / batches.max(1) as f64)
}

/// Sets the input standardisation to the per-value mean and standard deviation of the
/// states in `index`'s windows (a floor of 1e-3 on the deviation: some values never move).
pub fn set_normalisation(
    varmap: &VarMap,
    episodes: &[Episode],
    index: &[(usize, usize)],
) -> candle_core::Result<()> {
    let mut sum = [0.0f64; STATE_LEN];
    let mut sq = [0.0f64; STATE_LEN];
    for &(e, t) in index {
        // The newest state of each window stands for the window.
        for (j, v) in episodes[e].states[t].iter().enumerate() {
            sum[j] += f64::from(*v);
            sq[j] += f64::from(*v) * f64::from(*v);
        }
    }
    let n = index.len().max(1) as f64;
    let mean: Vec<f32> = sum.iter().map(|s| (s / n) as f32).collect();
    let std: Vec<f32> = (0..STATE_LEN)
        .map(|j| ((sq[j] / n - (sum[j] / n).powi(2)).max(0.0).sqrt() as f32).max(1e-3))
        .collect();
    let data = varmap.data().lock().expect("varmap lock");
    let dev = data["norm.mean"].device().clone();
    data["norm.mean"].set(&Tensor::from_vec(mean, STATE_LEN, &dev)?)?;
    data["norm.std"].set(&Tensor::from_vec(std, STATE_LEN, &dev)?)?;
    Ok(())
}

/// Adam and the tensors it trains.
pub struct Optimiser {
    pub adam: candle_nn::AdamW,
    pub params: Vec<Var>,
}

/// Adam (AdamW without weight decay) over the trainable tensors: all but `norm.*`.
pub fn adam(varmap: &VarMap, lr: f64) -> candle_core::Result<Optimiser> {
    let params = trainable(varmap);
    let adam = candle_nn::AdamW::new(
        params.clone(),
        candle_nn::ParamsAdamW {
            lr,
            weight_decay: 0.0,
            ..Default::default()
        },
    )?;
    Ok(Optimiser { adam, params })
}

pub const DTYPE: DType = DType::F32;
