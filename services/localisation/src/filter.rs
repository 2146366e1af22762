//! The particle filter.

use std::collections::HashMap;

use ipc_types::LidarScan;
use occupancy_map::{Cell, DistanceField, OccupancyMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::motion::{OdometryDelta, OmniMotionModel};
use crate::sensor::{select_beams, LikelihoodField};
use crate::wrap_angle;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Particle {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub weight: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AmclConfig {
    pub min_particles: usize,
    pub max_particles: usize,
    /// KLD bound: the error between the sample and the true posterior...
    pub kld_err: f64,
    /// ...with this probability, given as the standard normal z-value (2.33: 99%).
    pub kld_z: f64,
    pub bin_xy_m: f64,
    pub bin_yaw_rad: f64,
    /// Filter update after this much travel or turn.
    pub update_min_d_m: f64,
    pub update_min_a_rad: f64,
    /// Averaging rates of the long- and short-term fit, for random-particle recovery.
    pub recovery_alpha_slow: f64,
    pub recovery_alpha_fast: f64,
    /// Particles spread over the free space for global localisation (resampling brings the
    /// count back within min..max).
    pub global_particles: usize,
    /// Spread of the initial cloud around a given pose.
    pub initial_sigma_xy_m: f64,
    pub initial_sigma_yaw_rad: f64,
    /// The laser's pose on the robot (x, y, yaw in the base frame).
    pub laser_pose: [f64; 3],
    pub seed: u64,
    pub motion: OmniMotionModel,
    pub sensor: LikelihoodField,
}

impl Default for AmclConfig {
    fn default() -> Self {
        Self {
            min_particles: 500,
            max_particles: 5000,
            kld_err: 0.01,
            kld_z: 2.33,
            bin_xy_m: 0.5,
            bin_yaw_rad: 10f64.to_radians(),
            update_min_d_m: 0.25,
            update_min_a_rad: 0.2,
            recovery_alpha_slow: 0.001,
            recovery_alpha_fast: 0.1,
            global_particles: 60_000,
            initial_sigma_xy_m: 0.5,
            initial_sigma_yaw_rad: 0.26,
            laser_pose: [0.1, 0.0, 0.0],
            seed: 1,
            motion: OmniMotionModel::default(),
            sensor: LikelihoodField::default(),
        }
    }
}

impl ipc_runtime::config::Validate for AmclConfig {
    fn validate(&self, bad: &mut Vec<ipc_runtime::config::Invalid>) {
        use ipc_runtime::config::Invalid;
        if self.min_particles == 0 || self.max_particles < self.min_particles {
            bad.push(Invalid::new(
                "max_particles",
                format!(
                    "need 0 < min_particles ({}) <= max_particles ({})",
                    self.min_particles, self.max_particles
                ),
            ));
        }
        for (k, v) in [
            ("kld_err", self.kld_err),
            ("kld_z", self.kld_z),
            ("bin_xy_m", self.bin_xy_m),
            ("bin_yaw_rad", self.bin_yaw_rad),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                bad.push(Invalid::new(k, format!("{v} must be positive")));
            }
        }
        if self.kld_z < 0.5 {
            bad.push(Invalid::new(
                "kld_z",
                format!(
                    "{} looks like a probability: give the z-value (2.33 for 99%)",
                    self.kld_z
                ),
            ));
        }
        if !(self.sensor.sigma_hit_m > 0.0
            && self.sensor.z_hit >= 0.0
            && self.sensor.z_rand > 0.0
            && self.sensor.max_beams > 0)
        {
            bad.push(Invalid::new(
                "sensor",
                "needs sigma_hit_m > 0, z_hit >= 0, z_rand > 0, max_beams > 0",
            ));
        }
    }
}

/// The filter's pose estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    /// x, y, yaw covariance, row major.
    pub covariance: [f64; 9],
    /// Share of the weight in the cluster the estimate comes from.
    pub cluster_weight: f64,
    pub particles: usize,
}

impl Estimate {
    /// Whether the filter has settled on one pose.
    pub fn converged(&self) -> bool {
        self.cluster_weight > 0.9 && self.covariance[0] < 0.1 && self.covariance[4] < 0.1
    }
}

pub struct Amcl {
    pub config: AmclConfig,
    map: OccupancyMap,
    field: DistanceField,
    free: Vec<(f64, f64)>,
    particles: Vec<Particle>,
    rng: ChaCha8Rng,
    w_slow: f64,
    w_fast: f64,
    moved_d: f64,
    moved_a: f64,
    updated_once: bool,
    estimate: Option<Estimate>,
}

fn gauss(rng: &mut ChaCha8Rng, sigma: f64) -> f64 {
    if sigma <= 0.0 {
        return 0.0;
    }
    sigma * rng.sample::<f64, _>(rand_distr::StandardNormal)
}

impl Amcl {
    pub fn new(map: OccupancyMap, config: AmclConfig) -> Self {
        let field = DistanceField::new(&map, config.sensor.max_distance_m);
        let mut free = Vec::new();
        for row in 0..map.height as i64 {
            for col in 0..map.width as i64 {
                if map.cell(col, row) == Some(Cell::Free) {
                    free.push(map.cell_center(col, row));
                }
            }
        }
        Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            config,
            map,
            field,
            free,
            particles: Vec::new(),
            w_slow: 0.0,
            w_fast: 0.0,
            moved_d: 0.0,
            moved_a: 0.0,
            updated_once: false,
            estimate: None,
        }
    }

    pub fn map(&self) -> &OccupancyMap {
        &self.map
    }

    pub fn particles(&self) -> &[Particle] {
        &self.particles
    }

    /// A cloud around a known pose.
    pub fn init_pose(&mut self, x: f64, y: f64, yaw: f64) {
        let c = self.config;
        let n = c.max_particles.min(c.min_particles.max(1000));
        self.particles = (0..n)
            .map(|_| Particle {
                x: x + gauss(&mut self.rng, c.initial_sigma_xy_m),
                y: y + gauss(&mut self.rng, c.initial_sigma_xy_m),
                yaw: wrap_angle(yaw + gauss(&mut self.rng, c.initial_sigma_yaw_rad)),
                weight: 1.0 / n as f64,
            })
            .collect();
        self.reset_tracking();
    }

    /// Global localisation: particles over all free space, every heading.
    pub fn init_global(&mut self) {
        let n = self.config.global_particles.max(self.config.max_particles);
        self.particles = (0..n)
            .map(|_| self.random_particle(1.0 / n as f64))
            .collect();
        self.reset_tracking();
    }

    fn reset_tracking(&mut self) {
        self.w_slow = 0.0;
        self.w_fast = 0.0;
        self.updated_once = false;
        self.moved_d = 0.0;
        self.moved_a = 0.0;
        self.estimate = None;
    }

    fn random_particle(&mut self, weight: f64) -> Particle {
        let (x, y) = if self.free.is_empty() {
            (0.0, 0.0)
        } else {
            self.free[self.rng.random_range(0..self.free.len())]
        };
        let r = self.map.resolution_m;
        Particle {
            x: x + self.rng.random_range(-r / 2.0..r / 2.0),
            y: y + self.rng.random_range(-r / 2.0..r / 2.0),
            yaw: self
                .rng
                .random_range(-std::f64::consts::PI..std::f64::consts::PI),
            weight,
        }
    }

    /// Moves every particle by a noisy sample of the odometry.
    pub fn predict(&mut self, d: &OdometryDelta) {
        if d.distance() == 0.0 && d.dyaw_rad == 0.0 {
            return;
        }
        let model = self.config.motion;
        for p in &mut self.particles {
            model.sample(p, d, &mut self.rng);
        }
        self.moved_d += d.distance();
        self.moved_a += d.dyaw_rad.abs();
        // The particles carry the motion since the last update: so does the estimate.
        if self.estimate.is_some() {
            self.estimate = Some(self.compute_estimate());
        }
    }

    /// Weighs the particles against a scan and resamples, once the robot has moved far enough
    /// since the last update (always for the first scan). Returns whether it updated.
    pub fn update(&mut self, scan: &LidarScan) -> bool {
        if self.particles.is_empty() {
            return false;
        }
        if self.updated_once
            && self.moved_d < self.config.update_min_d_m
            && self.moved_a < self.config.update_min_a_rad
        {
            return false;
        }
        let beams = select_beams(scan, self.config.sensor.max_beams);
        if beams.len() < 3 {
            return false;
        }
        let [lx, ly, lyaw] = self.config.laser_pose;
        let range_max = scan.range_max_m as f64;
        let lls: Vec<f64> = self
            .particles
            .iter()
            .map(|p| {
                let (s, c) = p.yaw.sin_cos();
                let x = p.x + c * lx - s * ly;
                let y = p.y + s * lx + c * ly;
                self.config.sensor.log_likelihood(
                    &self.map,
                    &self.field,
                    &beams,
                    range_max,
                    x,
                    y,
                    p.yaw + lyaw,
                )
            })
            .collect();
        let max_ll = lls.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let mut total = 0.0;
        let mut fit = 0.0;
        for (p, ll) in self.particles.iter_mut().zip(&lls) {
            p.weight *= (ll - max_ll).exp();
            total += p.weight;
            // The fit measure for recovery: the mean probability per beam.
            fit += match self.config.sensor.independent_beams {
                None => ll.exp() / beams.len() as f64,
                Some(k) => (ll / k).exp(),
            };
        }
        let avg_fit = fit / self.particles.len() as f64;
        if !(total > 0.0 && total.is_finite()) {
            let uniform = 1.0 / self.particles.len() as f64;
            for p in &mut self.particles {
                p.weight = uniform;
            }
        } else {
            for p in &mut self.particles {
                p.weight /= total;
            }
        }
        let c = self.config;
        if self.w_slow == 0.0 {
            self.w_slow = avg_fit;
            self.w_fast = avg_fit;
        } else {
            self.w_slow += c.recovery_alpha_slow * (avg_fit - self.w_slow);
            self.w_fast += c.recovery_alpha_fast * (avg_fit - self.w_fast);
        }
        // Resample only when the weights have degenerated (effective sample size below half):
        // resampling after every scan throws away hypotheses a symmetric map cannot yet
        // tell apart (measured: global localisation locking onto the wrong corridor).
        let n_eff = 1.0
            / self
                .particles
                .iter()
                .map(|p| p.weight * p.weight)
                .sum::<f64>();
        if n_eff < 0.5 * self.particles.len() as f64
            || self.particles.len() > self.config.max_particles
        {
            self.resample();
        }
        self.estimate = Some(self.compute_estimate());
        self.updated_once = true;
        self.moved_d = 0.0;
        self.moved_a = 0.0;
        true
    }

    fn bin(&self, p: &Particle) -> (i64, i64, i64) {
        let c = self.config;
        (
            (p.x / c.bin_xy_m).floor() as i64,
            (p.y / c.bin_xy_m).floor() as i64,
            (wrap_angle(p.yaw) / c.bin_yaw_rad).floor() as i64,
        )
    }

    /// KLD bound on the sample size for `k` occupied bins.
    pub fn kld_bound(&self, k: usize) -> usize {
        if k <= 1 {
            return self.config.min_particles;
        }
        let k = k as f64;
        let a = 2.0 / (9.0 * (k - 1.0));
        let b = 1.0 - a + a.sqrt() * self.config.kld_z;
        ((k - 1.0) / (2.0 * self.config.kld_err) * b * b * b).ceil() as usize
    }

    fn resample(&mut self) {
        let c = self.config;
        let inject = if self.w_slow > 0.0 {
            (1.0 - self.w_fast / self.w_slow).max(0.0)
        } else {
            0.0
        };
        let mut cumulative = Vec::with_capacity(self.particles.len());
        let mut acc = 0.0;
        for p in &self.particles {
            acc += p.weight;
            cumulative.push(acc);
        }
        let mut out = Vec::with_capacity(c.max_particles);
        let mut bins: HashMap<(i64, i64, i64), ()> = HashMap::new();
        while out.len() < c.max_particles {
            let p = if inject > 0.0 && self.rng.random::<f64>() < inject {
                self.random_particle(1.0)
            } else {
                let u = self.rng.random::<f64>() * acc;
                let i = cumulative
                    .partition_point(|w| *w < u)
                    .min(self.particles.len() - 1);
                Particle {
                    weight: 1.0,
                    ..self.particles[i]
                }
            };
            bins.insert(self.bin(&p), ());
            out.push(p);
            if out.len() >= c.min_particles && out.len() >= self.kld_bound(bins.len()) {
                break;
            }
        }
        let n = out.len() as f64;
        for p in &mut out {
            p.weight = 1.0 / n;
        }
        self.particles = out;
    }

    fn compute_estimate(&self) -> Estimate {
        // The heaviest cluster: particles within 1 m and 0.5 rad of the heaviest bin's mean.
        // Per bin: weight, weighted x, y, cos yaw, sin yaw.
        type BinSums = (f64, f64, f64, f64, f64);
        let mut bins: HashMap<(i64, i64, i64), BinSums> = HashMap::new();
        for p in &self.particles {
            let e = bins.entry(self.bin(p)).or_default();
            e.0 += p.weight;
            e.1 += p.weight * p.x;
            e.2 += p.weight * p.y;
            e.3 += p.weight * p.yaw.cos();
            e.4 += p.weight * p.yaw.sin();
        }
        let best =
            bins.values().cloned().fold(
                (0.0, 0.0, 0.0, 0.0, 0.0),
                |a, b| if b.0 > a.0 { b } else { a },
            );
        let (cx, cy, cyaw) = (best.1 / best.0, best.2 / best.0, best.4.atan2(best.3));
        let members: Vec<&Particle> = self
            .particles
            .iter()
            .filter(|p| (p.x - cx).hypot(p.y - cy) < 1.0 && wrap_angle(p.yaw - cyaw).abs() < 0.5)
            .collect();
        let w: f64 = members.iter().map(|p| p.weight).sum();
        let (mut mx, mut my, mut ms, mut mc) = (0.0, 0.0, 0.0, 0.0);
        for p in &members {
            mx += p.weight * p.x;
            my += p.weight * p.y;
            ms += p.weight * p.yaw.sin();
            mc += p.weight * p.yaw.cos();
        }
        let (mx, my, myaw) = (mx / w, my / w, ms.atan2(mc));
        let mut cov = [0.0; 9];
        for p in &members {
            let d = [p.x - mx, p.y - my, wrap_angle(p.yaw - myaw)];
            for r in 0..3 {
                for c in 0..3 {
                    cov[3 * r + c] += p.weight * d[r] * d[c] / w;
                }
            }
        }
        Estimate {
            x: mx,
            y: my,
            yaw: myaw,
            covariance: cov,
            cluster_weight: w,
            particles: self.particles.len(),
        }
    }

    /// Forces the next scan to update the filter (benchmarks, an explicit relocalisation).
    pub fn force_next_update(&mut self) {
        self.moved_d = f64::INFINITY;
    }

    /// The latest estimate (None before the first update).
    pub fn estimate(&self) -> Option<Estimate> {
        self.estimate
    }
}
