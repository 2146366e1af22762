//! The manifest the training tool writes beside the weights: how they were made, so anyone
//! can make them again and see what they are worth.

use std::path::Path;

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The command line that produced the weights.
    pub command: String,
    pub seed: u64,
    /// Simulated seconds of walking the data came from.
    pub sim_seconds: f64,
    pub train_samples: usize,
    pub validation_samples: usize,
    /// Share of zero labels after rebalancing (the paper: at most 0.2).
    pub zero_label_fraction: f64,
    pub epochs: usize,
    /// The epoch whose weights were kept (lowest validation loss; 0: none beat the start).
    pub best_epoch: usize,
    pub batch_size: usize,
    pub learning_rate: f64,
    /// Mean squared error per output (label units squared), at the kept epoch.
    pub train_loss: f64,
    pub validation_loss: f64,
    /// The validation loss of always answering zero: what the network is compared with.
    pub validation_loss_zero: f64,
    pub wall_s: f64,
    /// The tensors' file, relative to the manifest.
    pub weights: String,
    /// The simulated robot the data was walked on (`sim::Condition`'s name), each episode its
    /// own draw from its training seed; absent in manifests from before conditions: `ideal`.
    #[serde(default = "ideal")]
    pub condition: String,
    /// The range the episodes' seeds were drawn from (the training tool's
    /// `sim::seeds::TRAINING`, disjoint from the evaluations'), as [start, end); absent in
    /// older manifests (whose episodes drew from the same range).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed_range: Option<[u64; 2]>,
    /// The share of the episodes walked on the ideal robot instead of `condition`'s; absent
    /// in older manifests: 0.
    #[serde(default)]
    pub ideal_fraction: f64,
    /// How long each command was held, s (min, max); absent in older manifests: 10.
    #[serde(default = "ten_seconds")]
    pub command_hold_s: [f64; 2],
}

fn ideal() -> String {
    "ideal".into()
}

fn ten_seconds() -> [f64; 2] {
    [10.0, 10.0]
}

#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Json {
        path: String,
        source: serde_json::Error,
    },
}

impl Manifest {
    pub fn load(path: &Path) -> Result<Self, ManifestError> {
        let text = std::fs::read_to_string(path).map_err(|source| ManifestError::Io {
            path: path.display().to_string(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|source| ManifestError::Json {
            path: path.display().to_string(),
            source,
        })
    }

    pub fn save(&self, path: &Path) -> Result<(), ManifestError> {
        let text = serde_json::to_string_pretty(self).expect("a manifest serialises");
        std::fs::write(path, text + "\n").map_err(|source| ManifestError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}
