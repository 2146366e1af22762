//! The learned policy's runtime: a forward pass that matches arithmetic done by hand, shape
//! and name errors that say which tensor, and the observation in the policy's joint order.

use std::collections::HashMap;

use ipc_types::{LowState, VelocityCommand};
use neural_net::observation::action_to_low_cmd;
use neural_net::observation::observation;
use neural_net::Mlp;
use neural_net::WeightsError;
use safetensors::tensor::TensorView;
use safetensors::Dtype;

fn file(tensors: &[(&str, Vec<usize>, Vec<f32>)]) -> Vec<u8> {
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .iter()
        .map(|(n, s, v)| {
            (
                n.to_string(),
                s.clone(),
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            )
        })
        .collect();
    let views: HashMap<String, TensorView> = bytes
        .iter()
        .map(|(n, s, b)| {
            (
                n.clone(),
                TensorView::new(Dtype::F32, s.clone(), b).unwrap(),
            )
        })
        .collect();
    safetensors::serialize(views, None).unwrap()
}

#[test]
fn forward_pass_matches_hand_arithmetic() {
    // 2 -> 2 -> 1. Layer 1: W = [[1, -1], [0.5, 2]], b = [0, -1]; ELU; layer 2: [1, 1], b = 0.5.
    let f = file(&[
        ("net.0.weight", vec![2, 2], vec![1.0, -1.0, 0.5, 2.0]),
        ("net.0.bias", vec![2], vec![0.0, -1.0]),
        ("net.2.weight", vec![1, 2], vec![1.0, 1.0]),
        ("net.2.bias", vec![1], vec![0.5]),
    ]);
    let mlp = Mlp::from_safetensors(&f, "net", &[2, 2, 1]).unwrap();
    // x = (1, 2): h = (1 - 2, 0.5 + 4 - 1) = (-1, 3.5); ELU: (e^-1 - 1, 3.5); out = 0.5 + sum.
    let expected = 0.5 + ((-1.0f64).exp() - 1.0) + 3.5;
    let out = mlp.forward(&[1.0, 2.0]);
    assert!(
        (out[0] as f64 - expected).abs() < 1e-6,
        "{} vs {expected}",
        out[0]
    );
    // x = (0, 0): h = (0, -1) -> (0, e^-1 - 1); out = 0.5 + e^-1 - 1.
    let out = mlp.forward(&[0.0, 0.0]);
    assert!((out[0] as f64 - (0.5 + (-1.0f64).exp() - 1.0)).abs() < 1e-6);
}

#[test]
fn wrong_shapes_and_names_are_named() {
    let f = file(&[
        ("actor.0.weight", vec![3, 2], vec![0.0; 6]),
        ("actor.0.bias", vec![3], vec![0.0; 3]),
    ]);
    match Mlp::from_safetensors(&f, "actor", &[2, 4]) {
        Err(WeightsError::Shape {
            name,
            found,
            expected,
        }) => {
            assert_eq!(name, "actor.0.weight");
            assert_eq!((found, expected), (vec![3, 2], vec![4, 2]));
        }
        other => panic!("{other:?}"),
    }
    let e = Mlp::from_safetensors(&f, "critic", &[2, 3])
        .unwrap_err()
        .to_string();
    assert!(e.contains("critic.0.weight"), "{e}");
    assert!(Mlp::from_safetensors(b"not a file", "actor", &[2, 3]).is_err());
}

#[test]
fn observation_layout_and_joint_order() {
    let mut s = LowState::default();
    // Hardware order FR, FL, RR, RL: mark FL's thigh (hardware index 4).
    let default = [0.0f64; 12];
    s.q_rad[4] = 0.7;
    s.dq_rad_s[4] = 2.0;
    s.imu_accel_m_s2 = [0.0, 0.0, 9.8];
    let cmd = VelocityCommand {
        vx_m_s: 0.5,
        vy_m_s: -0.1,
        wz_rad_s: 0.4,
        ..Default::default()
    };
    let mut prev = [0.0f32; 12];
    prev[0] = 0.3;
    let o = observation(
        &s,
        &cmd,
        &default,
        &prev,
        [0.25, 0.0, 0.0],
        [0.0, -0.2, 0.0],
    );
    assert_eq!(&o[0..3], &[1.0, -0.2, 0.1], "command scaled 2, 2, 0.25");
    assert!((o[5] - 2.45).abs() < 1e-6, "acceleration scaled 0.25");
    // In the policy's order FL comes first: its thigh is policy index 1.
    assert!((o[6 + 1] - 0.7).abs() < 1e-6, "{:?}", &o[6..18]);
    assert!((o[18 + 1] - 0.1).abs() < 1e-6, "joint velocity scaled 0.05");
    assert_eq!(o[30], 0.3);
    assert_eq!(o[42], 0.5, "velocity estimate scaled 2");
    assert_eq!(o[46], -0.2);
}

/// A state in the hardware's order (FR, FL, RR, RL) as the robot would read it in the
/// mirrored world: written here apart from the policy's own mirror.
fn mirrored_hardware(s: &LowState) -> LowState {
    let mut m = *s;
    for leg in 0..4 {
        let other = leg ^ 1; // FR <-> FL, RR <-> RL
        for joint in 0..3 {
            let sign = if joint == 0 { -1.0 } else { 1.0 };
            m.q_rad[3 * leg + joint] = sign * s.q_rad[3 * other + joint];
            m.dq_rad_s[3 * leg + joint] = sign * s.dq_rad_s[3 * other + joint];
        }
    }
    m.imu_accel_m_s2[1] = -s.imu_accel_m_s2[1];
    m
}

#[test]
fn the_mirror_of_an_observation_is_the_observation_of_the_mirrored_world() {
    use neural_net::observation::mirror_action;
    use neural_net::observation::mirror_observation;
    let default = [
        -0.1, 0.8, -1.5, 0.1, 0.8, -1.5, -0.1, 1.0, -1.5, 0.1, 1.0, -1.5,
    ];
    let mut s = LowState::default();
    for (i, q0) in default.iter().enumerate() {
        s.q_rad[i] = *q0 as f32 + 0.03 * (i as f32 - 5.0);
        s.dq_rad_s[i] = 0.7 * i as f32 - 3.0;
    }
    s.imu_accel_m_s2 = [0.4, -1.3, 9.6];
    let cmd = VelocityCommand {
        vx_m_s: 0.5,
        vy_m_s: -0.2,
        wz_rad_s: 0.6,
        ..Default::default()
    };
    let mirrored_cmd = VelocityCommand {
        vy_m_s: 0.2,
        wz_rad_s: -0.6,
        ..cmd
    };
    let prev: [f32; 12] = core::array::from_fn(|i| 0.1 * i as f32 - 0.4);
    // The previous action through the PD law, mirrored as targets in hardware order, and
    // back: the action the mirrored robot sent.
    let targets = action_to_low_cmd(&prev, &default).q_rad;
    let as_state = LowState {
        q_rad: targets,
        ..Default::default()
    };
    let mirrored_targets = mirrored_hardware(&as_state).q_rad;
    let mirrored_prev = mirror_action(&prev);
    let back = action_to_low_cmd(&mirrored_prev, &default).q_rad;
    for (a, b) in back.iter().zip(mirrored_targets) {
        assert!(
            (a - b).abs() < 1e-5,
            "{back:?} against {mirrored_targets:?}"
        );
    }

    let o = observation(&s, &cmd, &default, &prev, [0.3, 0.1, 0.0], [0.2, -0.4, 0.1]);
    let in_mirror = observation(
        &mirrored_hardware(&s),
        &mirrored_cmd,
        &default,
        &mirrored_prev,
        [0.3, -0.1, 0.0],
        [0.2, 0.4, 0.1],
    );
    let mirrored = mirror_observation(&o);
    for i in 0..48 {
        assert!(
            (mirrored[i] - in_mirror[i]).abs() < 1e-5,
            "value {i}: {} against {}",
            mirrored[i],
            in_mirror[i]
        );
    }
    assert_eq!(
        mirror_observation(&mirrored),
        o,
        "a mirror twice is the identity"
    );
}

#[test]
fn actions_become_targets_around_the_default_pose() {
    let default = [
        -0.1, 0.8, -1.5, 0.1, 0.8, -1.5, -0.1, 1.0, -1.5, 0.1, 1.0, -1.5,
    ];
    let mut a = [0.0f32; 12];
    a[0] = 1.0; // policy index 0: FL hip
    let c = action_to_low_cmd(&a, &default);
    // FL hip is hardware index 3: default 0.1 + 0.25.
    assert!((c.q_rad[3] - 0.35).abs() < 1e-6, "{:?}", c.q_rad);
    assert!((c.q_rad[0] - (-0.1)).abs() < 1e-6);
    assert_eq!((c.kp_nm_per_rad[5], c.kd_nm_s_per_rad[5]), (20.0, 0.5));
}

#[test]
fn equivalent_action_inverts_the_policys_own_pd_law_and_converts_torques() {
    use neural_net::observation::action_to_low_cmd;
    use neural_net::observation::equivalent_action;
    let q0 = [
        0.0, 0.8, -1.5, 0.0, 0.8, -1.5, 0.0, 1.0, -1.5, 0.0, 1.0, -1.5,
    ];
    let mut s = ipc_types::LowState::default();
    for (i, q) in q0.iter().enumerate() {
        s.q_rad[i] = *q as f32 + 0.05 * i as f32;
        s.dq_rad_s[i] = 3.0 - 0.5 * i as f32;
    }
    // The policy's own command means its own action, whatever the state.
    let a: [f32; 12] = core::array::from_fn(|i| 0.3 * i as f32 - 1.5);
    let back = equivalent_action(&action_to_low_cmd(&a, &q0), &s, &q0);
    for (x, y) in a.iter().zip(back) {
        assert!((x - y).abs() < 1e-4, "{a:?} -> {back:?}");
    }
    // A pure torque at rest in the default pose: tau / Kp 20 / 0.25 rad per unit.
    let rest = ipc_types::LowState {
        q_rad: q0.map(|q| q as f32),
        ..Default::default()
    };
    let mut c = ipc_types::LowCmd::default();
    c.tau_ff_nm[0] = 2.0; // hardware FR hip
    let e = equivalent_action(&c, &rest, &q0);
    let hw = ipc_types::joints::policy_to_hardware(&e);
    assert!((hw[0] - 0.4).abs() < 1e-5, "{hw:?}");
    assert!(hw[1..].iter().all(|v| v.abs() < 1e-5));
}

#[test]
fn the_policy_observes_the_mean_acceleration_since_its_last_step() {
    use locomotion::policy::LearnedPolicy;
    use locomotion::Controller;
    use nalgebra::{DMatrix, DVector};
    use neural_net::observation::action_of_low_cmd;
    // An "actor" whose first action is the observation's forward acceleration (obs[3]).
    let mut w = DMatrix::<f32>::zeros(12, 48);
    w[(0, 3)] = 1.0;
    let actor = Mlp {
        layers: vec![(w, DVector::zeros(12))],
    };
    let estimator = Mlp {
        layers: vec![(DMatrix::zeros(3, 42), DVector::zeros(3))],
    };
    let q0 = [
        0.0, 0.8, -1.5, 0.0, 0.8, -1.5, 0.0, 1.0, -1.5, 0.0, 1.0, -1.5,
    ];
    let mut p = LearnedPolicy::from_networks(actor, estimator, q0);
    let cmd = VelocityCommand::default();
    let mut s = LowState {
        imu_accel_m_s2: [4.0, 0.0, 9.81],
        ..Default::default()
    };
    p.step(&s, &cmd, None, 0.002); // the first state is a policy step at once
                                   // Ten 2 ms states, the accelerometer spiking on one of them (a footfall).
    let mut out = None;
    for k in 0..10 {
        s.imu_accel_m_s2[0] = if k == 4 { 20.0 } else { 0.0 };
        out = Some(p.step(&s, &cmd, None, 0.002));
    }
    let a = action_of_low_cmd(&out.unwrap(), &q0);
    // The mean of the ten is 2.0 m/s^2; the observation scales it by 0.25.
    assert!(
        (a[0] - 0.5).abs() < 1e-4,
        "observed {} (last sample alone: 0)",
        a[0] / 0.25
    );
}
