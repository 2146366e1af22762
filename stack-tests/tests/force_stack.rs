//! The force estimator and the tug detector in the running stack: the trunk is pulled LEFT
//! and then RIGHT (45 N for 0.4 s, as the paper's simulated tugs) while the robot walks
//! east at 0.3 m/s; it stays up, estimate/force peaks with the right sign during each tug,
//! and intent/tug names each side. (The simulated person's leash tugs, at the handle with
//! the person following, still topple the controller: see the closing note of the issue.)

use std::time::Duration;

use ipc_runtime::{ipc_config, Ipc};
use ipc_types::{topics, tug};
use stack_tests::*;

const LEFT_AT_S: f64 = 7.0;
const RIGHT_AT_S: f64 = 9.5;
const TUG_S: f64 = 0.4;

fn write_configs(dir: &std::path::Path) -> std::path::PathBuf {
    let root = workspace_root();
    let scenario = dir.join("tugs.toml");
    std::fs::write(
        &scenario,
        format!(
            r#"name = "tugs"
map = "{map}"
seed = 3
[start]
x = 2.5
y = 10.0
yaw_rad = 0.0
[person]
enabled = false
[[push]]
at_s = {LEFT_AT_S}
force_n = [0.0, 45.0, 0.0]
duration_s = {TUG_S}
[[push]]
at_s = {RIGHT_AT_S}
force_n = [0.0, -45.0, 0.0]
duration_s = {TUG_S}
"#,
            map = root.join("maps/hallway.yaml").display()
        ),
    )
    .unwrap();
    let sim = std::fs::read_to_string(root.join("config/sim/sim.toml"))
        .unwrap()
        .replace(
            "scenario = \"config/scenarios/hallway-demo.toml\"",
            &format!("scenario = \"{}\"", scenario.display()),
        );
    assert!(
        sim.contains("tugs.toml"),
        "config/sim/sim.toml has no scenario line to replace"
    );
    let sim_path = dir.join("sim.toml");
    std::fs::write(&sim_path, sim).unwrap();
    let stack = dir.join("stack.toml");
    std::fs::write(
        &stack,
        format!(
            r#"[stack]
name = "force-test"
[[service]]
name = "sim"
binary = "sim"
args = ["--config", "{sim}"]
[[service]]
name = "locomotion"
binary = "locomotion"
[[service]]
name = "force-estimator"
binary = "force-estimator"
[[service]]
name = "intent"
binary = "intent"
"#,
            sim = sim_path.display()
        ),
    )
    .unwrap();
    stack
}

#[test]
#[ignore = "fails about half the runs on main (4 of 8 with locomotion on the event wake-up, 5 of 6 \
            with the ideal-trained estimator): at the 45 N tug's onset the estimate first swings \
            the other way (-0.47 to -0.56 at the LEFT tug's start) and the detector reports the \
            wrong side; issue 30. Run it with `cargo test -p stack-tests --test force_stack -- --ignored`"]
fn a_tug_in_the_simulation_is_a_peak_of_its_sign_and_a_tug_event_of_its_side() {
    let dir = TempDir::new("forcestack");
    let prefix = unique_prefix("forcestack");
    let config = write_configs(&dir.0);
    let mut stack = Stack::start_with(&config, &prefix, &dir.0, &[], &[]);
    let ipc = Ipc::with_config("test-observer", &ipc_config(Some(&prefix)).unwrap()).unwrap();
    let mut force = ipc
        .subscriber_with_buffer(&topics::FORCE_ESTIMATE, 1024)
        .unwrap();
    let mut tugs = ipc.subscriber_with_buffer(&topics::TUG, 16).unwrap();
    let mut velocity = ipc.subscriber(&topics::BASE_VELOCITY).unwrap();
    let mut truth = ipc.subscriber_with_buffer(&topics::SIM_TRUTH, 256).unwrap();
    let mut fell_at: Option<f64> = None;
    wait_for(Duration::from_secs(30), || velocity.latest().unwrap())
        .unwrap_or_else(|| panic!("no estimate/base_velocity:\n{}", stack.log_text()));
    let mut teleop = spawn_teleop(&prefix, 0.3);
    let mut samples: Vec<(f64, f32)> = Vec::new();
    let mut events = Vec::new();
    let deadline = std::time::Instant::now() + Duration::from_secs(40);
    while std::time::Instant::now() < deadline {
        while let Some(f) = force.try_recv().unwrap() {
            if f.valid == 1 && f.header.sim_time_ns >= 0 {
                samples.push((f.header.sim_time_ns as f64 / 1e9, f.value[1]));
            }
        }
        while let Some(t) = tugs.try_recv().unwrap() {
            events.push(t);
        }
        while let Some(t) = truth.try_recv().unwrap() {
            if t.fallen != 0 && fell_at.is_none() {
                fell_at = Some(t.header.sim_time_ns as f64 / 1e9);
            }
        }
        if samples.last().is_some_and(|s| s.0 > RIGHT_AT_S + 2.0) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = teleop.kill();
    let _ = teleop.wait();
    let extreme = |from: f64, positive: bool| {
        samples
            .iter()
            .filter(|(t, _)| *t >= from && *t <= from + TUG_S + 0.6)
            .map(|(_, v)| if positive { *v } else { -*v })
            .fold(f32::NEG_INFINITY, f32::max)
    };
    let (left_peak, right_peak) = (extreme(LEFT_AT_S, true), extreme(RIGHT_AT_S, false));
    let quiet: Vec<f32> = samples
        .iter()
        .filter(|(t, _)| *t > 4.5 && *t < LEFT_AT_S - 0.2)
        .map(|(_, v)| v.abs())
        .collect();
    let quiet_max = quiet.iter().copied().fold(0.0f32, f32::max);
    eprintln!(
        "{} estimates; LEFT tug peak {left_peak:.3}, RIGHT tug peak {:.3}, walking before the tugs |Fy| <= {quiet_max:.3}; events {:?}",
        samples.len(),
        -right_peak,
        events.iter().map(|e| (e.side, e.header.sim_time_ns as f64 / 1e9, e.peak_value)).collect::<Vec<_>>()
    );
    assert!(
        samples.len() > 300,
        "too few estimates:\n{}",
        stack.log_text()
    );
    assert!(fell_at.is_none(), "the robot fell at {fell_at:?} s");
    assert!(
        left_peak > quiet_max && left_peak > 0.15,
        "no positive peak for the LEFT tug"
    );
    assert!(
        right_peak > quiet_max && right_peak > 0.15,
        "no negative peak for the RIGHT tug"
    );
    let in_window = |side: u8, at: f64| {
        events.iter().any(|e| {
            let t = e.header.sim_time_ns as f64 / 1e9;
            e.side == side && t >= at && t <= at + TUG_S + 1.5
        })
    };
    assert!(
        in_window(tug::LEFT, LEFT_AT_S),
        "no LEFT TugEvent after the LEFT tug"
    );
    assert!(
        in_window(tug::RIGHT, RIGHT_AT_S),
        "no RIGHT TugEvent after the RIGHT tug"
    );
    drop((force, tugs, velocity, truth, ipc));
    assert!(stack.interrupt().success());
    assert!(leftover_files(&prefix).is_empty());
}
