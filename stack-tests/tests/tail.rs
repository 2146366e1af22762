//! `tail` shows what flows on a running stack: the topic list with types and counts, and
//! messages decoded through their schemas.

use std::process::Command;
use std::time::Duration;

use stack_tests::*;

#[test]
fn tail_lists_and_echoes_a_running_stack() {
    let dir = TempDir::new("tail");
    let prefix = unique_prefix("tail");
    let cfg = dir.write(
        "stack.toml",
        r#"
[[service]]
name = "teleop"
binary = "publish"
args = ["planner/cmd_vel", "--rate-hz", "40", "--json", '{"vx_m_s": 0.25, "wz_rad_s": -0.5}']
"#,
    );
    let mut stack = Stack::start(&cfg, &prefix, &dir.0);
    let tail = |args: &[&str]| {
        let out = Command::new(bin("tail"))
            .args(args)
            .env(ipc_runtime::IPC_PREFIX_ENV, &prefix)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "tail {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };

    // Wait until the publisher is up (the list shows it with a publisher: the service is
    // listed from its creation on, a moment before its creator's publisher port exists).
    let list = wait_for(Duration::from_secs(20), || {
        let l = tail(&["--list", "--window-s", "0.5"]);
        l.lines()
            .any(|line| {
                line.starts_with("planner/cmd_vel")
                    && line.split_whitespace().nth(2).is_some_and(|p| p != "0")
            })
            .then_some(l)
    })
    .unwrap_or_else(|| panic!("cmd_vel never listed:\n{}", stack.log_text()));
    let row: Vec<&str> = list
        .lines()
        .find(|l| l.starts_with("planner/cmd_vel"))
        .unwrap()
        .split_whitespace()
        .collect();
    assert_eq!(row[1], "seeing_eye::VelocityCommand.v2", "{list}");
    assert_eq!(row[2], "1", "one publisher: {list}");
    let rate: f64 = row[4].parse().unwrap();
    assert!(
        rate > 5.0,
        "cmd_vel flows at 40 Hz, tail saw {rate}: {list}"
    );
    assert!(
        list.lines().any(|l| l.starts_with("system/health")),
        "{list}"
    );

    let echo = tail(&[
        "planner/cmd_vel",
        "--count",
        "5",
        "--json",
        "--timeout-s",
        "10",
    ]);
    let msgs: Vec<serde_json::Value> = echo
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(msgs.len(), 5, "{echo}");
    for m in &msgs {
        assert_eq!(m["vx_m_s"], serde_json::json!(0.25));
        assert_eq!(m["wz_rad_s"], serde_json::json!(-0.5));
    }
    let seqs: Vec<u64> = msgs
        .iter()
        .map(|m| m["header"]["seq"].as_u64().unwrap())
        .collect();
    assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1), "{seqs:?}");

    let hz = tail(&["planner/cmd_vel", "--hz", "--count", "1", "--window-s", "1"]);
    assert!(
        hz.contains("lost 0") && hz.contains("latency_us median"),
        "{hz}"
    );

    let text = tail(&["planner/cmd_vel", "--count", "1"]);
    assert!(text.contains("vx_m_s [m/s]: 0.2500"), "{text}");

    // A topic nobody runs and that is not ours is an error, not a hang.
    let out = Command::new(bin("tail"))
        .args(["no/such"])
        .env(ipc_runtime::IPC_PREFIX_ENV, &prefix)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no topic `no/such`"));

    assert!(stack.interrupt().success());
    assert!(
        leftover_files(&prefix).is_empty(),
        "{:?}",
        leftover_files(&prefix)
    );
}
