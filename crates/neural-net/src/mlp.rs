//! The dense networks: the policy's actor and velocity estimator.

use nalgebra::{DMatrix, DVector};

use crate::weights::{read_f32, WeightsError};

/// A multilayer perceptron with ELU between layers (none after the last).
#[derive(Debug, Clone)]
pub struct Mlp {
    pub layers: Vec<(DMatrix<f32>, DVector<f32>)>,
}

/// The ELU (alpha 1) every network here uses between layers.
pub fn elu(x: f32) -> f32 {
    if x > 0.0 {
        x
    } else {
        x.exp_m1()
    }
}

impl Mlp {
    /// A network of the given sizes with deterministic pseudo-random weights (for timing only).
    pub fn pseudo_random(dims: &[usize], seed: u64) -> Self {
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.2
        };
        let layers = dims
            .windows(2)
            .map(|w| {
                (
                    DMatrix::from_fn(w[1], w[0], |_, _| next()),
                    DVector::from_fn(w[1], |_, _| next()),
                )
            })
            .collect();
        Self { layers }
    }

    /// Loads `prefix.{2k}.weight` / `.bias` for consecutive sizes `dims` (PyTorch's
    /// Sequential numbering: Linear, ELU, Linear, ...).
    pub fn from_safetensors(
        bytes: &[u8],
        prefix: &str,
        dims: &[usize],
    ) -> Result<Self, WeightsError> {
        let st = safetensors::SafeTensors::deserialize(bytes)
            .map_err(|e| WeightsError::Format(e.to_string()))?;
        let mut layers = Vec::new();
        for (k, w) in dims.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            let load = |name: String, shape: Vec<usize>| read_f32(&st, &name, &shape);
            let weight = load(format!("{prefix}.{}.weight", 2 * k), vec![n_out, n_in])?;
            let bias = load(format!("{prefix}.{}.bias", 2 * k), vec![n_out])?;
            layers.push((
                DMatrix::from_row_slice(n_out, n_in, &weight),
                DVector::from_vec(bias),
            ));
        }
        Ok(Self { layers })
    }

    pub fn forward(&self, input: &[f32]) -> Vec<f32> {
        let mut x = DVector::from_column_slice(input);
        for (i, (w, b)) in self.layers.iter().enumerate() {
            x = w * x + b;
            if i + 1 < self.layers.len() {
                x.apply(|v| *v = elu(*v));
            }
        }
        x.iter().copied().collect()
    }
}
