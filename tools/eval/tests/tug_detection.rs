//! `eval tug-detection` walks the robot with the controller it is given: the model-based
//! one walks through a 60 N tug and the detector names the side; a learned controller with
//! pseudo-random weights (nothing trained) does not walk, and the trial says it fell.

use std::path::Path;

use eval::force_tolerance::{learned, model, model_based};
use eval::tug_detection::{paper_trial, run_trial, Detectors};
use locomotion::policy::LearnedPolicy;
use neural_net::Mlp;

#[test]
fn the_trial_walks_with_the_controller_it_is_given() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model = model();
    let bytes = std::fs::read(root.join("config/models/force_estimator.safetensors")).unwrap();
    let cnn = force_estimator::ForceCnn::from_safetensors(&bytes).unwrap();
    let detectors = Detectors {
        estimator: intent::TugDetectorConfig::with_delta(0.25),
        tuned: intent::TugDetectorConfig::with_delta(0.25),
        accelerometer: intent::TugDetectorConfig::with_delta(2.0),
    };
    let plan = paper_trial(3, 60.0);
    let mpc = run_trial(
        &model,
        &sim::Condition::Ideal.trial(0),
        &cnn,
        &plan,
        detectors,
        &model_based,
    );
    assert!(!mpc.fell, "the model-based controller fell");
    assert!(
        mpc.estimator.detected[0],
        "60 N tug not detected: {:?}",
        mpc.peak_estimate
    );
    let untrained = LearnedPolicy::from_networks(
        Mlp::pseudo_random(&[48, 512, 256, 128, 12], 1),
        Mlp::pseudo_random(&[42, 128, 128, 3], 2),
        model.default_pose,
    );
    for force in [Some(cnn.clone()), None] {
        let reads_force = force.is_some();
        let make = learned(&untrained, force, false);
        let r = run_trial(
            &model,
            &sim::Condition::Ideal.trial(0),
            &cnn,
            &plan,
            detectors,
            make.as_ref(),
        );
        assert!(
            r.fell,
            "an untrained policy walked (reads force: {reads_force})"
        );
    }
}
