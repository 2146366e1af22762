//! A stack killed at the wrong moment must never leave what breaks the next one. Seen in the
//! field: a stack SIGKILLed while removing its services kept `estimate/force`'s static file
//! and lost the rest; every later start failed to open the topic (`HangsInCreation`) until
//! someone deleted files by hand. These tests make that state with a process that really dies
//! holding the topic, then require `clean_domain` to find it, remove it, and leave a prefix on
//! which the topic works again and nothing remains.

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

use ipc_runtime::{ipc_config, Ipc};
use ipc_types::{topics, VelocityCommand};

mod common;
use common::{leftover_files, unique_prefix};

const HOLDER_PREFIX_ENV: &str = "STALE_TEST_HOLDER_PREFIX";

/// Run as a child of the tests below (never on its own): opens `planner/cmd_vel` and
/// `estimate/force` under the prefix it is given, publishes once, and dies by SIGKILL, as a
/// killed process would, leaving every resource it held.
#[test]
#[ignore = "a helper the other tests run as a child process"]
fn holder_that_dies_holding_its_topics() {
    let Ok(prefix) = std::env::var(HOLDER_PREFIX_ENV) else {
        return;
    };
    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("doomed", &config).unwrap();
    let mut cmd = ipc.publisher(&topics::CMD_VEL).unwrap();
    let _force = ipc.subscriber(&topics::FORCE_ESTIMATE).unwrap();
    cmd.send(VelocityCommand::default()).unwrap();
    // SAFETY: plain kill(2) of this very process.
    unsafe { libc::kill(libc::getpid(), libc::SIGKILL) };
}

/// Runs the holder under `prefix` and waits for its death.
fn die_holding_topics(prefix: &str) {
    let status = Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "holder_that_dies_holding_its_topics",
            "--nocapture",
        ])
        .env(HOLDER_PREFIX_ENV, prefix)
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(
        status.signal(),
        Some(libc::SIGKILL),
        "the holder did not die as planned"
    );
}

/// Deletes every file of `prefix` but the services' static files: the state a kill in the
/// middle of removing the services leaves (the static file goes last).
fn half_remove(prefix: &str) -> Vec<PathBuf> {
    let mut kept = Vec::new();
    for f in leftover_files(prefix) {
        let p = PathBuf::from(&f);
        if f.ends_with(".service") {
            kept.push(p);
        } else if p.is_file() {
            std::fs::remove_file(&p).unwrap();
        }
    }
    kept
}

fn round_trip(prefix: &str) {
    let config = ipc_config(Some(prefix)).unwrap();
    let ipc = Ipc::with_config("after", &config).unwrap();
    let mut sub = ipc.subscriber(&topics::CMD_VEL).unwrap();
    let mut publ = ipc.publisher(&topics::CMD_VEL).unwrap();
    publ.send(VelocityCommand {
        vx_m_s: 0.3,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(sub.latest().unwrap().map(|m| m.vx_m_s), Some(0.3));
}

#[test]
fn a_half_removed_service_is_reported_for_what_it_is_and_cleaned() {
    let prefix = unique_prefix("halfrm");
    die_holding_topics(&prefix);
    let kept = half_remove(&prefix);
    assert!(
        kept.len() >= 2,
        "the holder's services have static files: {kept:?}"
    );
    let config = ipc_config(Some(&prefix)).unwrap();

    // Before cleaning: the topic cannot be opened, and the error says why and what clears it.
    {
        let ipc = Ipc::with_config("before", &config).unwrap();
        let err = ipc
            .subscriber(&topics::CMD_VEL)
            .err()
            .expect("opened a half-removed topic");
        let text = err.to_string();
        assert!(text.contains("planner/cmd_vel"), "{text}");
        assert!(text.contains("half there"), "{text}");
        assert!(text.contains("supervisor --clean"), "{text}");
        assert!(!text.contains("layout"), "not a layout mismatch: {text}");
    }

    let cleanup = ipc_runtime::clean_domain(&config).unwrap();
    assert!(cleanup.alive_nodes.is_empty(), "{cleanup:?}");
    let mut half = cleanup.half_removed_services.clone();
    half.sort();
    assert!(
        half.iter().any(|s| s == "planner/cmd_vel") && half.iter().any(|s| s == "estimate/force"),
        "{cleanup:?}"
    );
    assert!(kept.iter().all(|f| !f.exists()), "static files stayed");

    round_trip(&prefix);
    let end = ipc_runtime::clean_domain(&config).unwrap();
    assert!(end.alive_nodes.is_empty(), "{end:?}");
    let left = leftover_files(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}");
}

#[test]
fn a_dead_node_with_everything_still_there_is_cleaned_whole() {
    let prefix = unique_prefix("deadwhole");
    die_holding_topics(&prefix);
    assert!(!leftover_files(&prefix).is_empty());
    let config = ipc_config(Some(&prefix)).unwrap();
    let cleanup = ipc_runtime::clean_domain(&config).unwrap();
    assert!(
        cleanup
            .dead_nodes_removed
            .iter()
            .any(|n| n.starts_with("doomed (pid ")),
        "{cleanup:?}"
    );
    let left = leftover_files(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}");
    round_trip(&prefix);
    ipc_runtime::clean_domain(&config).unwrap();
    assert!(leftover_files(&prefix).is_empty());
}

#[test]
fn with_a_process_alive_only_the_half_removed_service_goes() {
    let prefix = unique_prefix("halflive");
    die_holding_topics(&prefix);
    half_remove(&prefix);
    let config = ipc_config(Some(&prefix)).unwrap();
    // Alive and using another topic of the prefix: its files must survive the sweep.
    let live = Ipc::with_config("alive", &config).unwrap();
    let mut goal_pub = live.publisher(&topics::GOAL).unwrap();
    let mut goal_sub = live.subscriber(&topics::GOAL).unwrap();

    let cleanup = ipc_runtime::clean_domain(&config).unwrap();
    assert_eq!(cleanup.alive_nodes.len(), 1, "{cleanup:?}");
    assert!(
        cleanup.alive_nodes[0].starts_with("alive (pid "),
        "{cleanup:?}"
    );
    assert!(
        cleanup
            .half_removed_services
            .iter()
            .any(|s| s == "planner/cmd_vel"),
        "{cleanup:?}"
    );
    assert!(
        !cleanup
            .half_removed_services
            .iter()
            .any(|s| s == "intent/goal"),
        "a live service was taken for a stale one: {cleanup:?}"
    );
    assert!(
        cleanup.files_removed.is_empty(),
        "swept with a node alive: {cleanup:?}"
    );

    goal_pub
        .send(ipc_types::NavGoal {
            goal_id: 3,
            ..Default::default()
        })
        .unwrap();
    assert_eq!(goal_sub.latest().unwrap().map(|g| g.goal_id), Some(3));
    round_trip(&prefix);

    drop((goal_pub, goal_sub, live));
    std::thread::sleep(Duration::from_millis(10));
    ipc_runtime::clean_domain(&config).unwrap();
    let left = leftover_files(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}");
}
