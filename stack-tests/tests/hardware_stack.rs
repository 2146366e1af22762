//! `config/hardware.toml` runs the stack against the robot double: commands from the stack
//! reach the double's motors after the stand-up ramp; when the command source dies the
//! double sees hold, then damping, within the timeouts; corrupted packets are dropped and
//! counted; NaN commands never go out.
//!
//! `publish robot/low_cmd` stands in for locomotion's output, as any process writing that
//! topic would: the double has no body for the walking controller to balance.

use std::process::Child;
use std::time::{Duration, Instant};

use a1_double::{DoubleConfig, RobotDouble};
use ipc_runtime::{ipc_config, Ipc};
use ipc_types::{motor_mode, topics};
use stack_tests::*;

const STAND: [f32; 12] = [
    -0.1, 0.8, -1.5, 0.1, 0.8, -1.5, -0.1, 1.0, -1.5, 0.1, 1.0, -1.5,
];

/// config/hardware.toml under the supervisor, pointed at `double` on loopback.
fn hardware_stack(
    tag: &str,
    double: &a1_double::DoubleHandle,
    args: &[&str],
) -> (TempDir, String, Stack) {
    hardware_stack_on(tag, double, args, "127.0.0.1:0")
}

/// As [`hardware_stack`], the bridge bound to `local`.
fn hardware_stack_on(
    tag: &str,
    double: &a1_double::DoubleHandle,
    args: &[&str],
    local: &str,
) -> (TempDir, String, Stack) {
    let dir = TempDir::new(tag);
    let prefix = unique_prefix(tag);
    let env = [
        (hardware_a1::config::ROBOT_ADDR_ENV, double.addr.to_string()),
        (hardware_a1::config::LOCAL_ADDR_ENV, local.to_string()),
    ];
    let stack = Stack::start_with(
        &workspace_root().join("config/hardware.toml"),
        &prefix,
        &dir.0,
        &env,
        args,
    );
    (dir, prefix, stack)
}

fn low_cmd_source(prefix: &str, q: &str) -> Child {
    let json = format!(
        r#"{{"q_rad": {q}, "kp_nm_per_rad": [25,25,25,25,25,25,25,25,25,25,25,25], "kd_nm_s_per_rad": [0.6,0.6,0.6,0.6,0.6,0.6,0.6,0.6,0.6,0.6,0.6,0.6], "motor_mode": [10,10,10,10,10,10,10,10,10,10,10,10]}}"#
    );
    spawn_publish(
        prefix,
        &["robot/low_cmd", "--rate-hz", "200", "--json", &json],
    )
}

#[test]
fn the_hardware_stack_drives_the_double_safely() {
    let double = RobotDouble::bind(
        "127.0.0.1:0".parse().unwrap(),
        None,
        DoubleConfig {
            corrupt_every: 50,
            ..Default::default()
        },
    )
    .unwrap()
    .spawn();
    // The test is the command source (see the module doc): locomotion stays out.
    let (_dir, prefix, mut stack) =
        hardware_stack("hwstack", &double, &["--without", "locomotion"]);

    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("test-observer", &config).unwrap();
    let mut state = ipc.subscriber(&topics::LOW_STATE).unwrap();
    let mut health = ipc.subscriber_with_buffer(&topics::HEALTH, 64).unwrap();
    // The double's pose comes back on robot/low_state.
    let s = wait_for(Duration::from_secs(30), || state.latest().unwrap())
        .unwrap_or_else(|| panic!("no robot/low_state:\n{}", stack.log_text()));
    assert!(
        (s.q_rad[2] - a1_double::LYING_POSE[2] as f32).abs() < 0.3,
        "not the double's pose: {:?}",
        s.q_rad
    );

    // The stack's commands reach the motors once the ramp is done.
    let stand = format!("{:?}", STAND.to_vec());
    let mut source = low_cmd_source(&prefix, &stand);
    let reached = wait_for(Duration::from_secs(20), || {
        let o = double.snapshot();
        let c = o.last.clone()?;
        let arrived = (0..12).all(|i| {
            c.motors[i].mode == motor_mode::SERVO && (c.motors[i].q - STAND[i]).abs() < 1e-3
        }) && (c.motors[0].kp - 25.0).abs() < 0.05;
        arrived.then_some(o)
    });
    assert!(
        reached.is_some(),
        "commands never reached the double's motors:\n{}",
        stack.log_text()
    );
    let lying = a1_double::LYING_POSE;
    assert!(
        double
            .snapshot()
            .q
            .iter()
            .zip(&STAND)
            .all(|(q, s)| (q - *s as f64).abs() < 0.1),
        "the double did not stand up from {lying:?}"
    );

    // The command source dies: hold within the watchdog, then damping.
    let _ = source.kill();
    let killed = Instant::now();
    let _ = source.wait();
    let held = wait_for(Duration::from_secs(5), || {
        let o = double.snapshot();
        o.transitions
            .iter()
            .find(|(t, modes, kp)| {
                *t > killed && modes[0] == motor_mode::SERVO && (*kp - 30.0).abs() < 0.05
            })
            .map(|t| t.0)
    })
    .expect("the double never saw the hold");
    let damped = wait_for(Duration::from_secs(5), || {
        let o = double.snapshot();
        o.transitions
            .iter()
            .find(|(t, modes, _)| *t > killed && modes.iter().all(|m| *m == motor_mode::DAMPING))
            .map(|t| t.0)
    })
    .expect("the double never saw damping");
    let hold_after = held - killed;
    let damp_after = damped - killed;
    eprintln!(
        "after the command source died: hold after {hold_after:?}, damping after {damp_after:?}"
    );
    // Watchdog 20 ms and 1 s, plus process exit and 2 ms cycles; generous bounds for a busy machine.
    assert!(
        hold_after < Duration::from_millis(300),
        "hold came after {hold_after:?}"
    );
    assert!(
        damp_after > Duration::from_millis(900) && damp_after < Duration::from_millis(2500),
        "damping after {damp_after:?}"
    );

    // NaN commands are refused: the double never receives a non-finite value. (JSON has no
    // NaN, so `publish` cannot send one: the test does.)
    let mut bad = ipc.publisher(&topics::LOW_CMD).unwrap();
    let mut cmd = ipc_types::LowCmd {
        motor_mode: [motor_mode::SERVO; 12],
        kp_nm_per_rad: [25.0; 12],
        ..Default::default()
    };
    cmd.q_rad = STAND;
    cmd.q_rad[4] = f32::NAN;
    for _ in 0..50 {
        bad.send(cmd).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(200));
    let o = double.snapshot();
    assert_eq!(o.non_finite_commands, 0, "a non-finite value went out");
    assert!(
        o.last.as_ref().unwrap().motors[..12]
            .iter()
            .all(|m| m.mode == motor_mode::DAMPING),
        "NaN commands woke the motors"
    );

    // The bridge counted the corrupted state packets and the refused commands in its health.
    let rejected = wait_for(Duration::from_secs(5), || {
        let mut best = None;
        while let Some(h) = health.try_recv().unwrap() {
            if h.node.as_str() == "hardware-a1" {
                best = Some(h.rejected_inputs);
            }
        }
        best.filter(|r| *r > 50)
    });
    assert!(
        rejected.is_some(),
        "rejections not counted in hardware-a1's health"
    );
    assert!(
        o.bad_commands == 0,
        "the double got {} malformed commands",
        o.bad_commands
    );

    drop((state, health, bad, ipc));
    assert!(stack.interrupt().success(), "{}", stack.log_text());
    assert!(leftover_files(&prefix).is_empty());
}

/// With locomotion itself in the stack: its commands (torque control, kd 0.3, kp 0, once it
/// has stood up) reach the double's motors; after `kill -9` of locomotion the double holds
/// within the watchdog, and the restarted locomotion's commands come back through the ramp.
/// (Hold then damping when the command source stays dead: the test above.)
#[test]
fn locomotion_output_reaches_the_double_and_its_death_is_caught() {
    let double = RobotDouble::bind(
        "127.0.0.1:0".parse().unwrap(),
        None,
        DoubleConfig::default(),
    )
    .unwrap()
    .spawn();
    let (_dir, prefix, mut stack) = hardware_stack("hwloco", &double, &[]);
    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("test-observer", &config).unwrap();
    let mut health = ipc.subscriber_with_buffer(&topics::HEALTH, 128).unwrap();
    // Locomotion's walking commands: every motor in servo mode with kp 0 and kd 0.3.
    let walking = |o: &a1_double::Observed| {
        o.last.as_ref().is_some_and(|c| {
            c.motors[..12]
                .iter()
                .all(|m| m.mode == motor_mode::SERVO && m.kp == 0.0 && (m.kd - 0.3125).abs() < 0.07)
        })
    };
    wait_for(Duration::from_secs(30), || {
        walking(&double.snapshot()).then_some(())
    })
    .unwrap_or_else(|| {
        panic!(
            "locomotion's commands never reached the double:\n{}",
            stack.log_text()
        )
    });
    let pid = wait_for(Duration::from_secs(5), || {
        let mut pid = None;
        while let Some(h) = health.try_recv().unwrap() {
            if h.node.as_str() == "locomotion" {
                pid = Some(h.pid);
            }
        }
        pid
    })
    .unwrap_or_else(|| panic!("no health from locomotion:\n{}", stack.log_text()));
    send_signal(pid, libc::SIGKILL);
    let killed = Instant::now();
    let held = wait_for(Duration::from_secs(5), || {
        double
            .snapshot()
            .transitions
            .iter()
            .find(|(t, modes, kp)| {
                *t > killed && modes[0] == motor_mode::SERVO && (*kp - 30.0).abs() < 0.05
            })
            .map(|t| t.0)
    })
    .expect("no hold after locomotion died");
    // The supervisor restarts locomotion (before the 1 s damping timeout): its commands come
    // back through the gate's ramp.
    let back = wait_for(Duration::from_secs(20), || {
        let o = double.snapshot();
        (o.last_at.is_some_and(|t| t > held) && walking(&o)).then_some(Instant::now())
    })
    .unwrap_or_else(|| {
        panic!(
            "locomotion's commands did not come back:\n{}",
            stack.log_text()
        )
    });
    eprintln!(
        "locomotion killed: hold after {:?}, walking commands again after {:?}",
        held - killed,
        back - killed
    );
    assert!(held - killed < Duration::from_millis(300));
    assert!(
        stack
            .log_text()
            .matches("started service=locomotion")
            .count()
            >= 2,
        "no restart logged"
    );
    drop((health, ipc));
    assert!(stack.interrupt().success(), "{}", stack.log_text());
    assert!(leftover_files(&prefix).is_empty());
}

/// Nobody but the robot speaks for it: well-formed state packets (right length, right CRC)
/// sent to the bridge from another port of the robot's own address (loopback here, as the
/// double runs there) are dropped and counted in the bridge's health, never published on
/// robot/low_state, while the double's keep flowing.
#[test]
fn state_packets_from_anyone_but_the_robot_are_dropped_and_counted() {
    let double = RobotDouble::bind(
        "127.0.0.1:0".parse().unwrap(),
        None,
        DoubleConfig::default(),
    )
    .unwrap()
    .spawn();
    // A port for the bridge that the spoofer can aim at.
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let bridge_addr = format!("127.0.0.1:{port}");
    let (_dir, prefix, mut stack) =
        hardware_stack_on("spoof", &double, &["--without", "locomotion"], &bridge_addr);
    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("spoof-observer", &config).unwrap();
    let mut state = ipc.subscriber_with_buffer(&topics::LOW_STATE, 256).unwrap();
    let mut health = ipc.subscriber_with_buffer(&topics::HEALTH, 64).unwrap();
    wait_for(Duration::from_secs(30), || state.latest().unwrap())
        .unwrap_or_else(|| panic!("no robot/low_state:\n{}", stack.log_text()));

    // The stranger's state: a marked hip angle and a tilt that would latch the safety gate.
    let mut spoofed = hardware_a1::wire::LowState::default();
    spoofed.imu.quaternion_wxyz = [1.0, 0.0, 0.0, 0.0];
    spoofed.imu.rpy = [1.2, 0.0, 0.0];
    spoofed.motors[0].q = 2.5;
    let bytes = spoofed.encode();
    let stranger = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    assert_ne!(stranger.local_addr().unwrap(), double.addr);
    while state.try_recv().unwrap().is_some() {}
    let (mut published, mut marked) = (0, 0);
    let t0 = Instant::now();
    let mut sent = 0;
    while t0.elapsed() < Duration::from_secs(1) {
        if sent < 200 {
            stranger.send_to(&bytes, &bridge_addr).unwrap();
            sent += 1;
        }
        while let Some(s) = state.try_recv().unwrap() {
            published += 1;
            if s.q_rad[0] > 2.0 || s.imu_rpy_rad[0] > 1.0 {
                marked += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(4));
    }
    assert_eq!(marked, 0, "a stranger's state reached robot/low_state");
    assert!(
        published > 200,
        "the robot's own state stopped flowing: {published} in 1 s"
    );
    let counted = wait_for(Duration::from_secs(5), || {
        let mut best = None;
        while let Some(h) = health.try_recv().unwrap() {
            if h.node.as_str() == "hardware-a1" && h.rejected_inputs >= sent {
                best = Some(h.rejected_inputs);
            }
        }
        best
    });
    assert!(
        counted.is_some(),
        "{sent} strangers' packets not counted in hardware-a1's health:\n{}",
        stack.log_text()
    );
    assert!(
        stack.log_text().contains("not the robot: dropped"),
        "the bridge did not say so"
    );
    drop((state, health, ipc));
    assert!(stack.interrupt().success());
    let left = leftover_files(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}");
}
