//! The failure drill on the real-time stack: the README's main command (config/sim.toml, the
//! full hallway demo, but the recorder) while `kill -9` takes down, one at a time as the
//! robot walks, locomotion, the force estimator, localisation and the planner. Each is
//! killed mid-corridor, away from the junctions where the person tugs. The robot must not
//! fall, the supervisor must restart each process (a new pid on system/health), and the
//! walk must still reach the destination, with the referee's summary counting the restarts.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use ipc_runtime::{ipc_config, Ipc};
use ipc_types::topics;
use stack_tests::*;

/// Who is killed, once the robot's true position passes where.
struct Kill {
    service: &'static str,
    when: fn(f64, f64) -> bool,
}

// Once intermittent (1 of 4 runs): after the locomotion take-over the published velocity
// estimate read 0.05 to 0.15 m/s against a true 0.4 for 15 s and more, and AMCL fell metres
// behind. The estimate counted the scheduled stance legs, in the air during the trot's flight
// phase; it now counts only those whose foot sensor feels the ground (locomotion's
// estimator; services/locomotion/tests/restart.rs checks it after a take-over).
#[test]
fn killed_processes_come_back_and_the_walk_goes_on() {
    let dir = TempDir::new("drill");
    let prefix = unique_prefix("drill");
    let mut stack = Stack::start_with(
        &workspace_root().join("config/sim.toml"),
        &prefix,
        &dir.0,
        &[],
        &["--without", "record"],
    );
    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("drill-observer", &config).unwrap();
    let mut truth = ipc.subscriber_with_buffer(&topics::SIM_TRUTH, 256).unwrap();
    let mut health = ipc.subscriber_with_buffer(&topics::HEALTH, 64).unwrap();
    // The route (config/scenarios/hallway-demo.toml): east along the main corridor, north
    // at the centre junction, east along the north corridor, south down the east corridor.
    let kills = [
        Kill {
            service: "locomotion",
            when: |x, y| x > 10.5 && y < 11.5,
        },
        Kill {
            service: "force-estimator",
            when: |x, y| x < 16.5 && y > 12.5,
        },
        Kill {
            service: "localisation",
            when: |x, y| x > 17.0 && y > 15.5,
        },
        Kill {
            service: "planner",
            when: |x, y| x > 23.5 && y < 15.0,
        },
    ];
    let mut pids: BTreeMap<String, u32> = BTreeMap::new();
    let mut next = 0;
    let mut killed: Option<(u32, Instant)> = None;
    let mut came_back: Vec<(&str, Duration)> = Vec::new();
    let mut fallen = false;
    let started = Instant::now();
    let status = loop {
        if let Some(s) = stack.child.try_wait().unwrap() {
            break Some(s);
        }
        if started.elapsed() > Duration::from_secs(480) {
            break None;
        }
        while let Some(h) = health.try_recv().unwrap() {
            pids.insert(h.node.as_str().to_string(), h.pid);
        }
        let mut at = None;
        while let Some(t) = truth.try_recv().unwrap() {
            fallen |= t.fallen != 0;
            at = Some((t.position_m[0], t.position_m[1]));
        }
        assert!(!fallen, "the robot fell:\n{}", stack.log_text());
        if let Some((old, when)) = killed {
            let k = &kills[next];
            if pids.get(k.service).is_some_and(|p| *p != old) {
                came_back.push((k.service, when.elapsed()));
                killed = None;
                next += 1;
            } else if when.elapsed() > Duration::from_secs(20) {
                panic!(
                    "{} did not come back in 20 s:\n{}",
                    k.service,
                    stack.log_text()
                );
            }
        } else if let (Some(k), Some((x, y))) = (kills.get(next), at) {
            if let (true, Some(&pid)) = ((k.when)(x, y), pids.get(k.service)) {
                eprintln!("kill -9 {} (pid {pid}) at ({x:.1}, {y:.1})", k.service);
                send_signal(pid, libc::SIGKILL);
                killed = Some((pid, Instant::now()));
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let log = stack.log_text();
    let status = status.unwrap_or_else(|| panic!("the walk did not end in 480 s:\n{log}"));
    // The supervisor stopped while this observer was on the prefix, so the domain's last
    // segment is ours to remove.
    drop((truth, health, ipc));
    let cleanup = ipc_runtime::clean_domain(&config).unwrap();
    assert!(cleanup.alive_nodes.is_empty(), "{cleanup:?}");
    let left = leftover_files(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}");
    eprintln!("came back: {came_back:?}");
    assert_eq!(
        came_back.iter().map(|c| c.0).collect::<Vec<_>>(),
        ["locomotion", "force-estimator", "localisation", "planner"],
        "not every process was killed and restarted:\n{log}"
    );
    let figures = demo_figures(&log).unwrap_or_else(|| panic!("no summary line:\n{log}"));
    eprintln!("{figures:?}");
    let get = |k: &str| {
        figures
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| *v)
            .unwrap()
    };
    assert_eq!(
        get("reached"),
        1.0,
        "did not arrive after the drill:\n{log}"
    );
    assert!(status.success());
    assert_eq!(get("falls"), 0.0);
    assert_eq!(get("collisions"), 0.0);
    assert_eq!(get("wrong_turns"), 0.0);
    assert!(get("restarts") >= 4.0, "the summary counts the restarts");
}
