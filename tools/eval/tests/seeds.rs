//! The evaluations judge on seeds no tuning run drew, and the tuning walks never touch those:
//! the `eval` binary refuses either crossing before it walks a step.

use std::process::Command;

fn eval(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_eval"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .output()
        .expect("runs eval");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn evaluations_refuse_tuning_seeds() {
    for args in [
        &["demo", "--runs", "1", "--seed", "5000"][..],
        &["force-tolerance", "--trials", "1", "--seed", "5"][..],
        &["tug-detection", "--trials", "1", "--seed", "5"][..],
    ] {
        let (ok, stderr) = eval(args);
        assert!(!ok, "{args:?} ran on a tuning seed");
        assert!(stderr.contains("is a training seed"), "{args:?}: {stderr}");
    }
}

#[test]
fn tuning_walks_refuse_evaluation_seeds() {
    // The default seed is the evaluations' first.
    let (ok, stderr) = eval(&["demo", "--tuning", "--runs", "1"]);
    assert!(!ok, "a tuning walk ran on an evaluation seed");
    assert!(stderr.contains("outside the training range"), "{stderr}");
    // A run that would walk into the evaluation range is refused too.
    let (ok, stderr) = eval(&["demo", "--tuning", "--runs", "10", "--seed", "999999995"]);
    assert!(!ok, "a tuning walk ran into the evaluation seeds");
    assert!(stderr.contains("outside the training range"), "{stderr}");
    let (ok, stderr) = eval(&["tug-detection", "--tuning", "--trials", "1"]);
    assert!(!ok, "tuning tug trials ran on an evaluation seed");
    assert!(stderr.contains("outside the training range"), "{stderr}");
}
