//! The localisation process's node: odometry between scans from the newest velocity and yaw
//! rate, and what it refuses.

use ipc_types::{pose_status, BaseVelocity, LidarScan, LowState, Pose2D};
use localisation::node::{LocalisationNode, Restart, MAX_ODOMETRY_STEP_S};
use localisation::{Amcl, AmclConfig};
use occupancy_map::OccupancyMap;

fn room() -> OccupancyMap {
    let mut rows = vec!["#".repeat(100)];
    rows.extend((0..58).map(|_| format!("#{}#", ".".repeat(98))));
    rows.push("#".repeat(100));
    let refs: Vec<&str> = rows.iter().map(String::as_str).collect();
    OccupancyMap::from_rows(&refs, 0.05, [0.0, 0.0, 0.0])
}

/// A scan with no returns at robot time `t_s`: the filter only dead-reckons.
fn empty_scan(t_s: f64) -> LidarScan {
    let mut s = LidarScan::default();
    s.header.sim_time_ns = (t_s * 1e9) as i64;
    s
}

fn node() -> LocalisationNode {
    let mut n = LocalisationNode::new(Amcl::new(room(), AmclConfig::default()));
    n.amcl.init_pose(1.0, 1.5, 0.0);
    n
}

/// The particles' mean x after scans at `times_s` (an empty scan gives no estimate to
/// publish: the cloud is what moved).
fn x_after(n: &mut LocalisationNode, times_s: &[f64]) -> f64 {
    for &t in times_s {
        n.on_scan(&empty_scan(t));
    }
    let p = n.amcl.particles();
    p.iter().map(|q| q.x).sum::<f64>() / p.len() as f64
}

#[test]
fn it_dead_reckons_the_newest_velocity_between_scans() {
    let mut n = node();
    let v = BaseVelocity {
        velocity_body_m_s: [0.5, 0.0, 0.0],
        ..Default::default()
    };
    n.on_base_velocity(&v).unwrap();
    let times: Vec<f64> = (1..=21).map(|k| k as f64 * 0.1).collect();
    let x = x_after(&mut n, &times);
    // 2 s at 0.5 m/s from x = 1.0 (the motion model's noise is centimetres).
    assert!((x - 2.0).abs() < 0.15, "x = {x}");

    // A silence longer than the cap counts as the cap, not as the whole gap.
    let x = x_after(&mut n, &[2.1 + 3.0]);
    let expected = 2.0 + 0.5 * MAX_ODOMETRY_STEP_S;
    assert!((x - expected).abs() < 0.15, "x = {x}, expected {expected}");
}

#[test]
fn non_finite_inputs_are_refused_and_the_last_good_ones_kept() {
    let mut n = node();
    let good = BaseVelocity {
        velocity_body_m_s: [0.5, 0.0, 0.0],
        ..Default::default()
    };
    n.on_base_velocity(&good).unwrap();
    let mut bad = good;
    bad.velocity_body_m_s[0] = f32::NAN;
    assert!(n.on_base_velocity(&bad).is_err());
    let mut s = LowState::default();
    s.imu_gyro_rad_s[2] = f32::NAN;
    n.on_low_state(&s);
    let times: Vec<f64> = (1..=11).map(|k| k as f64 * 0.1).collect();
    let x = x_after(&mut n, &times);
    assert!((x - 1.5).abs() < 0.15, "the 0.5 m/s kept: x = {x}");

    let mut request = Pose2D {
        x_m: f64::NAN,
        ..Default::default()
    };
    assert!(n.on_initial_pose(&request).is_err());
    request.status = pose_status::LOST;
    assert_eq!(n.on_initial_pose(&request), Ok(Restart::Global));
}

#[test]
fn the_particle_cloud_samples_the_whole_filter() {
    let mut n = LocalisationNode::new(Amcl::new(room(), AmclConfig::default()));
    // Globally: far more particles than the message holds, spread over the room.
    n.amcl.init_global();
    let total = n.amcl.particles().len();
    assert!(total > ipc_types::PARTICLE_CLOUD_MAX);
    let cloud = n.particle_cloud();
    assert_eq!(cloud.total as usize, total);
    assert_eq!(cloud.count as usize, ipc_types::PARTICLE_CLOUD_MAX);
    let xs = &cloud.x_m[..cloud.count as usize];
    let (lo, hi) = xs
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    // The room is 5 m wide inside: a sample of the first few would not span it.
    assert!(lo < 1.0 && hi > 4.0, "x from {lo} to {hi}");
    let weight: f32 = cloud.weight[..cloud.count as usize].iter().sum();
    let share = cloud.count as f32 / total as f32;
    assert!(
        (weight - share).abs() < 0.05 * share,
        "weights {weight}, share {share}"
    );

    // Tracking: the sample sits where the filter does.
    let n = node();
    let cloud = n.particle_cloud();
    assert_eq!(
        cloud.count as usize,
        (cloud.total as usize).min(ipc_types::PARTICLE_CLOUD_MAX)
    );
    let all = n.amcl.particles();
    let mean_all = all.iter().map(|p| p.x).sum::<f64>() / all.len() as f64;
    let sample = &cloud.x_m[..cloud.count as usize];
    let mean_sample = sample.iter().map(|&x| x as f64).sum::<f64>() / sample.len() as f64;
    assert!(
        (mean_sample - mean_all).abs() < 0.1 && (mean_all - 1.0).abs() < 0.1,
        "sample mean {mean_sample}, filter mean {mean_all}"
    );
}
