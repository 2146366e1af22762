//! A shutdown never hangs (issue 36 item 3): a storm of signals while the stack starts, a
//! child that ignores SIGTERM, and signals repeated while the stack stops each end in a
//! stopped supervisor within its grace period plus a margin, with no child left and nothing
//! of the run left in shared memory. (A child stopped with SIGSTOP at stop is
//! `stall_drill.rs`'s.)

use std::time::{Duration, Instant};

use stack_tests::*;

/// Waits for the supervisor's exit, at most `limit`; panics with the log on a hang.
fn exits_within(stack: &mut Stack, limit: Duration) -> (std::process::ExitStatus, Duration) {
    let t0 = Instant::now();
    let status = wait_for(limit, || stack.child.try_wait().ok().flatten());
    match status {
        Some(s) => (s, t0.elapsed()),
        None => {
            let pid = stack.child.id();
            let kids = children_of(pid);
            let _ = stack.child.kill();
            panic!(
                "supervisor {pid} still up after {limit:?} (children {kids:?}):\n{}",
                stack.log_text()
            )
        }
    }
}

fn talkers(dir: &TempDir, grace_ms: u32) -> std::path::PathBuf {
    dir.write(
        "stack.toml",
        &format!(
            r#"
[stack]
name = "shutdown"
shutdown_grace_ms = {grace_ms}

[[service]]
name = "talker-a"
binary = "publish"
args = ["planner/cmd_vel", "--rate-hz", "50"]

[[service]]
name = "talker-b"
binary = "publish"
args = ["intent/goal", "--rate-hz", "50"]
"#
        ),
    )
}

#[test]
fn a_signal_storm_during_start_up_stops_the_stack() {
    for (k, first_ms) in [0u64, 30, 120, 400].into_iter().enumerate() {
        let dir = TempDir::new(&format!("storm{k}"));
        let prefix = unique_prefix(&format!("storm{k}"));
        let mut stack = Stack::launch(&talkers(&dir, 1000), &prefix, &dir.0, &[], &[]);
        let pid = stack.child.id();
        std::thread::sleep(Duration::from_millis(first_ms));
        // SIGINT and SIGTERM, 20 of them 10 ms apart, from wherever start-up has got to.
        for i in 0..20 {
            let sig = if i % 2 == 0 {
                libc::SIGINT
            } else {
                libc::SIGTERM
            };
            send_signal(pid, sig);
            std::thread::sleep(Duration::from_millis(10));
        }
        let (status, took) = exits_within(&mut stack, Duration::from_secs(15));
        eprintln!("storm from {first_ms} ms: stopped {took:?} after its last signal ({status})");
        std::thread::sleep(Duration::from_millis(200));
        let left = leftover_files(&prefix);
        assert!(
            left.is_empty(),
            "storm from {first_ms} ms left {left:?}:\n{}",
            stack.log_text()
        );
        // No child outlives it (PDEATHSIG; a child not yet started never starts).
        assert!(
            wait_for(Duration::from_secs(3), || children_of(pid)
                .is_empty()
                .then_some(()))
            .is_some(),
            "children of {pid} left: {:?}",
            children_of(pid)
        );
    }
}

#[test]
fn a_child_that_ignores_sigterm_is_killed_after_the_grace() {
    let dir = TempDir::new("deaf");
    let prefix = unique_prefix("deaf");
    let cfg = dir.write(
        "stack.toml",
        r#"
[stack]
name = "deaf"
shutdown_grace_ms = 800

[restart]
stall_ms = 0

[[service]]
name = "deaf"
binary = "/bin/sh"
args = ["-c", "trap '' TERM INT; while :; do sleep 0.05; done"]

[[service]]
name = "talker"
binary = "publish"
args = ["planner/cmd_vel", "--rate-hz", "50"]
"#,
    );
    let mut stack = Stack::start(&cfg, &prefix, &dir.0);
    let pid = stack.child.id();
    assert!(
        wait_for(Duration::from_secs(10), || {
            stack
                .log_text()
                .contains("started service=talker")
                .then_some(())
        })
        .is_some(),
        "the stack did not start:\n{}",
        stack.log_text()
    );
    std::thread::sleep(Duration::from_millis(500));
    send_signal(pid, libc::SIGINT);
    // Signals repeated while it stops change nothing.
    for _ in 0..10 {
        std::thread::sleep(Duration::from_millis(50));
        send_signal(pid, libc::SIGTERM);
    }
    let (status, took) = exits_within(&mut stack, Duration::from_secs(10));
    let log = stack.log_text();
    eprintln!("stopped in {took:?} ({status})");
    assert!(
        log.contains("did not stop within"),
        "no SIGKILL of the deaf child:\n{log}"
    );
    // One grace period for the deaf child, the talker's prompt exit, and the sweep.
    assert!(took < Duration::from_secs(5), "took {took:?}:\n{log}");
    assert!(leftover_files(&prefix).is_empty());
    assert!(children_of(pid).is_empty());
}
