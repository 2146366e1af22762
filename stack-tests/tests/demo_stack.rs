//! The blindfolded walk end to end, shortened: every process of config/sim.toml in real time
//! (but the recorder), on config/scenarios/hallway-short.toml. The simulated person tugs
//! RIGHT at the north-east junction and LEFT at the east junction through the leash; the
//! force estimator must feel both, intent must turn on them, the planner must take the robot
//! past the box in the east corridor, and the demo referee must see it stand at the east end
//! of the main corridor, which ends the stack with exit code 0.

use std::time::Duration;

use stack_tests::*;

/// The shortened walk's stack config in `dir`: config/sim.toml on
/// config/scenarios/hallway-short.toml, localisation started at its start; `viz_args` in
/// place of the live view's arguments when given.
fn short_walk_stack(dir: &TempDir, viz_args: Option<&str>) -> std::path::PathBuf {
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
    let mut stack = std::fs::read_to_string(root.join("config/sim.toml"))
        .unwrap()
        .replace("config/sim/sim.toml", &sim_path.display().to_string())
        .replace("config/localisation.toml", &loc_path.display().to_string());
    if let Some(args) = viz_args {
        let live = "args = [\"--config\", \"config/viz.toml\", \"--operator-leash\"]";
        assert!(stack.contains(live), "config/sim.toml: no live view line");
        stack = stack.replace(live, &format!("args = [{args}]"));
    }
    dir.write("stack.toml", &stack)
}

/// The referee's figures once the stack has ended (it ends when the robot arrives).
fn walk_figures(stack: &mut Stack) -> (std::process::ExitStatus, Vec<(String, f64)>, String) {
    // The walk is about 14 m (35 s walking); the watchdog is for hangs.
    let status = wait_for(Duration::from_secs(240), || {
        stack.child.try_wait().ok().flatten()
    });
    let log = stack.log_text();
    let status = status.unwrap_or_else(|| panic!("the demo did not end in 240 s:\n{log}"));
    let figures = demo_figures(&log).unwrap_or_else(|| panic!("no summary line:\n{log}"));
    eprintln!("{figures:?}");
    (status, figures, log)
}

fn figure(figures: &[(String, f64)], k: &str) -> f64 {
    figures
        .iter()
        .find(|(n, _)| n == k)
        .map(|(_, v)| *v)
        .unwrap_or_else(|| panic!("no {k} in {figures:?}"))
}

#[test]
fn the_shortened_demo_reaches_its_destination_through_the_real_processes() {
    let dir = TempDir::new("demostack");
    let prefix = unique_prefix("demostack");
    let stack_path = short_walk_stack(&dir, None);
    let mut stack = Stack::start_with(&stack_path, &prefix, &dir.0, &[], &["--without", "record"]);
    let (status, figures, log) = walk_figures(&mut stack);
    let get = |k: &str| figure(&figures, k);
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

/// The same walk with the operator's hand on the leash: a client of the live view (a plain
/// WebSocket speaking Foxglove's protocol) tugs RIGHT and then LEFT as the robot nears each
/// junction, a little before the scenario's person would, so the person's script is off
/// from the first tug and every turn is the operator's. About a minute in real time, so not
/// in the test command: `cargo test --workspace --test demo_stack -- --ignored`.
#[test]
#[ignore = "a minute of real time: run with --ignored"]
fn the_operator_steers_the_shortened_demo_from_a_client() {
    use tungstenite::client::IntoClientRequest;
    let dir = TempDir::new("demoop");
    let prefix = unique_prefix("demoop");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let viz =
        format!("\"--config\", \"config/viz.toml\", \"--operator-leash\", \"--port\", \"{port}\"");
    let stack_path = short_walk_stack(&dir, Some(&viz));
    let mut stack = Stack::start_with(&stack_path, &prefix, &dir.0, &[], &["--without", "record"]);
    let root = workspace_root();
    let map = occupancy_map::OccupancyMap::load(&root.join("maps/hallway.yaml")).unwrap();
    let decisions = occupancy_map::decisions::DecisionMap::load(
        &root.join("maps/hallway.decisions.yaml"),
        &map,
    )
    .unwrap();
    // The scenario's turns, tugged 0.3 m further out than its person tugs them.
    let turns: Vec<(f64, f64, f64, &str)> = [(7, "right"), (5, "left")]
        .iter()
        .map(|&(id, side)| {
            let p = decisions.point(id).unwrap();
            (p.x_m, p.y_m, p.radius_m + 0.2, side)
        })
        .collect();
    let mut socket = wait_for(Duration::from_secs(60), || {
        let mut request = format!("ws://127.0.0.1:{port}")
            .into_client_request()
            .unwrap();
        request
            .headers_mut()
            .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        tungstenite::connect(request).ok().map(|(s, _)| s)
    })
    .unwrap_or_else(|| panic!("no live view on {port}:\n{}", stack.log_text()));
    let advertise = serde_json::json!({"op": "advertise", "channels": [{
        "id": 1, "topic": "/operator/tug", "encoding": "json",
        "schemaName": "seeing_eye.OperatorTug"}]});
    socket
        .send(tungstenite::Message::Text(advertise.to_string().into()))
        .unwrap();
    let ipc = ipc_runtime::Ipc::with_config(
        "demo-operator",
        &ipc_runtime::ipc_config(Some(&prefix)).unwrap(),
    )
    .unwrap();
    let mut truth = ipc.subscriber(&ipc_types::topics::SIM_TRUTH).unwrap();
    let mut next = 0;
    let mut sent = Vec::new();
    while next < turns.len() && stack.child.try_wait().ok().flatten().is_none() {
        if let Ok(Some(t)) = truth.latest() {
            let (x, y, within, side) = turns[next];
            if (t.position_m[0] - x).hypot(t.position_m[1] - y) <= within {
                let mut frame = vec![1u8];
                frame.extend_from_slice(&1u32.to_le_bytes());
                frame.extend_from_slice(format!("{{\"side\": \"{side}\"}}").as_bytes());
                socket
                    .send(tungstenite::Message::Binary(frame.into()))
                    .unwrap();
                sent.push((side, t.position_m[0], t.position_m[1], t.tugs_given));
                next += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let (status, figures, log) = walk_figures(&mut stack);
    eprintln!("operator tugs (side, x, y, person's tugs before): {sent:?}");
    let get = |k: &str| figure(&figures, k);
    assert_eq!(
        sent.len(),
        2,
        "the robot never came near both junctions:\n{log}"
    );
    assert!(
        sent.iter().enumerate().all(|(k, s)| s.3 as usize == k),
        "the scenario's person tugged too: {sent:?}"
    );
    assert!(log.contains("the operator has the leash"), "{log}");
    assert_eq!(get("reached"), 1.0, "did not arrive:\n{log}");
    assert!(status.success(), "{status:?}");
    assert_eq!(
        get("tugs_given"),
        2.0,
        "the operator's two tugs, and no other"
    );
    assert_eq!(get("wrong_turns"), 0.0);
    assert_eq!(get("falls"), 0.0);
    assert_eq!(get("collisions"), 0.0);
}
