//! Which force estimator reads which gait. An estimator learns the trunk's answer to a tug
//! through one controller's gait: `train force-estimator` walks the model-based controller;
//! `train policy` co-trains one with each policy, and the policy's manifest names it. An
//! estimator read through another gait is a trap (issue 30: the shipped learned policy with
//! the model-based estimator turned 828 detections out of 10 tugs in 20 walks), so the tools
//! and the stack pair a policy with its own estimator by default and refuse a mismatch.
//!
//! A policy's manifest is `POLICY.json` beside `POLICY.safetensors` (what `train ship`
//! writes) or `manifest.json` in its directory (a `train policy` run, `train
//! checkpoint-weights`); its `force_estimator` is a file name beside it, absent or null for a
//! policy trained on zero force (`learned-no-est`).

use std::path::{Path, PathBuf};

/// The shipped estimator trained on the model-based controller's gait (`train
/// force-estimator`): the default wherever no learned policy names its own.
pub const MODEL_BASED_WEIGHTS: &str = "config/models/force_estimator.safetensors";

/// What a policy's manifest says of the estimator it reads.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PolicyEstimator {
    /// Co-trained with the policy: this file.
    CoTrained(PathBuf),
    /// The policy reads zero force (`learned-no-est`): no estimator is its own.
    None,
}

#[derive(Debug, thiserror::Error)]
pub enum PairingError {
    #[error("{policy}: no manifest beside it ({tried}), so nothing says which force estimator it was trained with; name the estimator explicitly")]
    NoManifest { policy: String, tried: String },
    #[error("{manifest}: {reason}")]
    BadManifest { manifest: String, reason: String },
    #[error("{policy} was trained with the force estimator {own}; {given} was trained on {gait} and reads another gait (the learned controller's estimate and the tug detector would both read it): use {own}, or name a policy trained with {given}")]
    Mismatch {
        policy: String,
        own: String,
        given: String,
        gait: String,
    },
}

/// The manifest of a policy file, where there is one.
pub fn policy_manifest_path(policy: &Path) -> Option<PathBuf> {
    let beside = policy.with_extension("json");
    if beside.is_file() {
        return Some(beside);
    }
    let in_dir = policy.parent()?.join("manifest.json");
    in_dir.is_file().then_some(in_dir)
}

/// The estimator `policy` was trained with, from its manifest.
pub fn policy_estimator(policy: &Path) -> Result<PolicyEstimator, PairingError> {
    let Some(path) = policy_manifest_path(policy) else {
        return Err(PairingError::NoManifest {
            policy: policy.display().to_string(),
            tried: format!(
                "{} or manifest.json beside it",
                policy.with_extension("json").display()
            ),
        });
    };
    let bad = |reason: String| PairingError::BadManifest {
        manifest: path.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(&path).map_err(|e| bad(e.to_string()))?;
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let force_input = value.get("force_input").and_then(|v| v.as_str());
    match value.get("force_estimator") {
        None | Some(serde_json::Value::Null) => Ok(PolicyEstimator::None),
        Some(serde_json::Value::String(_)) if force_input == Some("zero") => {
            Ok(PolicyEstimator::None)
        }
        Some(serde_json::Value::String(name)) => {
            let dir = path.parent().unwrap_or(Path::new("."));
            Ok(PolicyEstimator::CoTrained(dir.join(name)))
        }
        Some(other) => Err(bad(format!(
            "`force_estimator` is {other}, not a file name"
        ))),
    }
}

/// What an estimator file's own records say it was trained on, for messages.
pub fn estimator_gait(estimator: &Path) -> String {
    match crate::manifest::Manifest::load(&estimator.with_extension("json")) {
        Ok(m) => format!(
            "the model-based controller's gait (`{}`, condition {})",
            m.command, m.condition
        ),
        Err(_) => "another gait (no `train force-estimator` manifest beside it)".into(),
    }
}

/// The same file, however the two paths spell it.
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// Checks that `estimator` is `policy`'s own. A policy trained on zero force pairs with any
/// estimator (it reads none; the detector's estimator is the caller's choice).
pub fn check_pair(policy: &Path, estimator: &Path) -> Result<(), PairingError> {
    match policy_estimator(policy)? {
        PolicyEstimator::None => Ok(()),
        PolicyEstimator::CoTrained(own) if same_file(&own, estimator) => Ok(()),
        PolicyEstimator::CoTrained(own) => Err(PairingError::Mismatch {
            policy: policy.display().to_string(),
            own: own.display().to_string(),
            given: estimator.display().to_string(),
            gait: estimator_gait(estimator),
        }),
    }
}
