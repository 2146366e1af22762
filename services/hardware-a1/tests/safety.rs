//! Every safety behaviour of the gate, each on its own: the ramp, the watchdog, clamps,
//! guards, NaN rejection, the tilt cut-off and the dry run.

use hardware_a1::safety::{GateState, JointLimits, Measured, SafetyConfig, SafetyGate};
use ipc_types::{motor_mode, LowCmd};

const DT: f64 = 0.002;

fn limits() -> JointLimits {
    JointLimits {
        lower_rad: [
            -0.8, -1.0, -2.7, -0.8, -1.0, -2.7, -0.8, -1.0, -2.7, -0.8, -1.0, -2.7,
        ],
        upper_rad: [
            0.8, 4.2, -0.9, 0.8, 4.2, -0.9, 0.8, 4.2, -0.9, 0.8, 4.2, -0.9,
        ],
        torque_nm: [33.5; 12],
        stand_pose: [
            0.0, 0.8, -1.5, 0.0, 0.8, -1.5, 0.0, 1.0, -1.5, 0.0, 1.0, -1.5,
        ],
    }
}

fn lying() -> Measured {
    Measured {
        q: [
            0.0, 1.2, -2.7, 0.0, 1.2, -2.7, 0.0, 1.2, -2.7, 0.0, 1.2, -2.7,
        ],
        ..Default::default()
    }
}

fn cmd(q: [f32; 12]) -> LowCmd {
    LowCmd {
        q_rad: q,
        kp_nm_per_rad: [25.0; 12],
        kd_nm_s_per_rad: [0.6; 12],
        motor_mode: [motor_mode::SERVO; 12],
        ..Default::default()
    }
}

const STAND: [f32; 12] = [
    0.0, 0.8, -1.5, 0.0, 0.8, -1.5, 0.0, 1.0, -1.5, 0.0, 1.0, -1.5,
];

#[test]
fn stands_up_in_small_steps_from_the_measured_pose() {
    let mut g = SafetyGate::new(SafetyConfig::default(), limits(), false);
    let m = lying();
    let first = g.output(&m, 0.0, DT);
    // The first target is the measured pose plus at most one step.
    for (i, (out, measured)) in first.iter().zip(&m.q).enumerate() {
        assert!(
            (out.q as f64 - measured).abs() <= 1.0 * DT + 1e-6,
            "joint {i} jumped"
        );
    }
    let mut prev: Vec<f64> = first.iter().map(|c| c.q as f64).collect();
    let mut t = 0.0;
    let mut max_step_per_50ms: f64 = 0.0;
    let mut window_start = prev.clone();
    for k in 1..2000 {
        t += DT;
        let out = g.command_then_output(&cmd(STAND), &m, t);
        let now: Vec<f64> = out.iter().map(|c| c.q as f64).collect();
        if k % 25 == 0 {
            for i in 0..12 {
                max_step_per_50ms = max_step_per_50ms.max((now[i] - window_start[i]).abs());
            }
            window_start = now.clone();
        }
        prev = now;
    }
    assert!(
        max_step_per_50ms <= 0.05 + 1e-6,
        "moved {max_step_per_50ms} rad in 50 ms"
    );
    assert_eq!(g.state(), GateState::Running);
    assert!((prev[2] - (-1.5)).abs() < 1e-6);
}

trait Drive {
    fn command_then_output(
        &mut self,
        c: &LowCmd,
        m: &Measured,
        t: f64,
    ) -> [hardware_a1::wire::MotorCmd; 12];
}

impl Drive for SafetyGate {
    fn command_then_output(
        &mut self,
        c: &LowCmd,
        m: &Measured,
        t: f64,
    ) -> [hardware_a1::wire::MotorCmd; 12] {
        assert!(self.command(c, t));
        self.output(m, t, DT)
    }
}

fn running_gate() -> (SafetyGate, Measured, f64) {
    let mut g = SafetyGate::new(SafetyConfig::default(), limits(), false);
    let m = Measured {
        q: STAND.map(f64::from),
        ..Default::default()
    };
    let mut t = 0.0;
    while g.state() != GateState::Running {
        g.command_then_output(&cmd(STAND), &m, t);
        t += DT;
        assert!(t < 5.0, "never started running");
    }
    (g, m, t)
}

#[test]
fn watchdog_holds_after_20_ms_then_damps() {
    let (mut g, mut m, t0) = running_gate();
    m.q[1] = 0.85; // where the leg is when commands stop
    let mut t = t0;
    let mut hold_at = None;
    let mut damp_at = None;
    while t < t0 + 2.0 {
        t += DT;
        let out = g.output(&m, t, DT);
        match g.state() {
            GateState::Holding if hold_at.is_none() => {
                hold_at = Some(t);
                assert_eq!(out[1].mode, motor_mode::SERVO);
                assert!(
                    (out[1].q - 0.85).abs() < 1e-6,
                    "holds the pose measured at the timeout"
                );
                assert_eq!(out[1].kp, 30.0, "with the safe hold gains");
            }
            GateState::Damping if damp_at.is_none() => {
                damp_at = Some(t);
                assert!(out.iter().all(|o| o.mode == motor_mode::DAMPING));
            }
            _ => {}
        }
    }
    let hold = hold_at.expect("never held") - t0;
    let damp = damp_at.expect("never damped") - t0;
    assert!(hold > 0.018 && hold < 0.026, "held after {hold} s");
    assert!(damp > 0.99 && damp < 1.01, "damped after {damp} s");
    // Commands resume: back through the ramp, not a jump.
    g.command(&cmd(STAND), t);
    g.output(&m, t, DT);
    assert_eq!(g.state(), GateState::Ramping);
}

#[test]
fn targets_are_clamped_to_the_joint_limits() {
    let (mut g, m, t) = running_gate();
    let mut wild = STAND;
    wild[0] = 2.0; // hip limit 0.8
    wild[2] = -0.2; // calf upper limit -0.9
                    // The torque guard would also move these; give the joints room by lowering the gain.
    let mut c = cmd(wild);
    c.kp_nm_per_rad = [5.0; 12];
    // Targets move at the rate limit; after a while they rest on the joint limits.
    let mut out = g.command_then_output(&c, &m, t);
    for k in 1..100 {
        out = g.command_then_output(&c, &m, t + k as f64 * DT);
    }
    assert_eq!(out[0].q, 0.8);
    assert_eq!(out[2].q, -0.9);
    assert!(g.counters.clamped_targets >= 2);
}

#[test]
fn torque_guard_keeps_predicted_torque_within_limits() {
    let (mut g, m, t) = running_gate();
    let mut c = cmd(STAND);
    c.q_rad[1] = 2.0; // 1.2 rad of error at Kp 100: 120 N m asked
    c.kp_nm_per_rad[1] = 100.0;
    c.tau_ff_nm[1] = 10.0;
    // Hold the command until the rate-limited target has moved far from the joint.
    let mut out = g.command_then_output(&c, &m, t);
    for k in 1..60 {
        out = g.command_then_output(&c, &m, t + k as f64 * DT);
    }
    let o = out[1];
    let predicted = o.kp as f64 * (o.q as f64 - m.q[1]) + o.tau as f64;
    assert!(predicted.abs() <= 33.5 + 1e-3, "predicted {predicted} N m");
    assert!(g.counters.torque_guard > 0);
}

#[test]
fn power_guard_scales_down_when_the_sum_is_too_high() {
    let (mut g, mut m, t) = running_gate();
    m.dq = [20.0; 12];
    let mut c = cmd(STAND);
    c.tau_ff_nm = [30.0; 12];
    c.kp_nm_per_rad = [0.0; 12];
    c.kd_nm_s_per_rad = [0.0; 12];
    let out = g.command_then_output(&c, &m, t);
    let power: f64 = out.iter().map(|o| (o.tau as f64 * 20.0).abs()).sum();
    assert!(power <= 800.0 + 1.0, "{power} W");
    assert!(g.counters.power_guard > 0);
}

#[test]
fn non_finite_commands_are_rejected_and_never_sent() {
    let (mut g, m, t) = running_gate();
    let mut bad = cmd(STAND);
    bad.q_rad[5] = f32::NAN;
    assert!(!g.command(&bad, t));
    bad.q_rad[5] = 0.0;
    bad.kd_nm_s_per_rad[3] = f32::INFINITY;
    assert!(!g.command(&bad, t));
    let mut neg = cmd(STAND);
    neg.kp_nm_per_rad[0] = -5.0;
    assert!(!g.command(&neg, t));
    assert_eq!(g.counters.rejected_commands, 3);
    let out = g.output(&m, t, DT);
    assert!(out
        .iter()
        .all(|o| [o.q, o.dq, o.kp, o.kd, o.tau].iter().all(|v| v.is_finite())));
}

#[test]
fn tilt_beyond_the_limit_damps_and_latches() {
    let (mut g, mut m, mut t) = running_gate();
    m.roll = 0.9;
    let out = g.command_then_output(&cmd(STAND), &m, t);
    assert!(out.iter().all(|o| o.mode == motor_mode::DAMPING));
    assert_eq!(g.state(), GateState::TiltLatched);
    m.roll = 0.0;
    t += DT;
    let out = g.command_then_output(&cmd(STAND), &m, t);
    assert!(
        out.iter().all(|o| o.mode == motor_mode::DAMPING),
        "must stay latched"
    );
}

#[test]
fn dry_run_sends_damping_only() {
    let mut g = SafetyGate::new(SafetyConfig::default(), limits(), true);
    let m = lying();
    for k in 0..100 {
        let out = g.command_then_output(&cmd(STAND), &m, k as f64 * DT);
        assert!(out
            .iter()
            .all(|o| o.mode == motor_mode::DAMPING && o.kp == 0.0));
    }
    assert_eq!(g.state(), GateState::DryRun);
}

#[test]
fn a_jump_in_the_targets_while_running_is_rate_limited() {
    let (mut g, m, t) = running_gate();
    let mut jump = cmd(STAND);
    jump.q_rad[1] = 2.3; // 1.5 rad away from where the running targets are
    jump.kp_nm_per_rad = [5.0; 12]; // keep the torque guard out of it
    let out = g.command_then_output(&jump, &m, t);
    assert!(
        (out[1].q as f64 - 0.8).abs() <= 30.0 * DT + 1e-6,
        "target jumped to {}",
        out[1].q
    );
    // It gets there, at the rate limit.
    let mut tt = t;
    for _ in 0..60 {
        tt += DT;
        g.command_then_output(&jump, &m, tt);
    }
    let out = g.command_then_output(&jump, &m, tt + DT);
    assert!((out[1].q - 2.3).abs() < 1e-3, "{}", out[1].q);
}
