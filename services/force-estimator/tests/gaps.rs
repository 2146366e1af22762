//! The estimate is of one contiguous history under one controller's gait: a gap in the
//! states or the commands starts the window afresh, and after a controller's replacement the
//! estimate waits for the take-over to settle.

use std::path::Path;

use force_estimator::{Estimator, ForceCnn};
use ipc_types::{LowCmd, LowState, VelocityCommand};

const MS: u64 = 1_000_000;

fn estimator() -> Estimator {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let bytes = std::fs::read(root.join("config/models/force_estimator.safetensors")).unwrap();
    let model =
        robot_model::RobotModel::from_urdf_file(&root.join("config/robots/a1.urdf")).unwrap();
    Estimator::new(
        ForceCnn::from_safetensors(&bytes).unwrap(),
        model.default_pose,
    )
}

/// Feeds states every 2 ms from `from_ms` to `to_ms` (commands with each unless
/// `commands` is false); the (time in ms, valid) of every estimate.
fn feed(e: &mut Estimator, from_ms: u64, to_ms: u64, commands: bool) -> Vec<(u64, bool)> {
    let mut out = Vec::new();
    let mut t = from_ms;
    while t < to_ms {
        let mut s = LowState::default();
        s.header.sim_time_ns = (t * MS) as i64;
        if commands {
            e.on_low_cmd_at(&LowCmd::default(), t * MS);
        }
        if let Some(f) = e.on_low_state(&s, &VelocityCommand::default(), 0.002) {
            out.push((t, f.valid == 1));
        }
        t += 2;
    }
    out
}

fn first_valid(estimates: &[(u64, bool)]) -> Option<u64> {
    estimates.iter().find(|(_, v)| *v).map(|(t, _)| *t)
}

#[test]
fn a_replaced_controller_and_a_paused_stream_start_the_window_afresh() {
    let mut e = estimator();
    // A full window (25 states at 50 Hz) takes 0.5 s; from then on every estimate is valid.
    let start = feed(&mut e, 2, 2000, true);
    let refilled = first_valid(&start).expect("valid once the window is full");
    assert!(
        (480..=520).contains(&refilled),
        "first valid at {refilled} ms"
    );
    assert!(start.iter().filter(|(t, _)| *t > refilled).all(|(_, v)| *v));
    assert_eq!(e.restarts, 0);

    // The controller dies: 300 ms of states without commands (the robot side holds).
    let held = feed(&mut e, 2000, 2300, false);
    assert!(
        held.iter().all(|(_, v)| *v),
        "a hold alone is not a gap in the states"
    );
    // A replacement's commands from 2.3 s: invalid through the refill and the settle (1 s).
    let after = feed(&mut e, 2300, 5000, true);
    assert_eq!(e.restarts, 1);
    let valid_again = first_valid(&after).unwrap();
    assert!(
        (3280..=3320).contains(&valid_again),
        "valid again at {valid_again} ms (commands resumed at 2300, settle 1000)"
    );

    // The states stop for 400 ms (a paused estimator, a paused robot side): the window
    // refills, no settle (the commands did not stop).
    e.settle_after_command_gap_ns = 0;
    let paused = feed(&mut e, 5400, 6500, true);
    assert!(e.restarts >= 2);
    let refill = first_valid(&paused).unwrap();
    assert!((5880..=5920).contains(&refill), "refilled at {refill} ms");
}
