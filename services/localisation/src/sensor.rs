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
}

impl Default for LikelihoodField {
    fn default() -> Self {
        Self {
            z_hit: 0.5,
            z_rand: 0.5,
            sigma_hit_m: 0.2,
            max_distance_m: 2.0,
            max_beams: 60,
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
    /// Log of the weight of pose (x, y, yaw) of the laser. As ROS AMCL does, the beams'
    /// probabilities are combined as `1 + sum(p^3)` rather than multiplied: the product of
    /// 60 nearly independent beams is so sharp that resampling collapses the cloud onto the
    /// first plausible mode (measured: global localisation failing on the hallway).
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
        let mut w = 1.0;
        for (a, r) in beams {
            let ex = x + r * (yaw + a).cos();
            let ey = y + r * (yaw + a).sin();
            let d = field.at(map, ex, ey).min(self.max_distance_m);
            let p = self.z_hit * (-d * d * norm).exp() + rand;
            w += p * p * p;
        }
        w.ln()
    }
}
