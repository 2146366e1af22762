//! `train ship`'s manifest: the commands of a resume chain, through a run's own checkpoints
//! and through a shipped checkpoint, and a chain it cannot follow named as such.

use std::path::Path;

use serde_json::json;
use train::ship::{chain_runs, checkpoint_manifest_path, checkpoint_run_path, manifest, ShipError};

fn run_manifest(dir: &Path, command: &str, wall_s: f64, resumed_from: Option<&Path>) {
    std::fs::create_dir_all(dir.join("checkpoints")).unwrap();
    let m = json!({
        "command": command,
        "seed": 7,
        "force_input": "estimate",
        "env_steps": 1000,
        "wall_s": wall_s,
        "resumed_from": resumed_from.map(|p| p.display().to_string()),
        "final_metrics": {"iteration": 9},
        "stages": [{"stage": command}],
        "env_config": {},
        "ppo_config": {},
    });
    std::fs::write(dir.join("manifest.json"), m.to_string()).unwrap();
}

#[test]
fn a_chain_of_runs_ships_every_command_in_order() {
    let root = std::env::temp_dir().join(format!("se-ship-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (a, b, c) = (root.join("a"), root.join("b"), root.join("c"));
    run_manifest(&a, "train policy A", 10.0, None);
    let a_ck = a.join("checkpoints/iter_000010.safetensors");
    run_manifest(&b, "train policy B", 20.0, Some(&a_ck));
    let m = manifest(&b, "policy", "test", "here").unwrap();
    assert_eq!(m.commands, ["train policy A", "train policy B"]);
    assert_eq!(m.wall_s, [10.0, 20.0]);
    assert_eq!(m.stages.len(), 2);
    // The runs whose CSVs --keep-checkpoint keeps: both, oldest first.
    assert_eq!(chain_runs(&b).unwrap(), [a.clone(), b.clone()]);
    assert_eq!(
        m.force_estimator.as_deref(),
        Some("policy_force_estimator.safetensors")
    );

    // A shipped checkpoint elsewhere, its manifest beside it (what --keep-checkpoint writes).
    let shipped = root.join("models/policy-checkpoints/b-iter_000010.safetensors");
    std::fs::create_dir_all(shipped.parent().unwrap()).unwrap();
    std::fs::write(
        checkpoint_manifest_path(&shipped),
        serde_json::to_string(&m).unwrap(),
    )
    .unwrap();
    run_manifest(&c, "train policy C", 30.0, Some(&shipped));
    let m = manifest(&c, "policy", "test", "here").unwrap();
    assert_eq!(
        m.commands,
        ["train policy A", "train policy B", "train policy C"]
    );
    // A and B's CSVs went with the shipped checkpoint: only C's are new.
    assert_eq!(chain_runs(&c).unwrap(), [c.clone()]);

    // A checkpoint with neither: the error says whose history is missing.
    let lost = root.join("elsewhere/x.safetensors");
    let d = root.join("d");
    run_manifest(&d, "train policy D", 1.0, Some(&lost));
    match manifest(&d, "policy", "test", "here") {
        Err(e @ ShipError::BrokenChain { .. }) => {
            assert!(e.to_string().contains("x.safetensors"), "{e}")
        }
        other => panic!("expected a broken chain, got {other:?}"),
    }
    // A manifest without a command names the field.
    std::fs::write(d.join("manifest.json"), "{\"seed\": 1}").unwrap();
    let e = manifest(&d, "policy", "test", "here")
        .unwrap_err()
        .to_string();
    assert!(e.contains("manifest.json") && e.contains("command"), "{e}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_run_stopped_before_its_end_is_followed_through_its_checkpoint_record() {
    let root = std::env::temp_dir().join(format!("se-ship-stopped-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (a, b, c) = (root.join("a"), root.join("b"), root.join("c"));
    run_manifest(&a, "train policy A", 10.0, None);
    let a_ck = a.join("checkpoints/iter_000010.safetensors");
    // B was stopped at iteration 30 of 50: no manifest.json, only its checkpoint record.
    std::fs::create_dir_all(b.join("checkpoints")).unwrap();
    let b_ck = b.join("checkpoints/iter_000030.safetensors");
    let record = json!({
        "command": "train policy B --iterations 50",
        "iteration": 30,
        "wall_s": 15.0,
        "resumed_from": a_ck.display().to_string(),
        "stages": [],
    });
    std::fs::write(checkpoint_run_path(&b_ck), record.to_string()).unwrap();
    assert!(checkpoint_run_path(&b_ck).ends_with("checkpoints/iter_000030.run.json"));
    run_manifest(&c, "train policy C", 30.0, Some(&b_ck));
    let m = manifest(&c, "policy", "test", "here").unwrap();
    assert_eq!(
        m.commands,
        [
            "train policy A",
            "train policy B --iterations 50",
            "train policy C"
        ]
    );
    assert_eq!(m.wall_s, [10.0, 15.0, 30.0]);
    // B's record lies in B/checkpoints/: the run is B.
    assert_eq!(chain_runs(&c).unwrap(), [a.clone(), b.clone(), c.clone()]);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_run_resumed_into_its_own_directory_ships_through_its_records_and_a_cycle_is_named() {
    let root = std::env::temp_dir().join(format!("se-ship-self-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let a = root.join("a");
    let ck = a.join("checkpoints/iter_000010.safetensors");
    // The later part's manifest replaced the first part's; the record at 10 is the first's.
    run_manifest(&a, "train policy A --resume a/10", 5.0, Some(&ck));
    std::fs::write(
        checkpoint_run_path(&ck),
        json!({"command": "train policy A", "wall_s": 10.0, "resumed_from": null, "stages": []})
            .to_string(),
    )
    .unwrap();
    let m = manifest(&a, "policy", "test", "here").unwrap();
    assert_eq!(
        m.commands,
        ["train policy A", "train policy A --resume a/10"]
    );
    assert_eq!(chain_runs(&a).unwrap(), [a.clone()]);
    // Without the record (checkpoints from before records) the chain comes back to itself.
    std::fs::remove_file(checkpoint_run_path(&ck)).unwrap();
    match manifest(&a, "policy", "test", "here") {
        Err(e @ ShipError::Cycle { .. }) => assert!(e.to_string().contains("iter_000010"), "{e}"),
        other => panic!("expected a cycle, got {other:?}"),
    }
    let _ = std::fs::remove_dir_all(&root);
}
