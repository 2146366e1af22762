//! The stack of `config/sim.toml` walks: a velocity command on planner/cmd_vel moves the
//! simulated robot forward through locomotion's commands, in real time, without a fall.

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
    let walk = teleop_walk(&stack, 0.4, 5.0);
    eprintln!(
        "walked {:.2} m in {:.1} s of simulated time",
        walk.moved_m, walk.sim_s
    );
    assert!(!walk.fallen, "the robot fell:\n{}", stack.log_text());
    assert!(
        walk.moved_m > 1.0,
        "walked only {} m in 5 s at 0.4 m/s:\n{}",
        walk.moved_m,
        stack.log_text()
    );
    assert!(stack.interrupt().success());
    assert!(leftover_files(&prefix).is_empty());
}
