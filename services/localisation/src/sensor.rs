//! The likelihood-field sensor model: a beam's end point is likely when it lies near an
//! occupied cell; p = z_hit N(d; 0, sigma_hit) + z_rand / range_max, with d from the map's
//! distance field (capped at `max_distance_m`). Beams at or beyond the range maximum are
//! skipped, as ROS does.

use ipc_types::LidarScan;
use occupancy_map::{DistanceField, OccupancyMap};
use serde::Deserialize;

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LikelihoodField {
    pub z_hit: f64,
    pub z_rand: f64,
    pub sigma_hit_m: f64,
    pub max_distance_m: f64,
    /// Beams used per update (evenly spaced over the scan).
    pub max_beams: usize,
    /// How the beams combine. `Some(k)` (default 10): the product of the beams'
    /// probabilities tempered to `k` independent beams, since neighbouring beams of one scan
    /// are far from independent and the full product is too sharp to resample. `None`: ROS
    /// AMCL's `1 + sum(p^3)`. Measured on the hallway (`eval localisation --routes 10`):
    /// tempered, 3.0 cm RMSE and 10 of 10 global starts converged within 10 m; ROS's sum,
    /// 4.2 cm and 6 of 8.
    pub independent_beams: Option<f64>,
}

impl Default for LikelihoodField {
    fn default() -> Self {
        Self {
            z_hit: 0.5,
            z_rand: 0.5,
            sigma_hit_m: 0.2,
            max_distance_m: 2.0,
            max_beams: 60,
            independent_beams: Some(10.0),
        }
    }
}

/// The beams of a scan that the model uses, in the laser's frame: (angle, range).
pub(crate) fn select_beams(scan: &LidarScan, max_beams: usize) -> Vec<(f64, f64)> {
    let ranges = scan.ranges();
    let n = ranges.len();
    if n == 0 {
        return Vec::new();
    }
    let step = (n as f64 / max_beams.max(1) as f64).max(1.0);
    let mut out = Vec::new();
    let mut i = 0.0;
    while (i as usize) < n {
        let k = i as usize;
        let r = ranges[k] as f64;
        if r.is_finite() && r < scan.range_max_m as f64 && r > scan.range_min_m as f64 {
            out.push((
                scan.angle_min_rad as f64 + k as f64 * scan.angle_increment_rad as f64,
                r,
            ));
        }
        i += step;
    }
    out
}

impl LikelihoodField {
    /// Log of the weight of pose (x, y, yaw) of the laser, the beams combined as
    /// [`LikelihoodField::independent_beams`] says.
    #[allow(clippy::too_many_arguments)] // the model's inputs, each named; a struct would only rename them
    pub(crate) fn log_likelihood(
        &self,
        map: &OccupancyMap,
        field: &DistanceField,
        beams: &[(f64, f64)],
        range_max: f64,
        x: f64,
        y: f64,
        yaw: f64,
    ) -> f64 {
        let norm = 1.0 / (2.0 * self.sigma_hit_m * self.sigma_hit_m);
        let rand = self.z_rand / range_max.max(1e-3);
        let mut cubes = 1.0;
        let mut logs = 0.0;
        for (a, r) in beams {
            let ex = x + r * (yaw + a).cos();
            let ey = y + r * (yaw + a).sin();
            let d = field.at(map, ex, ey).min(self.max_distance_m);
            let p = self.z_hit * (-d * d * norm).exp() + rand;
            cubes += p * p * p;
            logs += p.ln();
        }
        match self.independent_beams {
            None => cubes.ln(),
            Some(k) => logs * (k / beams.len().max(1) as f64),
        }
    }
}
