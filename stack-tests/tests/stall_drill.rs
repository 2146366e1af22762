//! A stalled process is a dead one. Seen in the field: `locomotion` stopped with SIGSTOP for
//! 6 s in the middle of a walk; the supervisor showed it `running` throughout, the robot side
//! held and then damped, and the robot fell. Here the same stop hits the walking robot of
//! `config/sim.toml`: the supervisor must take the silent controller for dead (its
//! `stall_ms` is 250), replace it before the robot side damps (1 s without commands), and the
//! robot must stay up and keep walking. Then a child stopped during the stack's own stop must
//! not hang it.

use std::time::{Duration, Instant};

use ipc_runtime::{ipc_config, Ipc};
use ipc_types::topics;
use stack_tests::*;

#[test]
fn a_stopped_controller_is_replaced_before_the_robot_damps_and_a_stopped_child_does_not_hang_the_stop(
) {
    let dir = TempDir::new("stall");
    let prefix = unique_prefix("stall");
    let mut stack = Stack::start_with(
        &workspace_root().join("config/sim.toml"),
        &prefix,
        &dir.0,
        &[],
        &["--only", "sim,locomotion,force-estimator"],
    );
    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("stall-observer", &config).unwrap();
    let mut truth = ipc.subscriber_with_buffer(&topics::SIM_TRUTH, 256).unwrap();
    let mut commands = ipc.subscriber_with_buffer(&topics::LOW_CMD, 256).unwrap();
    let mut velocity = ipc.subscriber(&topics::BASE_VELOCITY).unwrap();
    wait_for(Duration::from_secs(30), || velocity.latest().unwrap())
        .unwrap_or_else(|| panic!("locomotion never came up:\n{}", stack.log_text()));
    std::thread::sleep(Duration::from_secs(2));
    let mut teleop = spawn_teleop(&prefix, 0.3);
    std::thread::sleep(Duration::from_secs(2));
    let supervisor = stack.child.id();
    let old = child_named(supervisor, "locomotion").expect("locomotion's pid");
    while commands.try_recv().unwrap().is_some() {}
    let before = wait_for(Duration::from_secs(5), || truth.latest().unwrap()).unwrap();
    let log_before = stack.log_text().len();

    send_signal(old, libc::SIGSTOP);
    let stopped_at = Instant::now();
    // Watch the commands reaching the robot for 6 s: the old controller's last, the new one's
    // first.
    let mut last_old: Option<Instant> = None;
    let mut first_new: Option<(u32, Instant)> = None;
    let mut fallen = false;
    let mut last = before;
    while stopped_at.elapsed() < Duration::from_secs(6) {
        while let Some(c) = commands.try_recv().unwrap() {
            let pid = c.header.publisher_pid();
            if pid == old {
                last_old = Some(Instant::now());
            } else if first_new.is_none() {
                first_new = Some((pid, Instant::now()));
            }
        }
        while let Some(t) = truth.try_recv().unwrap() {
            fallen |= t.fallen != 0;
            last = t;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    // Were it still alive, it would come back and fight its successor.
    send_signal(old, libc::SIGCONT);
    let _ = teleop.kill();
    let _ = teleop.wait();

    let log = stack.log_text();
    let after = &log[log_before..];
    let (new, resumed) =
        first_new.unwrap_or_else(|| panic!("no controller took over in 6 s:\n{log}"));
    let silent_s = (resumed - last_old.unwrap_or(stopped_at)).as_secs_f64();
    eprintln!(
        "stall: commands stopped for {silent_s:.3} s (SIGSTOP to the new controller's first command)"
    );
    assert!(!pid_alive(old), "the stopped controller was left alive");
    assert_ne!(new, old);
    assert!(
        after.contains("STALLED"),
        "the supervisor did not say so:\n{after}"
    );
    assert!(
        !after.contains("commands stopped: damping"),
        "the robot side damped before the new controller took over:\n{after}"
    );
    assert!(!fallen, "the robot fell:\n{after}");
    let walked = last.position_m[0] - before.position_m[0];
    eprintln!("walked {walked:.2} m in the 6 s around the stall");
    assert!(
        walked > 0.5,
        "the walk did not go on: {walked:.2} m:\n{after}"
    );

    // A child stopped during the stack's stop: SIGTERM stays pending on a stopped process,
    // so the stop must fall back to SIGKILL after the grace period, not wait for ever.
    drop((truth, commands, velocity, ipc));
    let force = child_named(supervisor, "force-estimator").expect("force-estimator's pid");
    send_signal(force, libc::SIGSTOP);
    let t0 = Instant::now();
    let status = stack.interrupt();
    eprintln!(
        "stop with a stopped child took {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    assert!(status.success(), "{}", stack.log_text());
    assert!(!pid_alive(force), "the stopped child outlived the stack");
    let left = leftover_files(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}");
}
