//! A learned policy pairs with the estimator its manifest names, and with no other.

use std::path::{Path, PathBuf};

use force_estimator::pairing::{check_pair, policy_estimator, PairingError, PolicyEstimator};

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/models")
}

#[test]
fn the_shipped_policies_name_their_estimators() {
    let m = models();
    assert_eq!(
        policy_estimator(&m.join("policy.safetensors")).unwrap(),
        PolicyEstimator::CoTrained(m.join("policy_force_estimator.safetensors"))
    );
    assert_eq!(
        policy_estimator(&m.join("policy-no-est.safetensors")).unwrap(),
        PolicyEstimator::None
    );
    check_pair(
        &m.join("policy.safetensors"),
        &m.join("policy_force_estimator.safetensors"),
    )
    .unwrap();
    // The same file by another spelling is the same file.
    check_pair(
        &m.join("policy.safetensors"),
        &m.join("../models/policy_force_estimator.safetensors"),
    )
    .unwrap();
}

/// The trap the issue names: the learned policy with the model-based walk's estimator.
#[test]
fn the_learned_policy_refuses_the_model_based_estimator_and_says_whose_it_is() {
    let m = models();
    let e = check_pair(
        &m.join("policy.safetensors"),
        &m.join("force_estimator.safetensors"),
    )
    .unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, PairingError::Mismatch { .. }), "{text}");
    assert!(
        text.contains("policy_force_estimator.safetensors"),
        "{text}"
    );
    assert!(text.contains("model-based"), "{text}");
    // A policy that reads no force pairs with any estimator (the detector's is a choice).
    check_pair(
        &m.join("policy-no-est.safetensors"),
        &m.join("force_estimator.safetensors"),
    )
    .unwrap();
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("se-pairing-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_run_directory_pairs_by_its_manifest_and_a_policy_without_one_is_refused() {
    let run = scratch("run");
    std::fs::write(run.join("policy.safetensors"), b"").unwrap();
    std::fs::write(
        run.join("manifest.json"),
        r#"{"force_input": "estimate", "force_estimator": "force_estimator.safetensors"}"#,
    )
    .unwrap();
    std::fs::write(run.join("force_estimator.safetensors"), b"").unwrap();
    check_pair(
        &run.join("policy.safetensors"),
        &run.join("force_estimator.safetensors"),
    )
    .unwrap();
    let other = scratch("other");
    std::fs::write(other.join("force_estimator.safetensors"), b"").unwrap();
    assert!(check_pair(
        &run.join("policy.safetensors"),
        &other.join("force_estimator.safetensors")
    )
    .is_err());

    let bare = scratch("bare");
    std::fs::write(bare.join("policy.safetensors"), b"").unwrap();
    let e = policy_estimator(&bare.join("policy.safetensors")).unwrap_err();
    assert!(matches!(e, PairingError::NoManifest { .. }), "{e}");

    std::fs::write(bare.join("manifest.json"), r#"{"force_estimator": 3}"#).unwrap();
    let e = policy_estimator(&bare.join("policy.safetensors")).unwrap_err();
    assert!(e.to_string().contains("manifest.json"), "{e}");
    for d in [run, other, bare] {
        let _ = std::fs::remove_dir_all(d);
    }
}
