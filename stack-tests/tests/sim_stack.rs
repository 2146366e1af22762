//! The simulation runs in the stack under the supervisor in place of the robot: its topics
//! flow at their rates, `tail` shows them, and a `robot/low_cmd` from another process
//! reaches its motors.

use std::process::Command;
use std::time::Duration;

use ipc_runtime::{ipc_config, Ipc};
use ipc_types::topics;
use stack_tests::*;

#[test]
fn sim_runs_under_the_supervisor_and_obeys_low_cmd() {
    let dir = TempDir::new("simstack");
    let prefix = unique_prefix("simstack");
    let cfg = dir.write(
        "stack.toml",
        r#"
[[service]]
name = "sim"
binary = "sim"
args = ["--config", "config/sim/sim.toml"]
"#,
    );
    let mut stack = Stack::start(&cfg, &prefix, &dir.0);
    let tail = |args: &[&str]| {
        let out = Command::new(bin("tail"))
            .args(args)
            .env(ipc_runtime::IPC_PREFIX_ENV, &prefix)
            .output()
            .unwrap();
        String::from_utf8(out.stdout).unwrap()
    };
    let list = wait_for(Duration::from_secs(30), || {
        let l = tail(&["--list", "--window-s", "1"]);
        let rate = |topic: &str| {
            l.lines()
                .find(|line| line.starts_with(topic))
                .and_then(|line| line.split_whitespace().nth(4))
                .and_then(|r| r.parse::<f64>().ok())
        };
        // Generous floors: the test machine is shared, the targets are 500 and 50 Hz.
        (rate("robot/low_state").is_some_and(|r| r > 100.0)
            && rate("sim/truth").is_some_and(|r| r > 10.0))
        .then_some(l)
    })
    .unwrap_or_else(|| panic!("sim topics not flowing:\n{}", stack.log_text()));
    assert!(list.contains("seeing_eye::LowState.v2"), "{list}");
    // tail decodes the scan: 360 beams, the corridor's walls within range.
    let scan: serde_json::Value =
        serde_json::from_str(tail(&["robot/lidar_scan", "-n", "1", "--json"]).trim()).unwrap();
    assert_eq!(scan["count"], serde_json::json!(360));
    let finite = scan["ranges_m"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r.is_f64())
        .count();
    assert!(finite > 100, "only {finite} beams hit the hallway walls");

    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("test-observer", &config).unwrap();
    let mut truth = ipc.subscriber(&topics::SIM_TRUTH).unwrap();
    let height = |truth: &mut ipc_runtime::Subscriber<ipc_types::SimTruth>| {
        wait_for(Duration::from_secs(5), || truth.latest().unwrap()).map(|t| t.position_m[2])
    };
    let standing = height(&mut truth).expect("sim/truth");
    assert!(standing > 0.25, "not standing at start: {standing}");

    // All-zero LowCmds put every motor in damping mode: the robot must sink.
    let mut publisher = spawn_publish(&prefix, &["robot/low_cmd", "--rate-hz", "100"]);
    let sunk = wait_for(Duration::from_secs(20), || {
        height(&mut truth).filter(|z| *z < 0.2)
    });
    let _ = publisher.kill();
    let _ = publisher.wait();
    assert!(
        sunk.is_some(),
        "the robot did not go limp under damping commands:\n{}",
        stack.log_text()
    );

    drop((truth, ipc));
    assert!(stack.interrupt().success());
    assert!(
        leftover_files(&prefix).is_empty(),
        "{:?}",
        leftover_files(&prefix)
    );
}
