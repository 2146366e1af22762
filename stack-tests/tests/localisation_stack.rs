//! The stack of `config/sim.toml` localises the simulated robot: `localisation/pose` arrives
//! for the scans, tracking, within a few centimetres of the simulation's ground truth.

use std::time::Duration;

use ipc_runtime::{ipc_config, Ipc};
use ipc_types::{pose_status, topics};
use stack_tests::*;

#[test]
fn the_sim_stack_localises_the_robot() {
    let dir = TempDir::new("locstack");
    let prefix = unique_prefix("locstack");
    // Without the recorder: it would write into the repository's recordings/. Without the
    // planner the robot stands, so the pose is compared with the truth at rest.
    let mut stack = Stack::start_with(
        &workspace_root().join("config/sim.toml"),
        &prefix,
        &dir.0,
        &[],
        &["--without", "record,planner"],
    );
    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("test-observer", &config).unwrap();
    let mut pose = ipc.subscriber(&topics::POSE).unwrap();
    let mut truth = ipc.subscriber(&topics::SIM_TRUTH).unwrap();
    let tracking = wait_for(Duration::from_secs(30), || {
        pose.latest()
            .unwrap()
            .filter(|p| p.status == pose_status::TRACKING)
    })
    .unwrap_or_else(|| panic!("no tracking pose:\n{}", stack.log_text()));
    let t = wait_for(Duration::from_secs(5), || truth.latest().unwrap()).expect("sim/truth");
    let err = (tracking.x_m - t.position_m[0]).hypot(tracking.y_m - t.position_m[1]);
    eprintln!(
        "pose ({:.3}, {:.3}) truth ({:.3}, {:.3}): {err:.3} m, {} particles",
        tracking.x_m, tracking.y_m, t.position_m[0], t.position_m[1], tracking.particle_count
    );
    assert!(err < 0.1, "localised {err} m from the truth");
    assert!(tracking.covariance[0] > 0.0 && tracking.covariance[0] < 0.1);

    // A request for global localisation restarts the filter: the pose stops tracking.
    let mut request = ipc.publisher(&topics::INITIAL_POSE).unwrap();
    request
        .send(ipc_types::Pose2D {
            status: pose_status::LOST,
            ..Default::default()
        })
        .unwrap();
    let restarted = wait_for(Duration::from_secs(10), || {
        let mut seen = None;
        while let Some(p) = pose.try_recv().unwrap() {
            if p.status != pose_status::TRACKING {
                seen = Some(p);
            }
        }
        seen
    });
    assert!(
        restarted.is_some(),
        "the global localisation request was not applied:\n{}",
        stack.log_text()
    );
    drop(request);
    drop((pose, truth, ipc));
    assert!(stack.interrupt().success());
    assert!(leftover_files(&prefix).is_empty());
}
