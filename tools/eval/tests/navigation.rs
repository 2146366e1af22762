//! A guided walk end to end in-process: the simulated A1 under the model-based controller,
//! the planner on the simulation's scans, the guide choosing goals from scripted tugs, boxes
//! the map does not show. The routes are `eval navigation`'s first ones.

use std::path::Path;

use eval::navigation::{draw_route, load_world, run_route, TugMode, World};
use planner::config::PlannerConfig;

#[test]
fn guided_routes_reach_their_end_without_touching_anything() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let (map, decisions) =
        load_world(&root.join("maps/hallway.yaml")).expect("hallway and its decision points");
    let planner: PlannerConfig =
        ipc_runtime::config::load(&root.join("config/planner.toml")).expect("config/planner.toml");
    let model = eval::force_tolerance::model();
    let world = World {
        model: &model,
        map: &map,
        decisions: &decisions,
        handler_body_m: 0.0,
        planner: &planner,
        trace: false,
        amcl: None,
        tugs: TugMode::Direct,
    };
    let mut turns = 0;
    for seed in [2, 3] {
        let plan = draw_route(&decisions, &map, seed, 3);
        turns += plan
            .steps
            .iter()
            .filter(|(_, c)| *c != occupancy_map::decisions::Choice::Straight)
            .count();
        let r = run_route(&world, plan);
        eprintln!(
            "seed {seed}: {:.1} m in {:.1} s, {} boxes, least clearance {:.3} m {}",
            r.plan.length_m,
            r.time_s,
            r.plan.boxes.len(),
            r.min_clearance_m,
            r.why
        );
        assert!(r.success, "seed {seed}: {}", r.why);
        assert!(!r.collided && !r.fell);
        assert!(r.min_clearance_m > 0.0);
    }
    assert!(turns > 0, "the routes should hold at least one tugged turn");
}
