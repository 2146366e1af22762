use ipc_types::LidarScan;

#[test]
fn scan_returns_land_where_the_beams_point() {
    let mut scan = LidarScan {
        angle_min_rad: 0.0,
        angle_increment_rad: std::f32::consts::FRAC_PI_2,
        range_min_m: 0.1,
        range_max_m: 10.0,
        count: 4,
        ..Default::default()
    };
    // Ahead 1 m, left no return, behind too close, right 2 m.
    scan.ranges_m[..4].copy_from_slice(&[1.0, f32::INFINITY, 0.05, 2.0]);
    // Body at (1, 1) facing +y; lidar 0.1 m ahead of the body origin.
    let pose = [1.0, 1.0, std::f64::consts::FRAC_PI_2];
    let pts: Vec<(f64, f64)> = scan.world_points(pose, [0.1, 0.0, 0.0], 5.0).collect();
    assert_eq!(pts.len(), 2, "{pts:?}");
    let near = |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).hypot(a.1 - b.1) < 1e-6;
    assert!(near(pts[0], (1.0, 2.1)), "{pts:?}");
    // The right-hand beam (-x in the map) 2 m from the lidar at (1, 1.1).
    assert!(
        near(pts[1], (3.0, 1.1)),
        "right of a robot facing +y is +x: {pts:?}"
    );
    // A shorter range limit drops the 2 m return.
    assert_eq!(scan.world_points(pose, [0.1, 0.0, 0.0], 1.5).count(), 1);
}
