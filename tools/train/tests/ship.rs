//! `train ship`'s manifest: the commands of a resume chain, through a run's own checkpoints
//! and through a shipped checkpoint, and a chain it cannot follow named as such.

use std::path::Path;

use serde_json::json;
use train::ship::{
    chain_runs, checkpoint_as_run_manifest, checkpoint_manifest_path, checkpoint_run_path,
    manifest, ShipError,
};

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
    assert_eq!(m.stopped_at_checkpoint, None, "B ran to its end");
    assert!(!serde_json::to_string(&m)
        .unwrap()
        .contains("stopped_at_checkpoint"));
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

#[test]
fn a_checkpoint_of_a_stopped_run_ships_with_its_chain_and_its_own_row() {
    let root = std::env::temp_dir().join(format!("se-ship-ck-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (a, b) = (root.join("a"), root.join("b"));
    run_manifest(&a, "train policy A", 10.0, None);
    let a_ck = a.join("checkpoints/iter_000010.safetensors");
    // B resumed from A's 10, wrote its checkpoint at 20 and was stopped before its end.
    std::fs::create_dir_all(b.join("checkpoints")).unwrap();
    let b_ck = b.join("checkpoints/iter_000020.safetensors");
    std::fs::write(
        checkpoint_run_path(&b_ck),
        json!({
            "command": "train policy B --iterations 50",
            "iteration": 20,
            "wall_s": 42.0,
            "resumed_from": a_ck.display().to_string(),
            "stages": [],
        })
        .to_string(),
    )
    .unwrap();
    std::fs::write(
        b_ck.with_extension("json"),
        json!({
            "iteration": 20,
            "env_steps": 2000,
            "settings": {"seed": 3, "force_input": "zero"},
            "env_config": {"episode_s": 20.0},
        })
        .to_string(),
    )
    .unwrap();
    std::fs::write(
        b.join("progress.csv"),
        "iteration,falls,force_loss\n18,4,NaN\n19,6,NaN\n20,9,NaN\n",
    )
    .unwrap();
    let m = checkpoint_as_run_manifest(&b_ck).unwrap();
    assert_eq!(m["stopped_at_checkpoint"], 20);
    assert_eq!(
        m["final_metrics"]["falls"], 6.0,
        "the row of the checkpoint's last iteration"
    );
    assert!(m["final_metrics"]["force_loss"].is_null());
    assert!(
        m["ppo_config"].is_null(),
        "B never finished: no PPO table of its own"
    );
    let out = root.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("manifest.json"), m.to_string()).unwrap();
    let shipped = manifest(&out, "policy-no-est", "test", "here").unwrap();
    assert_eq!(
        shipped.commands,
        ["train policy A", "train policy B --iterations 50"]
    );
    assert_eq!(shipped.wall_s, [10.0, 42.0]);
    assert_eq!(
        shipped.stopped_at_checkpoint,
        Some(20),
        "the last command says --iterations 50: the weights are its 20"
    );
    assert_eq!(shipped.seed, 3);
    assert_eq!(shipped.ppo_env_steps, 2000);
    assert_eq!(
        shipped.force_estimator, None,
        "zero force input ships no estimator"
    );
    // Without its record the checkpoint's history is unknown: named.
    std::fs::remove_file(checkpoint_run_path(&b_ck)).unwrap();
    let err = checkpoint_as_run_manifest(&b_ck).unwrap_err().to_string();
    assert!(err.contains("iter_000020.run.json"), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

/// The shipped manifest names the condition and the seed range of the run it ships, and says
/// nothing where the run did not record them.
#[test]
fn the_shipped_manifest_names_the_condition_and_the_seed_range() {
    let root = std::env::temp_dir().join(format!("se-ship-cond-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let old = root.join("old");
    run_manifest(&old, "train policy OLD", 1.0, None);
    let m = manifest(&old, "policy", "test", "here").unwrap();
    assert_eq!(
        (m.condition.as_deref(), m.seed_range.as_ref()),
        (None, None)
    );
    assert!(!serde_json::to_string(&m).unwrap().contains("seed_range"));

    let new = root.join("new");
    std::fs::create_dir_all(new.join("checkpoints")).unwrap();
    let written = json!({
        "command": "train policy --condition hard", "seed": 3, "condition": "hard",
        "seed_range": [0, 1_000_000_000u64], "force_input": "estimate", "env_steps": 10,
        "wall_s": 1.0, "resumed_from": null, "final_metrics": {}, "stages": [],
        "env_config": {"condition": "hard"}, "ppo_config": {},
    });
    std::fs::write(new.join("manifest.json"), written.to_string()).unwrap();
    let m = manifest(&new, "policy", "test", "here").unwrap();
    assert_eq!(m.condition.as_deref(), Some("hard"));
    assert_eq!(m.seed_range, Some(json!([0, 1_000_000_000u64])));
    let _ = std::fs::remove_dir_all(&root);
}
