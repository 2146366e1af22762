//! The paper's force estimator (DeFazio et al., CoRL 2023, and the authors'
//! public training code): 25 steps of the 42-value state, each step
//! Linear(42 -> 32) + ELU, then Conv1d(32, 32, k7, s3), Conv1d(32, 32, k5, s1),
//! Conv1d(32, 32, k3, s1), ELU after each (length 25 -> 7 -> 3 -> 1), then Linear(32 -> 3).
//!
//! The inputs are standardised first with the training data's per-value mean and standard
//! deviation (`norm.mean`, `norm.std`, stored with the weights): the state mixes radians,
//! scaled velocities and accelerations, and unscaled they made the training diverge.
//!
//! The forward pass is written out here (no ML runtime in the process); the training tool
//! builds the same network in candle with the same tensor names, and a test checks this
//! forward pass against candle's on the same weights.

use crate::observation::STATE_LEN;
use crate::weights::read_f32;
use crate::{elu, WeightsError};

/// Steps of history the estimator sees.
pub const HISTORY: usize = 25;
/// Channels of every hidden layer.
pub const CHANNELS: usize = 32;
/// The convolutions: (kernel, stride).
pub const CONVS: [(usize, usize); 3] = [(7, 3), (5, 1), (3, 1)];
/// What the estimator outputs: the tug push velocity (x, y, z), body (yaw) frame, m/s.
pub const OUTPUTS: usize = 3;

/// Tensor names and shapes, as candle's `linear`/`conv1d` (and PyTorch) name them.
pub fn tensor_shapes() -> Vec<(String, Vec<usize>)> {
    let mut v = vec![
        ("norm.mean".to_string(), vec![STATE_LEN]),
        ("norm.std".to_string(), vec![STATE_LEN]),
        ("embed.weight".to_string(), vec![CHANNELS, STATE_LEN]),
        ("embed.bias".to_string(), vec![CHANNELS]),
    ];
    for (i, (k, _)) in CONVS.iter().enumerate() {
        v.push((
            format!("conv{}.weight", i + 1),
            vec![CHANNELS, CHANNELS, *k],
        ));
        v.push((format!("conv{}.bias", i + 1), vec![CHANNELS]));
    }
    v.push(("head.weight".to_string(), vec![OUTPUTS, CHANNELS]));
    v.push(("head.bias".to_string(), vec![OUTPUTS]));
    v
}

#[derive(Debug, Clone)]
struct Conv {
    kernel: usize,
    stride: usize,
    /// [out][in][k], flattened.
    weight: Vec<f32>,
    bias: Vec<f32>,
}

/// The trained network.
#[derive(Debug, Clone)]
pub struct ForceCnn {
    mean: Vec<f32>,
    std: Vec<f32>,
    embed_w: Vec<f32>,
    embed_b: Vec<f32>,
    convs: Vec<Conv>,
    head_w: Vec<f32>,
    head_b: Vec<f32>,
}

impl ForceCnn {
    pub fn from_safetensors(bytes: &[u8]) -> Result<Self, WeightsError> {
        let st = safetensors::SafeTensors::deserialize(bytes)
            .map_err(|e| WeightsError::Format(e.to_string()))?;
        let mut tensors = std::collections::HashMap::new();
        for (name, shape) in tensor_shapes() {
            let v = read_f32(&st, &name, &shape)?;
            if v.iter().any(|x| !x.is_finite()) {
                return Err(WeightsError::NonFinite(name));
            }
            tensors.insert(name, v);
        }
        let mut take = |n: &str| tensors.remove(n).expect("checked above");
        let std = take("norm.std");
        if std.iter().any(|v| *v <= 0.0) {
            return Err(WeightsError::NonFinite("norm.std (a value <= 0)".into()));
        }
        Ok(Self {
            mean: take("norm.mean"),
            std,
            embed_w: take("embed.weight"),
            embed_b: take("embed.bias"),
            convs: CONVS
                .iter()
                .enumerate()
                .map(|(i, &(kernel, stride))| Conv {
                    kernel,
                    stride,
                    weight: take(&format!("conv{}.weight", i + 1)),
                    bias: take(&format!("conv{}.bias", i + 1)),
                })
                .collect(),
            head_w: take("head.weight"),
            head_b: take("head.bias"),
        })
    }

    /// The estimate from 25 states, oldest first.
    pub fn forward(&self, history: &[[f32; STATE_LEN]; HISTORY]) -> [f32; OUTPUTS] {
        // x[c][t]: channels by time.
        let mut x = vec![vec![0.0f32; HISTORY]; CHANNELS];
        for (t, raw) in history.iter().enumerate() {
            let s: [f32; STATE_LEN] =
                core::array::from_fn(|j| (raw[j] - self.mean[j]) / self.std[j]);
            for (c, row) in x.iter_mut().enumerate() {
                let w = &self.embed_w[c * STATE_LEN..(c + 1) * STATE_LEN];
                let z: f32 = w.iter().zip(&s).map(|(a, b)| a * b).sum::<f32>() + self.embed_b[c];
                row[t] = elu(z);
            }
        }
        for conv in &self.convs {
            let len_in = x[0].len();
            let len_out = (len_in - conv.kernel) / conv.stride + 1;
            let mut y = vec![vec![0.0f32; len_out]; CHANNELS];
            for (o, row) in y.iter_mut().enumerate() {
                for (t, out) in row.iter_mut().enumerate() {
                    let mut z = conv.bias[o];
                    for (c, xc) in x.iter().enumerate() {
                        let w = &conv.weight[(o * CHANNELS + c) * conv.kernel..][..conv.kernel];
                        let window = &xc[t * conv.stride..][..conv.kernel];
                        z += w.iter().zip(window).map(|(a, b)| a * b).sum::<f32>();
                    }
                    *out = elu(z);
                }
            }
            x = y;
        }
        core::array::from_fn(|k| {
            let w = &self.head_w[k * CHANNELS..(k + 1) * CHANNELS];
            let v = w.iter().zip(&x).map(|(a, xc)| a * xc[0]).sum::<f32>() + self.head_b[k];
            if v.is_finite() {
                v
            } else {
                0.0
            }
        })
    }
}
