//! The message layouts are the wire contract between processes built at different times.
//! These tests protect it: schemas match the structs' real layout, no byte is padding, decoding
//! through a schema gives back the values written through the struct, and a layout cannot
//! change without a new version in its type name.

#![allow(clippy::field_reassign_with_default)] // tests set one field at a time, on purpose

use core::mem::offset_of;

use ipc_types::schema::{FieldKind, Schema};
use ipc_types::*;
use serde_json::{json, Value};

/// Every field of the struct, by name: the schema must list exactly these, at these offsets.
macro_rules! check_offsets {
    ($t:ty: $($field:ident),* $(,)?) => {{
        let schema = <$t as Layout>::SCHEMA;
        let expected: &[(&str, usize)] = &[$((stringify!($field), offset_of!($t, $field))),*];
        let listed: Vec<(&str, usize)> = schema.fields.iter().map(|f| (f.name, f.offset)).collect();
        assert_eq!(listed, expected, "{} schema disagrees with its struct", schema.name);
        assert_eq!(schema.size, core::mem::size_of::<$t>());
        assert_eq!(schema.align, core::mem::align_of::<$t>());
    }};
}

#[test]
fn schemas_match_struct_offsets() {
    check_offsets!(Header: stamp_ns, sim_time_ns, wall_time_ns, seq, publisher_id, flags);
    check_offsets!(LowState: header, tick_us, fault_flags, imu_quat_wxyz, imu_gyro_rad_s, imu_accel_m_s2,
        imu_rpy_rad, q_rad, dq_rad_s, tau_est_nm, foot_force_n, motor_temperature_c);
    check_offsets!(LowCmd: header, q_rad, dq_rad_s, kp_nm_per_rad, kd_nm_s_per_rad, tau_ff_nm, state_seq,
        state_stamp_ns, motor_mode, reserved);
    check_offsets!(LidarScan: header, angle_min_rad, angle_increment_rad, range_min_m, range_max_m,
        scan_duration_s, count, ranges_m);
    check_offsets!(SimTruth: header, position_m, orientation_wxyz, linear_velocity_world_m_s,
        angular_velocity_body_rad_s, external_force_world_n, foot_contact, fallen, touching_world,
        person_present, reserved, tugs_given, reserved2, person_position_m);
    check_offsets!(BaseVelocity: header, velocity_body_m_s, std_m_s, source, reserved);
    check_offsets!(ForceEstimate: header, value, valid, frame, standing, command_steady, standing_force_n);
    check_offsets!(Pose2D: header, x_m, y_m, yaw_rad, covariance, particle_count, status, reserved);
    check_offsets!(Path2D: header, count, goal_id, length_m, reserved, x_m, y_m);
    check_offsets!(ParticleCloud: header, count, total, x_m, y_m, yaw_rad, weight);
    check_offsets!(OperatorCommand: header, kind, reserved, tug_force_n, tug_duration_s, vx_m_s,
        vy_m_s, wz_rad_s);
    check_offsets!(NavGoal: header, x_m, y_m, yaw_rad, tolerance_m, goal_id, decision_point_id, kind, reserved);
    check_offsets!(VelocityCommand: header, vx_m_s, vy_m_s, wz_rad_s, reserved);
    check_offsets!(TugEvent: header, side, disposition, source, reserved, peak_value, peak_stamp_ns,
        decision_point_id, reserved2);
    check_offsets!(CueEvent: header, cue, disposition, standing, reserved, peak_value, stamp_confirmed_ns,
        speed_scale, reserved2);
    check_offsets!(Health: header, node, pid, state, reserved, loop_rate_hz, target_rate_hz, iterations,
        overruns, errors, rejected_inputs, last_error);
}

#[test]
fn no_message_has_padding() {
    for schema in ALL_SCHEMAS.iter().copied().chain([Header::SCHEMA]) {
        let mut next = 0;
        for f in schema.fields {
            assert_eq!(
                f.offset, next,
                "{}: padding before `{}`",
                schema.name, f.name
            );
            next = f.offset + f.byte_len();
        }
        assert_eq!(next, schema.size, "{}: padding at the end", schema.name);
    }
}

#[test]
fn type_names_are_versioned_and_unique() {
    let mut seen = std::collections::HashSet::new();
    for s in ALL_SCHEMAS {
        assert!(s.type_name.starts_with("seeing_eye::"), "{}", s.type_name);
        let (_, version) = s.type_name.rsplit_once(".v").expect("a .vN suffix");
        assert!(version.parse::<u32>().is_ok(), "{}", s.type_name);
        assert!(seen.insert(s.type_name), "duplicate {}", s.type_name);
        // The name iceoryx2 sees is the one in the schema.
        assert_eq!(
            schema_by_type_name(s.type_name).map(|x| x.name),
            Some(s.name)
        );
    }
}

fn fingerprint(schema: &Schema) -> u64 {
    // FNV-1a over every field's name, kind, offset and count.
    let mut h: u64 = 0xcbf29ce484222325;
    let mut eat = |s: &str| {
        for b in s.bytes().chain([0u8]) {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
    };
    eat(&schema.size.to_string());
    for f in schema.fields {
        let kind = match f.kind {
            FieldKind::Struct(inner) => {
                format!("struct:{}:{:x}", inner.type_name, fingerprint(inner))
            }
            k => k.type_label(),
        };
        eat(&format!(
            "{}:{}:{}:{}:{}",
            f.name, kind, f.offset, f.count, f.unit
        ));
    }
    h
}

/// A layout change must come with a new version in the type name: update this table only
/// together with the `.vN` suffix.
#[test]
fn layout_is_frozen() {
    let frozen: &[(&str, u64)] = &[
        ("seeing_eye::LowState.v2", 0x3af5bc9d85d4f0ed),
        ("seeing_eye::LowCmd.v3", 0xde99ae5321745ba6),
        ("seeing_eye::LidarScan.v2", 0x1d5a04ad13f910da),
        ("seeing_eye::SimTruth.v3", 0x696080c89f2c68e7),
        ("seeing_eye::BaseVelocity.v2", 0x833b67772f96c5ed),
        ("seeing_eye::ForceEstimate.v3", 0x77c4af5cb6e58dd3),
        ("seeing_eye::Pose2D.v2", 0x2afd4ab433c4c7a0),
        ("seeing_eye::NavGoal.v2", 0xb959053987bf39bd),
        ("seeing_eye::VelocityCommand.v2", 0x721f05e5a1662f96),
        ("seeing_eye::TugEvent.v2", 0xbee373005636616),
        ("seeing_eye::CueEvent.v1", 0x4b44d622abf0184b),
        ("seeing_eye::Health.v2", 0x67f5d140b2087e8f),
        ("seeing_eye::Path2D.v1", 0x8e6f767e23f440e1),
        ("seeing_eye::ParticleCloud.v1", 0xbc130d58c3fb08da),
        ("seeing_eye::OperatorCommand.v1", 0x4f19031399056dc3),
    ];
    let mut report = String::new();
    for s in ALL_SCHEMAS {
        let fp = fingerprint(s);
        let want = frozen
            .iter()
            .find(|(n, _)| *n == s.type_name)
            .map(|(_, f)| *f);
        if want != Some(fp) {
            report.push_str(&format!("        (\"{}\", {:#x}),\n", s.type_name, fp));
        }
    }
    assert!(
        report.is_empty(),
        "layouts changed; bump the version and freeze:\n{report}"
    );
}

#[test]
fn decoding_through_the_schema_gives_the_struct_values() {
    let mut m = LowState::default();
    m.header.seq = 41;
    m.header.sim_time_ns = -1;
    m.header.publisher_id = 1234 << 8 | 3;
    m.tick_us = 99;
    m.imu_quat_wxyz = [1.0, 0.0, 0.0, 0.0];
    m.q_rad[4] = 0.8;
    m.foot_force_n[3] = 42.5;
    m.motor_temperature_c[11] = -7;
    let v = LowState::SCHEMA.decode(m.as_bytes()).unwrap();
    assert_eq!(v["header"]["seq"], json!(41));
    assert_eq!(v["header"]["sim_time_ns"], json!(-1));
    assert_eq!(m.header.publisher_pid(), 1234);
    assert_eq!(v["tick_us"], json!(99));
    assert_eq!(v["imu_quat_wxyz"], json!([1.0, 0.0, 0.0, 0.0]));
    assert!((v["q_rad"][4].as_f64().unwrap() - 0.8).abs() < 1e-6);
    assert_eq!(v["q_rad"].as_array().unwrap().len(), 12);
    assert_eq!(v["foot_force_n"][3], json!(42.5));
    assert_eq!(v["motor_temperature_c"][11], json!(-7));

    let mut h = Health::default();
    h.node = FixedStr::new("locomotion");
    h.state = HealthState::Degraded as u8;
    h.last_error = FixedStr::new("force estimator silent");
    let v = Health::SCHEMA.decode(h.as_bytes()).unwrap();
    assert_eq!(v["node"], json!("locomotion"));
    assert_eq!(v["state"], json!(2));
    assert_eq!(v["last_error"], json!("force estimator silent"));
}

#[test]
fn non_finite_floats_decode_as_null() {
    let mut c = VelocityCommand::default();
    c.vx_m_s = f32::NAN;
    c.wz_rad_s = f32::INFINITY;
    let v = VelocityCommand::SCHEMA.decode(c.as_bytes()).unwrap();
    assert_eq!(v["vx_m_s"], Value::Null);
    assert_eq!(v["wz_rad_s"], Value::Null);
}

#[test]
fn json_encodes_into_the_struct() {
    let mut bytes = vec![0u8; VelocityCommand::SCHEMA.size];
    VelocityCommand::SCHEMA
        .encode(
            &json!({"vx_m_s": 0.5, "wz_rad_s": -0.25, "header": {"seq": 9}}),
            &mut bytes,
        )
        .unwrap();
    let c = VelocityCommand::from_bytes(&bytes).unwrap();
    assert_eq!(
        (c.vx_m_s, c.vy_m_s, c.wz_rad_s, c.header.seq),
        (0.5, 0.0, -0.25, 9)
    );

    let mut bytes = vec![0u8; LowCmd::SCHEMA.size];
    let err = LowCmd::SCHEMA
        .encode(&json!({"q_rad": [1.0, 2.0]}), &mut bytes)
        .unwrap_err();
    assert!(
        err.to_string().contains("q_rad") && err.to_string().contains("12"),
        "{err}"
    );
    let err = LowCmd::SCHEMA
        .encode(&json!({"kp": 20}), &mut bytes)
        .unwrap_err();
    assert!(err.to_string().contains("unknown field `kp`"), "{err}");
    let err = LowCmd::SCHEMA
        .encode(
            &json!({"motor_mode": [300,0,0,0,0,0,0,0,0,0,0,0]}),
            &mut bytes,
        )
        .unwrap_err();
    assert!(err.to_string().contains("out of range"), "{err}");
}

#[test]
fn wrong_sized_payloads_are_rejected() {
    assert!(LowState::SCHEMA.decode(&[0u8; 10]).is_err());
    assert!(LowState::from_bytes(&[0u8; 265]).is_err());
}

#[test]
fn every_topic_has_a_known_schema_and_unique_name() {
    let mut names = std::collections::HashSet::new();
    for t in topics::all() {
        assert!(names.insert(t.name));
        assert!(schema_by_type_name(t.schema.type_name).is_some());
        assert_eq!(
            topics::by_name(t.name).unwrap().schema.type_name,
            t.schema.type_name
        );
        assert!(
            t.qos.max_publishers >= 2,
            "{}: room for a restart beside a stale publisher",
            t.name
        );
    }
    assert!(topics::by_name("robot/nothing").is_none());
}

#[test]
fn visitor_finds_the_rust_type_of_every_schema() {
    struct SizeOf;
    impl MessageVisitor for SizeOf {
        type Output = (usize, &'static str);
        fn visit<M: Message>(self) -> Self::Output {
            (core::mem::size_of::<M>(), M::SCHEMA.name)
        }
    }
    for s in ALL_SCHEMAS {
        assert_eq!(visit_type_name(s.type_name, SizeOf), Some((s.size, s.name)));
    }
    assert_eq!(visit_type_name("other::Type.v1", SizeOf), None);
}

#[test]
fn joint_order_conversion() {
    use ipc_types::joints::*;
    let hw: [usize; 12] = core::array::from_fn(|i| i);
    let policy = hardware_to_policy(&hw);
    // The policy's first leg is FL, which the hardware keeps at leg 1.
    assert_eq!(&policy[0..3], &[3, 4, 5]);
    assert_eq!(&policy[3..6], &[0, 1, 2]);
    assert_eq!(&policy[6..9], &[9, 10, 11]);
    assert_eq!(policy_to_hardware(&policy), hw);
    assert_eq!(index(Leg::RearLeft, 2), 11);
    assert_eq!(joint_name(4), "FL_thigh");
}

#[test]
fn fixed_str_truncates_on_char_boundaries() {
    let s = FixedStr::<8>::new("héllo wörld");
    assert!(s.as_str().len() <= 7);
    assert!("héllo wörld".starts_with(s.as_str()));
}

#[test]
fn the_robot_clock_is_the_simulations_where_there_is_one() {
    let mut h = ipc_types::Header {
        stamp_ns: 5_000,
        sim_time_ns: 2_000_000,
        ..Default::default()
    };
    assert_eq!(h.robot_time_ns(), 2_000_000);
    h.sim_time_ns = -1;
    assert_eq!(h.robot_time_ns(), 5_000);
    h.sim_time_ns = 0;
    assert_eq!(h.robot_time_ns(), 5_000);
}

/// Every message declared in the source is in the one list (`for_each_message!`), so none
/// escapes the layout tests above, the recorder or the generic tools: the list and the
/// declarations are compared here, the declarations read from the source text.
#[test]
fn every_declared_message_is_in_the_one_list() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut declared = Vec::new();
    let mut files = Vec::new();
    let mut folders = vec![dir.clone()];
    while let Some(folder) = folders.pop() {
        for entry in std::fs::read_dir(&folder).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                folders.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                files.push(path);
            }
        }
    }
    for path in files {
        let text = std::fs::read_to_string(&path).unwrap();
        for line in text.lines() {
            let line = line.trim();
            if let Some(rest) = line.strip_prefix("pub struct ") {
                if let Some((name, tail)) = rest.split_once(' ') {
                    if tail.starts_with("as \"") && name != "Header" {
                        declared.push(name.to_string());
                    }
                }
            }
        }
    }
    declared.sort();
    let mut listed: Vec<String> = ALL_SCHEMAS.iter().map(|s| s.name.to_string()).collect();
    listed.sort();
    assert!(
        declared.len() >= 11,
        "found only {declared:?} in {}",
        dir.display()
    );
    assert_eq!(
        declared, listed,
        "declared messages against for_each_message!"
    );
}

#[test]
fn a_long_path_is_thinned_to_capacity_keeping_its_ends() {
    let points: Vec<(f64, f64)> = (0..1000).map(|i| (i as f64 * 0.05, 1.0)).collect();
    let m = Path2D::from_points(&points, 7);
    assert_eq!(m.count as usize, PATH_MAX_POINTS);
    let got: Vec<(f32, f32)> = m.points().collect();
    assert_eq!(got[0], (0.0, 1.0));
    assert_eq!(got[PATH_MAX_POINTS - 1], (999.0 * 0.05, 1.0));
    // Evenly: no step more than twice another.
    let steps: Vec<f32> = got.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let (lo, hi) = steps
        .iter()
        .fold((f32::MAX, 0.0f32), |(a, b), &s| (a.min(s), b.max(s)));
    assert!(hi <= 2.0 * lo + 1e-3, "steps {lo}..{hi}");
    assert!((m.length_m - 999.0 * 0.05).abs() < 1e-3);
    assert_eq!(m.goal_id, 7);

    let short = Path2D::from_points(&[(0.0, 0.0), (f64::NAN, 1.0), (1.0, 0.0)], 1);
    assert_eq!(short.points().collect::<Vec<_>>(), [(0.0, 0.0), (1.0, 0.0)]);
    let mut lying = short;
    lying.count = u32::MAX;
    assert_eq!(lying.points().count(), PATH_MAX_POINTS);
}
