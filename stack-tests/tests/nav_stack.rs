//! The stack of `config/sim.toml` guides on its own: intent sends the robot to the first
//! decision point of the hallway and on (no tug: straight on), the planner steers it past the
//! box in the corridor from the live scan and AMCL's pose, and the robot walks there in real
//! time without falling.

use std::time::Duration;

use ipc_runtime::{ipc_config, Ipc};
use ipc_types::topics;
use stack_tests::*;

#[test]
fn the_sim_stack_walks_the_hallway_to_its_decision_points() {
    let dir = TempDir::new("navstack");
    let prefix = unique_prefix("navstack");
    // No recorder (it writes into recordings/) and no force estimator: no tugs in this walk,
    // and the two cores have enough to do.
    let mut stack = Stack::start_with(
        &workspace_root().join("config/sim.toml"),
        &prefix,
        &dir.0,
        &[],
        &["--without", "record,force-estimator"],
    );
    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("test-observer", &config).unwrap();
    let mut truth = ipc.subscriber_with_buffer(&topics::SIM_TRUTH, 256).unwrap();
    let mut goals = ipc.subscriber_with_buffer(&topics::GOAL, 16).unwrap();
    let mut cmd_vel = ipc.subscriber(&topics::CMD_VEL).unwrap();
    let start = wait_for(Duration::from_secs(30), || truth.latest().unwrap())
        .unwrap_or_else(|| panic!("no sim/truth:\n{}", stack.log_text()));
    // The box stands at x = 8 (config/scenarios/hallway.toml): walking past it to the
    // meeting-room door (decision point 8 at x = 10) needs the planner to go round it.
    let mut seen_points = Vec::new();
    let mut fallen = false;
    let mut moving_commands = 0;
    let reached = wait_for(Duration::from_secs(90), || {
        while let Some(g) = goals.try_recv().unwrap() {
            if seen_points.last() != Some(&g.decision_point_id) {
                seen_points.push(g.decision_point_id);
            }
        }
        if let Some(c) = cmd_vel.latest().unwrap() {
            moving_commands += usize::from(c.vx_m_s > 0.1);
        }
        let mut last = None;
        while let Some(t) = truth.try_recv().unwrap() {
            fallen |= t.fallen != 0;
            last = Some(t);
        }
        if fallen {
            return Some(None);
        }
        last.filter(|t| t.position_m[0] > 9.0).map(Some)
    })
    .flatten();
    assert!(!fallen, "the robot fell:\n{}", stack.log_text());
    let t = reached.unwrap_or_else(|| {
        panic!(
            "did not get past the box to x = 9 m in 90 s (goals to points {seen_points:?}, {moving_commands} forward commands seen):\n{}",
            stack.log_text()
        )
    });
    eprintln!(
        "walked from ({:.2}, {:.2}) to ({:.2}, {:.2}); goals to points {seen_points:?}",
        start.position_m[0], start.position_m[1], t.position_m[0], t.position_m[1]
    );
    assert_eq!(
        seen_points.first(),
        Some(&1),
        "the first goal is the west junction"
    );
    assert!(
        seen_points.contains(&8),
        "then the meeting-room door: {seen_points:?}"
    );
    assert!(
        (t.position_m[1] - 10.0).abs() < 0.8,
        "left the corridor: {t:?}"
    );
    drop((truth, goals, cmd_vel, ipc));
    assert!(stack.interrupt().success());
    assert!(leftover_files(&prefix).is_empty());
}
