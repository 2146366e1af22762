//! `eval localisation`: routes through a map's free space, scans ray-cast by the simulation's
//! lidar against the map's walls, noisy odometry, and the AMCL filter tracking them.

use std::time::Instant;

use localisation::{wrap_angle, Amcl, AmclConfig, OdometryDelta};
use nalgebra::Vector3;
use occupancy_map::{DistanceField, OccupancyMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::lidar::{Lidar, LidarConfig};
use sim::{PhysicsConfig, SimRobot};

/// A route: straight segments between waypoints, every segment clear of walls.
#[derive(Debug, Clone)]
pub struct Route {
    pub waypoints: Vec<(f64, f64)>,
    pub length_m: f64,
}

fn segment_clear(
    field: &DistanceField,
    map: &OccupancyMap,
    a: (f64, f64),
    b: (f64, f64),
    clearance: f64,
) -> bool {
    let len = (b.0 - a.0).hypot(b.1 - a.1);
    let n = (len / 0.05).ceil().max(1.0) as usize;
    (0..=n).all(|i| {
        let t = i as f64 / n as f64;
        let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        map.at(x, y) == occupancy_map::Cell::Free && field.at(map, x, y) >= clearance
    })
}

impl Route {
    /// Random waypoints in free space, each reachable from the last by a clear straight
    /// segment, until the route is `length_m` long. Starts at `start` if given.
    pub fn random(
        map: &OccupancyMap,
        seed: u64,
        length_m: f64,
        start: Option<(f64, f64)>,
    ) -> Route {
        let field = DistanceField::new(map, 2.0);
        let clearance = 0.4;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let free: Vec<(f64, f64)> = (0..map.height as i64)
            .flat_map(|r| (0..map.width as i64).map(move |c| (c, r)))
            .filter(|(c, r)| {
                field.at_cell(*c, *r) >= clearance
                    && map.cell(*c, *r) == Some(occupancy_map::Cell::Free)
            })
            .map(|(c, r)| map.cell_center(c, r))
            .collect();
        assert!(
            !free.is_empty(),
            "no free space with {clearance} m clearance"
        );
        let mut waypoints = vec![start.unwrap_or_else(|| free[rng.random_range(0..free.len())])];
        let mut length = 0.0;
        let mut tries = 0;
        while length < length_m && tries < 200_000 {
            tries += 1;
            let last = *waypoints.last().unwrap();
            let next = free[rng.random_range(0..free.len())];
            let d = (next.0 - last.0).hypot(next.1 - last.1);
            if !(1.0..=15.0).contains(&d) || !segment_clear(&field, map, last, next, clearance) {
                continue;
            }
            waypoints.push(next);
            length += d;
        }
        Route {
            waypoints,
            length_m: length,
        }
    }

    /// Poses every `dt_s` along the route at `speed_m_s`, turning in place at `turn_rad_s`
    /// at the waypoints.
    pub fn poses(&self, speed_m_s: f64, turn_rad_s: f64, dt_s: f64) -> Vec<(f64, f64, f64)> {
        let mut out = Vec::new();
        let first = self.waypoints[0];
        let mut yaw = if self.waypoints.len() > 1 {
            (self.waypoints[1].1 - first.1).atan2(self.waypoints[1].0 - first.0)
        } else {
            0.0
        };
        let mut pos = first;
        out.push((pos.0, pos.1, yaw));
        for w in self.waypoints.windows(2) {
            let target = (w[1].1 - w[0].1).atan2(w[1].0 - w[0].0);
            while wrap_angle(target - yaw).abs() > 1e-9 {
                let step = wrap_angle(target - yaw).clamp(-turn_rad_s * dt_s, turn_rad_s * dt_s);
                yaw = wrap_angle(yaw + step);
                out.push((pos.0, pos.1, yaw));
            }
            let len = (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1);
            let n = (len / (speed_m_s * dt_s)).ceil() as usize;
            for i in 1..=n {
                let t = i as f64 / n as f64;
                pos = (
                    w[0].0 + t * (w[1].0 - w[0].0),
                    w[0].1 + t * (w[1].1 - w[0].1),
                );
                out.push((pos.0, pos.1, yaw));
            }
        }
        out
    }
}

/// Odometry noise: what a base-velocity estimate and an IMU yaw rate give between scans.
#[derive(Debug, Clone, Copy)]
pub struct OdometryNoise {
    pub translation_fraction: f64,
    pub rotation_fraction: f64,
    pub yaw_rate_bias_rad_s: f64,
}

impl Default for OdometryNoise {
    fn default() -> Self {
        Self {
            translation_fraction: 0.05,
            rotation_fraction: 0.05,
            yaw_rate_bias_rad_s: 0.005,
        }
    }
}

/// The outcome of one tracking run.
#[derive(Debug, Clone)]
pub struct TrackingResult {
    pub position_errors_m: Vec<f64>,
    pub yaw_errors_rad: Vec<f64>,
    pub update_times_ms: Vec<f64>,
    /// Distance travelled until the estimate stayed within 0.5 m and 0.3 rad (None: never).
    pub converged_after_m: Option<f64>,
    pub travelled_m: f64,
    pub final_particles: usize,
}

impl TrackingResult {
    pub fn rmse_m(&self) -> f64 {
        rms(&self.position_errors_m)
    }
    pub fn yaw_rmse_deg(&self) -> f64 {
        rms(&self.yaw_errors_rad).to_degrees()
    }
    pub fn p95_m(&self) -> f64 {
        percentile(&self.position_errors_m, 95.0)
    }
    pub fn max_m(&self) -> f64 {
        self.position_errors_m.iter().cloned().fold(0.0, f64::max)
    }
}

fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt()
}

pub fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * s.len() as f64).ceil() as usize;
    s[rank.clamp(1, s.len()) - 1]
}

/// The simulation's world with the map's walls and a robot that only carries the lidar
/// (teleported along routes), stepped once so that ray casts see the walls.
fn lidar_carrier(map: &OccupancyMap) -> SimRobot {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/a1.urdf");
    let model = robot_model::RobotModel::from_urdf_file(&path).expect("config/robots/a1.urdf");
    let mut robot = SimRobot::new(&model, PhysicsConfig::default());
    sim::world::build(&mut robot, Some(map), &[]);
    robot.step(&[sim::MotorCommand::DAMPING; 12]);
    robot
}

/// How the filter starts.
#[derive(Debug, Clone, Copy)]
pub enum Start {
    /// At the true pose.
    Known,
    /// At a pose off by (dx, dy, dyaw).
    Wrong(f64, f64, f64),
    /// Global localisation.
    Unknown,
}

/// Drives a route: scans from the simulation's lidar at each pose (10 Hz), noisy odometry
/// between them, the filter tracking. Errors are measured after convergence (all of them
/// for a known start).
pub fn track(
    map: &OccupancyMap,
    route: &Route,
    config: AmclConfig,
    start: Start,
    noise: OdometryNoise,
    seed: u64,
) -> TrackingResult {
    let dt = 0.1;
    let poses = route.poses(0.8, 1.0, dt);
    let mut robot = lidar_carrier(map);
    let lidar_cfg = LidarConfig {
        mount_m: [config.laser_pose[0], config.laser_pose[1], 0.1],
        ..Default::default()
    };
    let mut lidar = Lidar::new(lidar_cfg, ChaCha8Rng::seed_from_u64(seed ^ 0x5eed));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut amcl = Amcl::new(map.clone(), AmclConfig { seed, ..config });
    let (x0, y0, yaw0) = poses[0];
    match start {
        Start::Known => amcl.init_pose(x0, y0, yaw0),
        Start::Wrong(dx, dy, dyaw) => amcl.init_pose(x0 + dx, y0 + dy, yaw0 + dyaw),
        Start::Unknown => amcl.init_global(),
    }
    let z = robot.base().position_m.z;
    let mut result = TrackingResult {
        position_errors_m: Vec::new(),
        yaw_errors_rad: Vec::new(),
        update_times_ms: Vec::new(),
        converged_after_m: if matches!(start, Start::Known) {
            Some(0.0)
        } else {
            None
        },
        travelled_m: 0.0,
        final_particles: 0,
    };
    let mut good_since: Option<f64> = None;
    let gauss = |rng: &mut ChaCha8Rng, s: f64| s * rng.sample::<f64, _>(rand_distr::StandardNormal);
    for (i, &(x, y, yaw)) in poses.iter().enumerate() {
        if i > 0 {
            let truth = OdometryDelta::between(poses[i - 1], (x, y, yaw));
            result.travelled_m += truth.distance();
            let odom = OdometryDelta {
                dx_m: truth.dx_m * (1.0 + gauss(&mut rng, noise.translation_fraction)),
                dy_m: truth.dy_m + gauss(&mut rng, noise.translation_fraction * truth.distance()),
                dyaw_rad: truth.dyaw_rad * (1.0 + gauss(&mut rng, noise.rotation_fraction))
                    + noise.yaw_rate_bias_rad_s * dt,
            };
            amcl.predict(&odom);
        }
        robot.set_base_pose(Vector3::new(x, y, z), yaw);
        let scan = lidar.scan(&robot);
        let t0 = Instant::now();
        let updated = amcl.update(&scan);
        if updated {
            result
                .update_times_ms
                .push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let Some(e) = amcl.estimate() else { continue };
        let pos_err = (e.x - x).hypot(e.y - y);
        let yaw_err = wrap_angle(e.yaw - yaw).abs();
        if result.converged_after_m.is_none() {
            if pos_err < 0.5 && yaw_err < 0.3 {
                let since = *good_since.get_or_insert(result.travelled_m);
                // Stayed good for 2 m of travel: converged where it first got good.
                if result.travelled_m - since >= 2.0 {
                    result.converged_after_m = Some(since);
                }
            } else {
                good_since = None;
            }
            continue;
        }
        result.position_errors_m.push(pos_err);
        result.yaw_errors_rad.push(yaw_err);
    }
    result.final_particles = amcl.particles().len();
    result
}

/// Prints the time of one filter update for each particle count and beam count.
pub fn bench(map: &OccupancyMap, updates: usize) {
    let route = Route::random(map, 1, 20.0, None);
    let (x, y, yaw) = route.poses(0.8, 1.0, 0.1)[0];
    let mut robot = lidar_carrier(map);
    let z = robot.base().position_m.z;
    robot.set_base_pose(Vector3::new(x, y, z), yaw);
    let mut lidar = Lidar::new(LidarConfig::default(), ChaCha8Rng::seed_from_u64(1));
    let scan = lidar.scan(&robot);
    println!("eval localisation-bench: one update, {updates} updates per configuration, scan of {} beams", scan.count);
    let mut baseline = None;
    for beams in [60usize, 360] {
        for n in [500usize, 2000, 10000] {
            let mut config = AmclConfig {
                min_particles: n,
                max_particles: n,
                ..Default::default()
            };
            config.sensor.max_beams = beams;
            let mut amcl = Amcl::new(map.clone(), config);
            amcl.init_pose(x, y, yaw);
            let mut times = Vec::with_capacity(updates);
            for _ in 0..updates {
                amcl.force_next_update();
                let t0 = Instant::now();
                amcl.update(&scan);
                times.push(t0.elapsed().as_secs_f64() * 1e3);
            }
            let med = percentile(&times, 50.0);
            let p99 = percentile(&times, 99.0);
            let base = *baseline.get_or_insert(med);
            println!("particles {n:>6}  beams {beams:>4}  update_ms median {med:>8.3}  p99 {p99:>8.3}  ratio to 500x60 {:>6.1}", med / base);
        }
    }
}
