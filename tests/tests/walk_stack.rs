//! The stack of `config/sim.toml` walks: a velocity command on planner/cmd_vel moves the
//! simulated robot forward through locomotion's commands, in real time, without a fall.

use std::time::Duration;

use ipc_runtime::{ipc_config, Ipc};
use ipc_types::topics;
use stack_tests::*;

#[test]
fn the_sim_stack_walks_on_a_velocity_command() {
    let dir = TempDir::new("walkstack");
    let prefix = unique_prefix("walkstack");
    let mut stack = Stack::start_with(
        &workspace_root().join("config/sim.toml"),
        &prefix,
        &dir.0,
        &[],
        // The test is the planner: it publishes planner/cmd_vel itself.
        &["--without", "record,localisation,planner,intent"],
    );
    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("test-observer", &config).unwrap();
    let mut truth = ipc.subscriber_with_buffer(&topics::SIM_TRUTH, 256).unwrap();
    let mut velocity = ipc.subscriber(&topics::BASE_VELOCITY).unwrap();
    // Locomotion is up once it publishes its estimate; give the stand-up ramp its 1.5 s.
    wait_for(Duration::from_secs(30), || velocity.latest().unwrap())
        .unwrap_or_else(|| panic!("no estimate/base_velocity:\n{}", stack.log_text()));
    std::thread::sleep(Duration::from_secs(2));
    let start = wait_for(Duration::from_secs(5), || truth.latest().unwrap()).unwrap();
    assert_eq!(start.fallen, 0, "fell while standing up");
    let mut teleop = spawn_publish(
        &prefix,
        &[
            "planner/cmd_vel",
            "--rate-hz",
            "20",
            "--json",
            r#"{"vx_m_s": 0.4}"#,
        ],
    );
    std::thread::sleep(Duration::from_secs(5));
    let _ = teleop.kill();
    let _ = teleop.wait();
    let mut fallen = false;
    let mut last = start;
    while let Some(t) = truth.try_recv().unwrap() {
        fallen |= t.fallen != 0;
        last = t;
    }
    let moved = last.position_m[0] - start.position_m[0];
    let dt = (last.header.sim_time_ns - start.header.sim_time_ns) as f64 / 1e9;
    eprintln!("walked {moved:.2} m in {dt:.1} s of simulated time");
    assert!(!fallen, "the robot fell:\n{}", stack.log_text());
    assert!(
        moved > 1.0,
        "walked only {moved} m in 5 s at 0.4 m/s:\n{}",
        stack.log_text()
    );
    drop((truth, velocity, ipc));
    assert!(stack.interrupt().success());
    assert!(leftover_files(&prefix).is_empty());
}
