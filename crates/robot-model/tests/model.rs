//! The robot model must agree with the A1's published geometry, load the public A1
//! description unchanged, give Jacobians that match the kinematics they differentiate,
//! and refuse broken descriptions with the file and the element named.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use robot_model::{RobotModel, RobotModelError};

fn ours() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf")
}

#[test]
fn our_a1_has_the_published_masses_and_geometry() {
    let m = RobotModel::from_urdf_file(&ours()).unwrap();
    assert_eq!(m.bodies.len(), 13);
    assert!(
        (m.total_mass_kg() - 12.453).abs() < 1e-6,
        "{}",
        m.total_mass_kg()
    );
    let names: Vec<&str> = m.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        &names[..4],
        &[
            "FR_hip_joint",
            "FR_thigh_joint",
            "FR_calf_joint",
            "FL_hip_joint"
        ]
    );
    // At q = 0 the legs hang straight down: hip offset + thigh offset + 0.4 m of leg.
    let fr = m.foot_position(0, [0.0; 3]);
    assert!(
        (fr - Vector3::new(0.183, -0.132, -0.4)).norm() < 1e-9,
        "{fr}"
    );
    let rl = m.foot_position(3, [0.0; 3]);
    assert!(
        (rl - Vector3::new(-0.183, 0.132, -0.4)).norm() < 1e-9,
        "{rl}"
    );
    // Positive thigh angle swings the foot backward (axis +y, right-handed).
    let swung = m.foot_position(0, [0.0, 0.5, 0.0]);
    assert!(
        swung.x < 0.183 && (swung.x - (0.183 - 0.4 * 0.5f64.sin())).abs() < 1e-9,
        "{swung}"
    );
    // The default pose stands the trunk about 0.30 m up (paper).
    let q = m.default_pose;
    let z = m.foot_position(0, [q[0], q[1], q[2]]).z - m.feet[0].radius_m;
    assert!((-z - 0.31).abs() < 0.02, "standing height {}", -z);
    assert_eq!(m.joints[1].effort_nm, 33.5);
}

#[test]
fn loads_the_public_a1_description_unchanged() {
    let Some(public_a1) = shared_data::file_or_skip(
        "robots/legged_gym_a1.urdf",
        "loads_the_public_a1_description_unchanged",
    ) else {
        return;
    };
    let m = RobotModel::from_urdf_file(&public_a1).unwrap();
    assert_eq!(m.bodies.len(), 13, "fixed links merged");
    // The public description's trunk is 4.713 kg plus the 1 g IMU and the base placeholder.
    assert!(
        (m.total_mass_kg() - 12.454).abs() < 0.01,
        "{}",
        m.total_mass_kg()
    );
    assert_eq!(m.joints[0].effort_nm, 20.0);
    assert_eq!(m.joints[2].effort_nm, 55.0);
    assert!((m.feet[0].radius_m - 0.02).abs() < 1e-12);
    let ours = RobotModel::from_urdf_file(&ours()).unwrap();
    for leg in 0..4 {
        let q = [0.1, 0.9, -1.6];
        let d = (m.foot_position(leg, q) - ours.foot_position(leg, q)).norm();
        assert!(d < 0.004, "leg {leg}: descriptions disagree by {d} m");
    }
}

#[test]
fn jacobian_matches_finite_differences() {
    let m = RobotModel::from_urdf_file(&ours()).unwrap();
    let h = 1e-6;
    for leg in 0..4 {
        for q in [[0.0, 0.8, -1.5], [0.3, -0.2, -2.0], [-0.5, 1.4, -1.0]] {
            let jac = m.foot_jacobian(leg, q);
            for i in 0..3 {
                let mut qp = q;
                let mut qm = q;
                qp[i] += h;
                qm[i] -= h;
                let fd = (m.foot_position(leg, qp) - m.foot_position(leg, qm)) / (2.0 * h);
                assert!(
                    (jac.column(i) - fd).norm() < 1e-6,
                    "leg {leg} q {q:?} column {i}"
                );
            }
        }
    }
}

#[test]
fn body_poses_agree_with_foot_kinematics() {
    let m = RobotModel::from_urdf_file(&ours()).unwrap();
    let q = m.default_pose;
    let poses = m.body_poses(&q);
    for leg in 0..4 {
        let f = m.feet[leg];
        let via_bodies = poses[f.body] * nalgebra::Point3::from(f.offset);
        let direct = m.foot_position(leg, [q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]]);
        assert!((via_bodies.coords - direct).norm() < 1e-12);
    }
}

fn broken(edit: impl Fn(String) -> String) -> RobotModelError {
    let text = edit(std::fs::read_to_string(ours()).unwrap());
    RobotModel::from_urdf_str(&text, Path::new("robots/broken.urdf")).unwrap_err()
}

#[test]
fn broken_descriptions_name_file_and_element() {
    let e = broken(|t| t.replace("FL_thigh_joint", "FL_upper_joint")).to_string();
    assert!(
        e.contains("robots/broken.urdf") && e.contains("FL_thigh_joint"),
        "{e}"
    );

    let e =
        broken(|t| t.replacen("<mass value=\"0.166\"/>", "<mass value=\"-1\"/>", 1)).to_string();
    assert!(
        e.contains("robots/broken.urdf") && e.contains("FR_calf"),
        "{e}"
    );

    let e = broken(|t| {
        t.replacen(
            "lower=\"-2.697\" upper=\"-0.916\"",
            "lower=\"-0.9\" upper=\"-2.6\"",
            1,
        )
    })
    .to_string();
    assert!(e.contains("FR_calf_joint") && e.contains("limit"), "{e}");

    let e = broken(|t| t.replacen("effort=\"33.5\"", "effort=\"0\"", 1)).to_string();
    assert!(e.contains("FR_hip_joint") && e.contains("effort"), "{e}");

    let e = broken(|t| t.replace("</robot>", "")).to_string();
    assert!(
        e.contains("robots/broken.urdf") && e.contains("not a valid URDF"),
        "{e}"
    );

    let e = broken(|t| t.replacen("type=\"revolute\"", "type=\"prismatic\"", 1)).to_string();
    assert!(e.contains("FR_hip_joint") && e.contains("Prismatic"), "{e}");

    let e = RobotModel::from_urdf_file(Path::new("/nonexistent/a1.urdf"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/a1.urdf"), "{e}");
}
