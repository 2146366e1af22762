//! A supervisor killed outright, at any moment, must never leave what breaks the next stack.
//! One prefix, five stacks in a row, each the next one's judge: the supervisor is SIGKILLed
//! during its start-up, while running, with every process of the stack at once (a power cut
//! of the software), and twice during its own stop (20 ms and 150 ms after Ctrl-C, while its
//! children are removing their services). After each death the next stack on the same prefix
//! must start clean and walk the robot; after the last clean stop nothing of the prefix may
//! remain. A second supervisor on a prefix that is in use is refused, naming the holder.

use std::time::{Duration, Instant};

use ipc_runtime::ipc_config;
use stack_tests::*;

/// The services of the main command that make the robot walk on a velocity command.
const ONLY: &str = "sim,locomotion,force-estimator";

fn start(prefix: &str, dir: &TempDir) -> Stack {
    Stack::start_with(
        &workspace_root().join("config/sim.toml"),
        prefix,
        &dir.0,
        &[],
        &["--only", ONLY],
    )
}

/// Waits until the children of a dead supervisor have gone (PDEATHSIG) and no node of the
/// prefix is alive: the next stack must not share its topics with the last one's leftovers.
fn wait_for_the_stack_to_die(prefix: &str, children: &[u32]) {
    let config = ipc_config(Some(prefix)).unwrap();
    let gone = wait_for(Duration::from_secs(20), || {
        (children.iter().all(|p| !pid_alive(*p))
            && ipc_runtime::alive_nodes(&config).is_ok_and(|a| a.is_empty()))
        .then_some(())
    });
    assert!(
        gone.is_some(),
        "the dead supervisor's children outlived it: {:?}",
        ipc_runtime::alive_nodes(&config)
    );
}

/// The stack walks: locomotion up, then 3 s of 0.4 m/s forward move the robot without a fall.
fn assert_walks(stack: &Stack, what: &str) {
    let walk = teleop_walk(stack, 0.4, 3.0);
    eprintln!("{what}: walked {:.2} m", walk.moved_m);
    assert!(
        !walk.fallen,
        "{what}: the robot fell:\n{}",
        stack.log_text()
    );
    assert!(
        walk.moved_m > 0.5,
        "{what}: walked only {:.2} m in 3 s at 0.4 m/s:\n{}",
        walk.moved_m,
        stack.log_text()
    );
}

/// SIGKILLs the supervisor (and, with `everyone`, each of its children at the same instant),
/// then waits for the rest of the stack to follow it.
fn kill_outright(mut stack: Stack, everyone: bool) {
    let pid = stack.child.id();
    let children: Vec<u32> = children_of(pid).into_iter().map(|(p, _)| p).collect();
    send_signal(pid, libc::SIGKILL);
    if everyone {
        for c in &children {
            send_signal(*c, libc::SIGKILL);
        }
    }
    let _ = stack.child.wait();
    wait_for_the_stack_to_die(&stack.prefix, &children);
}

/// Ctrl-C, then SIGKILL `after` later: the supervisor dies during its own stop.
fn kill_during_stop(mut stack: Stack, after: Duration) {
    let pid = stack.child.id();
    let children: Vec<u32> = children_of(pid).into_iter().map(|(p, _)| p).collect();
    send_signal(pid, libc::SIGINT);
    std::thread::sleep(after);
    send_signal(pid, libc::SIGKILL);
    let _ = stack.child.wait();
    wait_for_the_stack_to_die(&stack.prefix, &children);
}

#[test]
fn a_supervisor_killed_at_any_moment_leaves_nothing_the_next_start_trips_on() {
    let dir = TempDir::new("supkilled");
    let prefix = unique_prefix("supkilled");

    // 1. Killed during start-up: children spawned, services half made.
    let first = Stack::launch(
        &workspace_root().join("config/sim.toml"),
        &prefix,
        &dir.0,
        &[],
        &["--only", ONLY],
    );
    std::thread::sleep(Duration::from_millis(400));
    kill_outright(first, false);

    // 2. The next stack walks; then it is killed while running.
    let second = start(&prefix, &dir);
    assert_walks(&second, "after a kill during start-up");
    // A second supervisor on the same prefix is refused while this one holds it.
    let refused = std::process::Command::new(bin("supervisor"))
        .current_dir(workspace_root())
        .args(["--no-build", "--config", "config/sim.toml", "--only", ONLY])
        .env(ipc_runtime::IPC_PREFIX_ENV, &prefix)
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success(),
        "a second supervisor started: {said}"
    );
    assert!(
        said.contains("another supervisor") && said.contains(&format!("pid {}", second.child.id())),
        "{said}"
    );
    kill_outright(second, false);

    // 3. Everyone killed at once: every process's resources stay behind.
    let third = start(&prefix, &dir);
    assert_walks(&third, "after a kill while running");
    kill_outright(third, true);

    // 4 and 5. Killed during its own stop, early and later.
    let fourth = start(&prefix, &dir);
    assert_walks(&fourth, "after every process was killed at once");
    kill_during_stop(fourth, Duration::from_millis(20));
    let fifth = start(&prefix, &dir);
    assert_walks(&fifth, "after a kill 20 ms into the stop");
    kill_during_stop(fifth, Duration::from_millis(150));

    // The last stack starts clean, walks, and stops leaving nothing.
    let mut last = start(&prefix, &dir);
    assert_walks(&last, "after a kill 150 ms into the stop");
    let t0 = Instant::now();
    assert!(last.interrupt().success(), "{}", last.log_text());
    eprintln!("clean stop in {:.1} s", t0.elapsed().as_secs_f64());
    let log = last.log_text();
    assert!(!log.contains("HangsInCreation"), "{log}");
    let left = leftover_files(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}\n{log}");
}

#[test]
fn supervisor_clean_empties_a_prefix_and_names_what_is_alive() {
    let dir = TempDir::new("supclean");
    let prefix = unique_prefix("supclean");
    // Something alive on the prefix, as a forgotten `publish` would be.
    let mut stray = spawn_publish(&prefix, &["intent/goal", "--rate-hz", "20"]);
    let config = ipc_config(Some(&prefix)).unwrap();
    wait_for(Duration::from_secs(10), || {
        ipc_runtime::alive_nodes(&config)
            .ok()
            .filter(|a| !a.is_empty())
    })
    .expect("publish came up");
    let clean = |dir: &TempDir| {
        std::process::Command::new(bin("supervisor"))
            .current_dir(workspace_root())
            .args(["--no-build", "--clean", "--config"])
            .arg(dir.write("empty.toml", "[stack]\nname = \"empty\"\n"))
            .env(ipc_runtime::IPC_PREFIX_ENV, &prefix)
            .output()
            .unwrap()
    };
    let busy = clean(&dir);
    let said = String::from_utf8_lossy(&busy.stdout);
    assert!(
        !busy.status.success(),
        "a prefix in use reported clean: {said}"
    );
    assert!(
        said.contains(&format!("pid {}", stray.id())) && said.contains("1 process(es) alive"),
        "{said}"
    );
    // Killed outright, the stray leaves its node and its service behind; --clean removes them.
    send_signal(stray.id(), libc::SIGKILL);
    let _ = stray.wait();
    assert!(!leftover_files(&prefix).is_empty());
    let done = clean(&dir);
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&done.stdout),
        String::from_utf8_lossy(&done.stderr)
    );
    assert!(done.status.success(), "{said}");
    // Whether iceoryx2 cleaned the dead node or the sweep removed its files by name (once, on
    // a loaded machine, iceoryx2 listed no dead node and the sweep took 5 files), the prefix
    // ends empty.
    assert!(said.contains("0 process(es) alive"), "{said}");
    eprintln!(
        "{}",
        said.lines()
            .find(|l| l.starts_with("prefix "))
            .unwrap_or("")
    );
    let left = leftover_files(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}");
}
