//! What the locomotion tests that drive the simulated A1 share.

use std::path::Path;

use robot_model::RobotModel;

pub fn a1() -> RobotModel {
    RobotModel::from_urdf_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf"),
    )
    .unwrap()
}

/// The simulation node as the stack runs it (`config/sim/sim.toml`) on an empty floor, and
/// its physics step in seconds.
#[allow(dead_code)] // walk.rs steps the bare physics instead
pub fn sim_on_empty_floor(model: &RobotModel) -> (sim::node::SimNode, f64) {
    let cfg: sim::config::SimConfig = ipc_runtime::config::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/sim/sim.toml"),
    )
    .unwrap();
    let dt = cfg.physics.dt_s;
    (
        sim::node::SimNode::new(model, cfg, sim::scenario::Scenario::empty(), None),
        dt,
    )
}
