//! Distance to the nearest occupied cell, for the likelihood-field sensor model and for
//! obstacle clearance.

use crate::{Cell, OccupancyMap};

/// Euclidean distance (m) from every cell centre to the nearest occupied cell centre,
/// capped at `max_distance_m`. Exact (Felzenszwalb-Huttenlocher two-pass transform).
#[derive(Debug, Clone)]
pub struct DistanceField {
    pub width: usize,
    pub height: usize,
    pub max_distance_m: f64,
    distances_m: Vec<f32>,
}

fn edt_1d(f: &[f64], out: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        loop {
            let p = v[k];
            let s =
                ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            if s <= z[k] {
                // k == 0 and the new parabola dominates from the start.
                v[0] = q;
                z[0] = f64::NEG_INFINITY;
                z[1] = f64::INFINITY;
                break;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    k = 0;
    for (q, o) in out.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let d = q as f64 - v[k] as f64;
        *o = d * d + f[v[k]];
    }
}

impl DistanceField {
    pub fn new(map: &OccupancyMap, max_distance_m: f64) -> Self {
        let occupied: Vec<bool> = map.cells.iter().map(|c| *c == Cell::Occupied).collect();
        Self::from_occupied(
            map.width,
            map.height,
            &occupied,
            map.resolution_m,
            max_distance_m,
        )
    }

    /// The field of a row-major grid of occupied flags (`width * height`), as the planner's
    /// local window of map and scan points needs.
    pub fn from_occupied(
        w: usize,
        h: usize,
        occupied: &[bool],
        resolution_m: f64,
        max_distance_m: f64,
    ) -> Self {
        assert_eq!(occupied.len(), w * h, "grid size");
        let big = 1e20;
        let mut grid: Vec<f64> = occupied
            .iter()
            .map(|o| if *o { 0.0 } else { big })
            .collect();
        let n = w.max(h);
        let (mut f, mut out, mut v, mut z) = (
            vec![0.0; n],
            vec![0.0; n],
            vec![0usize; n],
            vec![0.0; n + 1],
        );
        for col in 0..w {
            for row in 0..h {
                f[row] = grid[row * w + col];
            }
            edt_1d(&f[..h], &mut out[..h], &mut v, &mut z);
            for row in 0..h {
                grid[row * w + col] = out[row];
            }
        }
        for row in 0..h {
            f[..w].copy_from_slice(&grid[row * w..row * w + w]);
            edt_1d(&f[..w], &mut out[..w], &mut v, &mut z);
            grid[row * w..row * w + w].copy_from_slice(&out[..w]);
        }
        let distances_m = grid
            .iter()
            .map(|d2| (d2.sqrt() * resolution_m).min(max_distance_m) as f32)
            .collect();
        Self {
            width: w,
            height: h,
            max_distance_m,
            distances_m,
        }
    }

    /// Distance at a cell; the cap outside the map.
    pub fn at_cell(&self, col: i64, row: i64) -> f64 {
        if col < 0 || row < 0 || col as usize >= self.width || row as usize >= self.height {
            return self.max_distance_m;
        }
        self.distances_m[row as usize * self.width + col as usize] as f64
    }

    /// Distance at a world point (nearest cell).
    pub fn at(&self, map: &OccupancyMap, x: f64, y: f64) -> f64 {
        let (c, r) = map.world_to_cell(x, y);
        self.at_cell(c, r)
    }
}
