//! The blindfolded walk end to end, shortened: every process of config/sim.toml in real time
//! (but the recorder), on config/scenarios/hallway-short.toml. The simulated person tugs
//! RIGHT at the north-east junction and LEFT at the east junction through the leash; the
//! force estimator must feel both, intent must turn on them, the planner must take the robot
//! past the box in the east corridor, and the demo referee must see it stand at the east end
//! of the main corridor, which ends the stack with exit code 0.

use std::time::Duration;

use stack_tests::*;

#[test]
fn the_shortened_demo_reaches_its_destination_through_the_real_processes() {
    let dir = TempDir::new("demostack");
    let prefix = unique_prefix("demostack");
    let root = workspace_root();
    let sim = std::fs::read_to_string(root.join("config/sim/sim.toml")).unwrap();
    let short = root.join("config/scenarios/hallway-short.toml");
    let sim = sim.replace(
        "scenario = \"config/scenarios/hallway-demo.toml\"",
        &format!("scenario = \"{}\"", short.display()),
    );
    assert!(
        sim.contains("hallway-short"),
        "config/sim/sim.toml: no scenario line"
    );
    let sim_path = dir.write("sim.toml", &sim);
    let loc = std::fs::read_to_string(root.join("config/localisation.toml"))
        .unwrap()
        .replace(
            "initial_pose = [2.5, 10.0, 0.0]",
            "initial_pose = [21.0, 17.0, 0.0]",
        );
    assert!(
        loc.contains("[21.0, 17.0, 0.0]"),
        "config/localisation.toml: no initial_pose"
    );
    let loc_path = dir.write("localisation.toml", &loc);
    let stack = std::fs::read_to_string(root.join("config/sim.toml"))
        .unwrap()
        .replace("config/sim/sim.toml", &sim_path.display().to_string())
        .replace("config/localisation.toml", &loc_path.display().to_string());
    let stack_path = dir.write("stack.toml", &stack);
    let mut stack = Stack::start_with(&stack_path, &prefix, &dir.0, &[], &["--without", "record"]);
    // The walk is about 14 m (35 s walking); the watchdog is for hangs.
    let status = wait_for(Duration::from_secs(240), || {
        stack.child.try_wait().ok().flatten()
    });
    let log = stack.log_text();
    let status = status.unwrap_or_else(|| panic!("the demo did not end in 240 s:\n{log}"));
    let figures = demo_figures(&log).unwrap_or_else(|| panic!("no summary line:\n{log}"));
    let get = |k: &str| {
        figures
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| *v)
            .unwrap_or_else(|| panic!("no {k} in {figures:?}"))
    };
    eprintln!("{figures:?}");
    assert_eq!(get("reached"), 1.0, "did not arrive:\n{log}");
    assert!(
        status.success(),
        "the supervisor's exit is the referee's: {status:?}"
    );
    assert_eq!(get("falls"), 0.0);
    assert_eq!(get("collisions"), 0.0);
    assert_eq!(get("wrong_turns"), 0.0);
    assert_eq!(get("tugs_given"), 2.0, "the person tugs at two junctions");
    assert!(get("tugs_detected") >= 2.0);
    assert!(get("min_clearance_m") > 0.0);
    assert!(
        leftover_files(&prefix).is_empty(),
        "shared memory left behind"
    );
}
