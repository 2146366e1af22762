//! Weights from safetensors, as PyTorch and candle write them.

/// Why weights could not be used (the policy's and the estimators', all through
/// [`read_f32`]).
#[derive(Debug, thiserror::Error)]
pub enum WeightsError {
    #[error("not a safetensors file: {0}")]
    Format(String),
    #[error("tensor `{0}` is missing")]
    Missing(String),
    #[error("tensor `{name}` has shape {found:?}, expected {expected:?}")]
    Shape {
        name: String,
        found: Vec<usize>,
        expected: Vec<usize>,
    },
    #[error("tensor `{0}` is not float32")]
    Dtype(String),
    #[error("tensor `{0}` holds a non-finite value")]
    NonFinite(String),
}

/// A float32 tensor of exactly `shape` from a safetensors file, row-major.
pub fn read_f32(
    st: &safetensors::SafeTensors<'_>,
    name: &str,
    shape: &[usize],
) -> Result<Vec<f32>, WeightsError> {
    let t = st
        .tensor(name)
        .map_err(|_| WeightsError::Missing(name.to_string()))?;
    if t.dtype() != safetensors::Dtype::F32 {
        return Err(WeightsError::Dtype(name.to_string()));
    }
    if t.shape() != shape {
        return Err(WeightsError::Shape {
            name: name.to_string(),
            found: t.shape().to_vec(),
            expected: shape.to_vec(),
        });
    }
    Ok(t.data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}
