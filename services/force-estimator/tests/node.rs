//! The force-estimator process's node: the velocity command is held until its timeout, then
//! counts as zero, and a non-finite one is refused.

use std::path::Path;

use force_estimator::{Estimator, ForceCnn, ForceEstimatorNode, DEFAULT_COMMAND_TIMEOUT_MS};
use ipc_types::{LowCmd, LowState, VelocityCommand};

const MS: u64 = 1_000_000;

fn node() -> ForceEstimatorNode {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let bytes = std::fs::read(root.join("config/models/force_estimator.safetensors")).unwrap();
    let model =
        robot_model::RobotModel::from_urdf_file(&root.join("config/robots/a1.urdf")).unwrap();
    let estimator = Estimator::new(
        ForceCnn::from_safetensors(&bytes).unwrap(),
        model.default_pose,
    );
    ForceEstimatorNode::new(estimator, DEFAULT_COMMAND_TIMEOUT_MS * MS)
}

/// States every 2 ms up to `to_ms`; the (time in ms, lateral estimate) of every valid one.
fn run(
    n: &mut ForceEstimatorNode,
    command: Option<VelocityCommand>,
    to_ms: u64,
) -> Vec<(u64, f32)> {
    if let Some(c) = command {
        n.on_command(&c, 2 * MS).unwrap();
    }
    let mut out = Vec::new();
    for t in (2..to_ms).step_by(2) {
        let mut s = LowState::default();
        s.header.sim_time_ns = (t * MS) as i64;
        n.on_low_cmd(&LowCmd::default(), t * MS);
        if let Some(f) = n.on_low_state(&s).unwrap() {
            if f.valid == 1 {
                out.push((t, f.value[1]));
            }
        }
    }
    out
}

#[test]
fn a_command_is_held_until_its_timeout_then_counts_as_zero() {
    let walk = VelocityCommand {
        vx_m_s: 0.5,
        vy_m_s: 0.3,
        wz_rad_s: 1.0,
        ..Default::default()
    };
    let commanded = run(&mut node(), Some(walk), 2_000);
    let silent = run(&mut node(), None, 2_000);
    assert_eq!(commanded.len(), silent.len());
    // The window is 25 states at 50 Hz (0.5 s): past the timeout and one window more, both
    // histories hold a zero command alone.
    let settled_ms = DEFAULT_COMMAND_TIMEOUT_MS + 520;
    let mut differed_before = false;
    for ((t, a), (_, b)) in commanded.iter().zip(&silent) {
        // Until then the commanded history still holds states with the command in them.
        if *t < DEFAULT_COMMAND_TIMEOUT_MS + 400 {
            differed_before |= (a - b).abs() > 1e-6;
        } else if *t >= settled_ms {
            assert_eq!(a, b, "at {t} ms the held command should have timed out");
        }
    }
    assert!(
        differed_before,
        "the held command should reach the estimate"
    );
}

#[test]
fn a_non_finite_command_is_refused() {
    let mut n = node();
    let bad = VelocityCommand {
        vx_m_s: f32::NAN,
        ..Default::default()
    };
    assert!(n.on_command(&bad, 0).is_err());
    assert!(n.on_command(&VelocityCommand::default(), 0).is_ok());
}
