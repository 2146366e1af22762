//! The supervisor keeps the stack up: a process killed with SIGKILL comes back under a new
//! pid with its topic flowing again, the others carry on without losing a message, and
//! after Ctrl-C nothing of the run is left in shared memory. A malformed stack config
//! stops everything before it starts.

use std::collections::HashMap;
use std::process::Command;
use std::time::Duration;

use ipc_runtime::{ipc_config, Ipc};
use ipc_types::{topics, HealthState};
use stack_tests::*;

fn two_talkers(dir: &TempDir) -> std::path::PathBuf {
    dir.write(
        "stack.toml",
        r#"
[stack]
name = "test"
shutdown_grace_ms = 2000

[restart]
initial_backoff_ms = 100
max_backoff_ms = 400

[[service]]
name = "talker-a"
binary = "publish"
args = ["planner/cmd_vel", "--rate-hz", "50", "--json", '{"vx_m_s": 0.25}']

[[service]]
name = "talker-b"
binary = "publish"
args = ["intent/goal", "--rate-hz", "50", "--json", '{"goal_id": 7}']
"#,
    )
}

#[test]
fn killed_process_is_restarted_while_the_other_keeps_its_sequence() {
    let dir = TempDir::new("restart");
    let prefix = unique_prefix("restart");
    let mut stack = Stack::start(&two_talkers(&dir), &prefix, &dir.0);

    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("test-observer", &config).unwrap();
    let mut health = ipc.subscriber_with_buffer(&topics::HEALTH, 256).unwrap();
    let mut cmd = ipc.subscriber_with_buffer(&topics::CMD_VEL, 256).unwrap();
    let mut goal = ipc.subscriber_with_buffer(&topics::GOAL, 256).unwrap();
    let mut pids: HashMap<String, u32> = HashMap::new();
    let mut goal_seqs: Vec<(u32, u64)> = Vec::new();
    let mut cmd_pids: Vec<u32> = Vec::new();

    let mut pump = |pids: &mut HashMap<String, u32>,
                    goal_seqs: &mut Vec<(u32, u64)>,
                    cmd_pids: &mut Vec<u32>| {
        while let Some(h) = health.try_recv().unwrap() {
            if h.state == HealthState::Running as u8 {
                pids.insert(h.node.as_str().to_string(), h.pid);
            }
        }
        while let Some(g) = goal.try_recv().unwrap() {
            assert_eq!(g.goal_id, 7);
            goal_seqs.push((g.header.publisher_id, g.header.seq));
        }
        while let Some(c) = cmd.try_recv().unwrap() {
            assert_eq!(c.vx_m_s, 0.25);
            cmd_pids.push(c.header.publisher_pid());
        }
    };

    let first = wait_for(Duration::from_secs(20), || {
        pump(&mut pids, &mut goal_seqs, &mut cmd_pids);
        match (pids.get("talker-a"), pids.get("talker-b")) {
            (Some(&a), Some(_)) if cmd_pids.contains(&a) && goal_seqs.len() > 5 => Some(a),
            _ => None,
        }
    })
    .unwrap_or_else(|| panic!("talkers never came up:\n{}", stack.log_text()));

    send_signal(first, libc::SIGKILL);

    let second = wait_for(Duration::from_secs(20), || {
        pump(&mut pids, &mut goal_seqs, &mut cmd_pids);
        match pids.get("talker-a") {
            Some(&p) if p != first && cmd_pids.contains(&p) => Some(p),
            _ => None,
        }
    })
    .unwrap_or_else(|| panic!("talker-a did not come back:\n{}", stack.log_text()));
    assert!(!pid_alive(first));
    // Let talker-b run on a while after the restart, then check its stream had no hole.
    std::thread::sleep(Duration::from_millis(300));
    pump(&mut pids, &mut goal_seqs, &mut cmd_pids);
    let b_id = goal_seqs[0].0;
    assert!(
        goal_seqs.iter().all(|(id, _)| *id == b_id),
        "talker-b was restarted too"
    );
    let seqs: Vec<u64> = goal_seqs.iter().map(|(_, s)| *s).collect();
    assert!(
        seqs.windows(2).all(|w| w[1] == w[0] + 1),
        "talker-b's sequence has a gap: {seqs:?}"
    );
    assert!(
        seqs.len() > 20,
        "talker-b did not keep publishing: {} messages",
        seqs.len()
    );
    assert_eq!(goal.lost(), 0);

    // The observer leaves first, so that the stack's shutdown is the last use of the prefix.
    drop((health, cmd, goal, ipc));
    let status = stack.interrupt();
    assert!(
        status.success(),
        "supervisor exit {status:?}:\n{}",
        stack.log_text()
    );
    assert!(!pid_alive(second), "talker-a outlived the supervisor");
    let b_pid = b_id >> 8;
    assert!(!pid_alive(b_pid), "talker-b outlived the supervisor");
    let log = stack.log_text();
    let b_stop = log.find("stopped (exit code 0) service=talker-b");
    let a_stop = log.find("stopped (exit code 0) service=talker-a");
    assert!(
        matches!((b_stop, a_stop), (Some(b), Some(a)) if b < a),
        "not stopped in reverse order:\n{log}"
    );
    let left = leftover_files(&prefix);
    assert!(
        left.is_empty(),
        "shared memory left behind: {left:?}\n{log}"
    );
}

#[test]
fn crash_looping_service_is_given_up_loudly() {
    let dir = TempDir::new("crashloop");
    let prefix = unique_prefix("crashloop");
    // `publish` with a topic that is not ours exits at once with an error.
    let cfg = dir.write(
        "stack.toml",
        r#"
[restart]
initial_backoff_ms = 20
max_backoff_ms = 40
max_restarts = 3
window_s = 30

[[service]]
name = "broken"
binary = "publish"
args = ["no/such/topic"]
"#,
    );
    let mut stack = Stack::start(&cfg, &prefix, &dir.0);
    let log = wait_for(Duration::from_secs(20), || {
        let log = stack.log_text();
        // Both lines: the verdict and the summary after it are written one after the other,
        // and a read between them saw only the first (a flaky failure).
        (log.contains("CRASH LOOP") && log.contains("GAVE UP")).then_some(log)
    })
    .unwrap_or_else(|| panic!("no crash-loop verdict:\n{}", stack.log_text()));
    assert_eq!(
        log.matches("started service=broken").count(),
        4,
        "1 start + 3 restarts:\n{log}"
    );
    assert!(log.contains("GAVE UP"), "{log}");
    assert!(stack.interrupt().success());
    assert!(leftover_files(&prefix).is_empty());
}

fn check_rejected(name: &str, text: &str, must_name: &[&str]) {
    let dir = TempDir::new(&format!("bad-{name}"));
    let prefix = unique_prefix(&format!("bad{name}"));
    let cfg = dir.write("stack.toml", text);
    let out = Command::new(bin("supervisor"))
        .arg("--config")
        .arg(&cfg)
        .env(ipc_runtime::IPC_PREFIX_ENV, &prefix)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{name}: accepted a malformed config");
    assert!(
        stderr.contains(&cfg.display().to_string()),
        "{name}: error does not name the file:\n{stderr}"
    );
    for m in must_name {
        assert!(
            stderr.contains(m),
            "{name}: error does not name `{m}`:\n{stderr}"
        );
    }
    assert!(
        !stderr.contains("started service"),
        "{name}: started something:\n{stderr}"
    );
    assert!(
        leftover_files(&prefix).is_empty(),
        "{name}: touched shared memory"
    );
}

const GOOD_FIRST: &str =
    "[[service]]\nname = \"ok\"\nbinary = \"publish\"\nargs = [\"planner/cmd_vel\"]\n";

#[test]
fn malformed_configs_are_rejected_before_anything_starts() {
    check_rejected(
        "unknown-key",
        &format!(
            "{GOOD_FIRST}\n[[service]]\nname = \"b\"\nbinary = \"publish\"\nrestart_delay = 3\n"
        ),
        &["restart_delay", "line 9"],
    );
    check_rejected(
        "missing-binary",
        &format!("{GOOD_FIRST}\n[[service]]\nname = \"b\"\nbinary = \"no-such-service-bin\"\n"),
        &["service[1].binary", "no-such-service-bin"],
    );
    check_rejected("bad-policy", &format!("{GOOD_FIRST}\n[[service]]\nname = \"b\"\nbinary = \"publish\"\nrestart = {{ policy = \"sometimes\" }}\n"), &["sometimes", "line 9"]);
    check_rejected(
        "bad-backoff",
        &format!("[restart]\ninitial_backoff_ms = 900\nmax_backoff_ms = 100\n{GOOD_FIRST}"),
        &["restart.max_backoff_ms"],
    );
    check_rejected(
        "bad-stall",
        &format!("{GOOD_FIRST}restart = {{ stall_ms = 40 }}\n"),
        &["service[0].restart.stall_ms", "40 ms"],
    );
    check_rejected("not-toml", "[[service]\nname=", &["line 1"]);
    check_rejected(
        "bad-nice",
        &format!("{GOOD_FIRST}nice = -5\n"),
        &["service[0].nice", "-5"],
    );
    check_rejected(
        "bad-realtime",
        &format!("{GOOD_FIRST}realtime_priority = 95\n"),
        &["service[0].realtime_priority", "95"],
    );
}

/// A service's `realtime_priority` is the SCHED_FIFO priority its process runs at, where
/// this machine lets a process of this user ask for one (probed from a thread of the test's
/// own); where it does not, the service still runs, on the normal scheduler, and the log
/// says why. The other service and the real-time one's children stay on the normal scheduler.
#[test]
fn a_service_runs_at_its_realtime_priority_or_says_why_not() {
    use ipc_runtime::sched::{scheduler_of, set_realtime, Scheduler};
    let allowed = std::thread::spawn(|| set_realtime(3).is_ok())
        .join()
        .expect("probe thread");
    let dir = TempDir::new("realtime");
    let prefix = unique_prefix("realtime");
    let cfg = dir.write(
        "stack.toml",
        r#"
[[service]]
name = "fifo"
binary = "publish"
args = ["planner/cmd_vel", "--rate-hz", "10"]
realtime_priority = 12

[[service]]
name = "plain"
binary = "publish"
args = ["intent/goal", "--rate-hz", "10"]
"#,
    );
    let mut stack = Stack::start(&cfg, &prefix, &dir.0);
    let found = wait_for(Duration::from_secs(20), || {
        let kids = children_of(stack.child.id());
        let s: Vec<Scheduler> = kids
            .iter()
            .filter_map(|(pid, _)| scheduler_of(*pid))
            .collect();
        (s.len() == 2).then_some(s)
    })
    .unwrap_or_else(|| panic!("the two services never came up:\n{}", stack.log_text()));
    let fifo = found.iter().filter(|s| **s == Scheduler::Fifo(12)).count();
    let normal = found.iter().filter(|s| **s == Scheduler::Normal).count();
    if allowed {
        assert_eq!(
            (fifo, normal),
            (1, 1),
            "schedulers of the two services: {found:?}"
        );
        // The supervisor itself stays on the normal scheduler.
        assert_eq!(scheduler_of(stack.child.id()), Some(Scheduler::Normal));
    } else {
        assert_eq!(normal, 2, "{found:?}");
        let log = wait_for(Duration::from_secs(10), || {
            let log = stack.log_text();
            log.contains("did not get it").then_some(log)
        });
        assert!(
            log.is_some(),
            "no word of the refusal:\n{}",
            stack.log_text()
        );
    }
    stack.interrupt();
}

/// A service's `nice` is the nice value its process runs at (the control loop's processes
/// keep 0); /proc says what the kernel gave it.
#[test]
fn a_service_runs_at_its_nice_value() {
    let dir = TempDir::new("nice");
    let prefix = unique_prefix("nice");
    let cfg = dir.write(
        "stack.toml",
        r#"
[[service]]
name = "niced"
binary = "publish"
args = ["planner/cmd_vel", "--rate-hz", "10"]
nice = 7

[[service]]
name = "plain"
binary = "publish"
args = ["intent/goal", "--rate-hz", "10"]
"#,
    );
    let mut stack = Stack::start(&cfg, &prefix, &dir.0);
    let nice_of = |pid: u32| -> Option<i64> {
        // Field 19 of /proc/PID/stat, counted after the command name's closing parenthesis.
        let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        let rest = &text[text.rfind(')')? + 2..];
        rest.split(' ').nth(16)?.parse().ok()
    };
    let found = wait_for(Duration::from_secs(20), || {
        let kids = children_of(stack.child.id());
        let niced: Vec<i64> = kids.iter().filter_map(|(pid, _)| nice_of(*pid)).collect();
        (niced.len() == 2).then_some(niced)
    })
    .unwrap_or_else(|| panic!("the two services never came up:\n{}", stack.log_text()));
    let mut found = found;
    found.sort_unstable();
    assert_eq!(found, vec![0, 7], "nice values of the two services");
    stack.interrupt();
}

#[test]
fn only_and_without_select_services() {
    let dir = TempDir::new("subset");
    let cfg = two_talkers(&dir);
    let run = |args: &[&str]| {
        let out = Command::new(bin("supervisor"))
            .arg("--config")
            .arg(&cfg)
            .arg("--check")
            .args(args)
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).to_string()
                + &String::from_utf8_lossy(&out.stderr),
        )
    };
    assert!(run(&[]).1.contains("2 service(s)"));
    assert!(run(&["--only", "talker-b"]).1.contains("1 service(s)"));
    assert!(run(&["--without", "talker-a,talker-b"])
        .1
        .contains("0 service(s)"));
    let (ok, text) = run(&["--only", "talker-z"]);
    assert!(!ok && text.contains("talker-z"), "{text}");
}

/// What `supervisor --check --config CONFIG` prints, run from the repository root (it must
/// accept the config).
fn check_listing(config: &str) -> String {
    let out = Command::new(bin("supervisor"))
        .current_dir(workspace_root())
        .args(["--no-build", "--check", "--config", config])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{config}: {text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// The paper's system in the stack (`config/sim-learned.toml`, extending sim.toml): the
/// learned controller walks, the force estimator is the one trained with it, everything else
/// is the main command's.
#[test]
fn the_learned_stack_runs_the_policy_with_its_own_estimator() {
    let root = workspace_root();
    let check = |config: &str| {
        let text = check_listing(config);
        // The listing: "  NAME: BINARY ARGS" under the summary line.
        text.lines()
            .filter(|l| l.starts_with("  "))
            .filter_map(|l| l.trim().split_once(": "))
            .map(|(name, command)| (name.to_string(), command.to_string()))
            .collect::<HashMap<String, String>>()
    };
    let learned = check("config/sim-learned.toml");
    let main = check("config/sim.toml");
    let policy_of = |command: &str| -> Option<String> {
        let words: Vec<&str> = command.split_whitespace().collect();
        let i = words.iter().position(|w| *w == "--policy")?;
        words.get(i + 1).map(|p| p.to_string())
    };
    let locomotion = &learned["locomotion"];
    assert!(locomotion.contains("--controller learned"), "{locomotion}");
    let policy = policy_of(locomotion).expect("locomotion names its policy");
    assert_eq!(
        policy_of(&learned["force-estimator"]).as_deref(),
        Some(policy.as_str()),
        "the estimator is chosen by the same policy: {}",
        learned["force-estimator"]
    );
    match force_estimator::pairing::policy_estimator(&root.join(&policy)).unwrap() {
        force_estimator::pairing::PolicyEstimator::CoTrained(own) => {
            assert!(own.is_file(), "{} names {}", policy, own.display())
        }
        other => panic!("{policy} reads no estimate: {other:?}"),
    }
    // The shipped policy was trained on the ideal robot, and its stack walks that one.
    assert_eq!(
        learned["sim"],
        format!("{} --condition ideal", main["sim"]),
        "the learned stack's robot"
    );
    for (name, command) in &main {
        if !matches!(name.as_str(), "locomotion" | "force-estimator" | "sim") {
            assert_eq!(
                learned.get(name),
                Some(command),
                "{name} differs from sim.toml's"
            );
        }
    }
    assert_eq!(learned.len(), main.len());
}

/// The floor is named once: every process that reads a map gets the stack's `map`, a
/// variant changes the building in one line, and a simulation whose scenario walks another
/// floor is refused by name rather than localising against walls that are not there.
#[test]
fn every_map_reading_process_gets_the_stacks_one_map() {
    let root = workspace_root();
    for (config, map, readers) in [
        (
            "config/sim.toml",
            "maps/hallway.yaml",
            &["sim", "localisation", "planner", "intent", "viz", "demo"][..],
        ),
        (
            "config/sim-office.toml",
            "maps/office.yaml",
            &["sim", "localisation", "planner", "intent", "viz", "demo"][..],
        ),
        (
            "config/hardware.toml",
            "maps/hallway.yaml",
            &["localisation", "planner", "intent", "viz"][..],
        ),
    ] {
        let text = check_listing(config);
        for name in readers {
            let line = text
                .lines()
                .find(|l| l.trim_start().starts_with(&format!("{name}: ")))
                .unwrap_or_else(|| panic!("{config}: no {name} in\n{text}"));
            assert!(
                line.contains(&format!("--map {map}")),
                "{config}: {name} is not given {map}: {line}"
            );
            assert!(!line.contains("{map}"), "{line}");
        }
    }
    // The hallway's scenario on the office's map: refused, both named.
    let out = Command::new(bin("sim"))
        .current_dir(&root)
        .args([
            "--config",
            "config/sim/sim.toml",
            "--map",
            "maps/office.yaml",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("hallway.yaml")
            && err.contains("maps/office.yaml")
            && err.contains("scenario"),
        "{err}"
    );
}
