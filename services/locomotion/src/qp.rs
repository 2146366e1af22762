//! Stance forces from a convex QP on the single-rigid-body model:
//!
//!   minimise  || A f - w ||^2_S + alpha ||f||^2
//!   subject to  fz_min <= fz_i <= fz_max,  |fx_i| <= mu fz_i,  |fy_i| <= mu fz_i
//!
//! where f stacks the ground reaction forces of the stance feet (world frame), A maps them to
//! the net force and torque about the centre of mass, and w is the desired wrench.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use nalgebra::{DMatrix, DVector, Vector3};

#[derive(Debug, Clone, Copy)]
pub struct ForceQpConfig {
    pub mu: f64,
    pub fz_min_n: f64,
    pub fz_max_n: f64,
    pub alpha: f64,
    /// Weights of the wrench rows: force x, y, z, torque x, y, z.
    pub weights: [f64; 6],
}

impl Default for ForceQpConfig {
    fn default() -> Self {
        Self {
            mu: 0.6,
            fz_min_n: 5.0,
            fz_max_n: 150.0,
            alpha: 1e-3,
            weights: [1.0, 1.0, 5.0, 20.0, 20.0, 5.0],
        }
    }
}

fn skew(r: &Vector3<f64>) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

/// Solves for the stance forces. `feet` are the stance feet relative to the centre of mass
/// (world frame). Returns one force per foot, or None when the solver fails.
pub fn solve(
    config: &ForceQpConfig,
    feet: &[Vector3<f64>],
    wrench: &[f64; 6],
) -> Option<Vec<Vector3<f64>>> {
    let n = feet.len();
    if n == 0 {
        return Some(Vec::new());
    }
    let nv = 3 * n;
    let mut a = DMatrix::<f64>::zeros(6, nv);
    for (i, r) in feet.iter().enumerate() {
        for k in 0..3 {
            a[(k, 3 * i + k)] = 1.0;
        }
        a.view_mut((3, 3 * i), (3, 3)).copy_from(&skew(r));
    }
    let s = DMatrix::from_diagonal(&DVector::from_row_slice(&config.weights));
    let w = DVector::from_row_slice(wrench);
    let p = (a.transpose() * &s * &a + DMatrix::identity(nv, nv) * config.alpha) * 2.0;
    let q = -(a.transpose() * &s * &w) * 2.0;
    // Inequalities G f <= h: per foot, fz <= max, -fz <= -min, +-fx - mu fz <= 0, +-fy - mu fz <= 0.
    let mut g = DMatrix::<f64>::zeros(6 * n, nv);
    let mut h = vec![0.0; 6 * n];
    for i in 0..n {
        let (r, c) = (6 * i, 3 * i);
        g[(r, c + 2)] = 1.0;
        h[r] = config.fz_max_n;
        g[(r + 1, c + 2)] = -1.0;
        h[r + 1] = -config.fz_min_n;
        for (k, axis) in [(2, 0), (4, 1)] {
            g[(r + k, c + axis)] = 1.0;
            g[(r + k, c + 2)] = -config.mu;
            g[(r + k + 1, c + axis)] = -1.0;
            g[(r + k + 1, c + 2)] = -config.mu;
        }
    }
    let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|r| (0..m.ncols()).map(|c| m[(r, c)]).collect())
            .collect()
    };
    let p_csc = CscMatrix::from(rows(&p).iter().map(|r| r.as_slice())).to_triu();
    let g_csc = CscMatrix::from(rows(&g).iter().map(|r| r.as_slice()));
    let settings = DefaultSettings {
        verbose: false,
        max_iter: 50,
        ..DefaultSettings::default()
    };
    let cones = [NonnegativeConeT(6 * n)];
    let mut solver = DefaultSolver::new(&p_csc, q.as_slice(), &g_csc, &h, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let x = &solver.solution.x;
            Some(
                (0..n)
                    .map(|i| Vector3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]))
                    .collect(),
            )
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_feet_share_the_weight_and_respect_friction() {
        let feet = [
            Vector3::new(0.18, -0.13, -0.27),
            Vector3::new(0.18, 0.13, -0.27),
            Vector3::new(-0.18, -0.13, -0.27),
            Vector3::new(-0.18, 0.13, -0.27),
        ];
        let weight = 12.45 * 9.81;
        let f = solve(
            &ForceQpConfig::default(),
            &feet,
            &[0.0, 0.0, weight, 0.0, 0.0, 0.0],
        )
        .unwrap();
        let total: Vector3<f64> = f.iter().sum();
        assert!((total.z - weight).abs() < 0.5, "{total:?}");
        for fi in &f {
            assert!((fi.z - weight / 4.0).abs() < 1.0, "{fi:?}");
        }
        // A sideways demand larger than friction allows is capped by the cone.
        let f = solve(
            &ForceQpConfig::default(),
            &feet,
            &[0.0, 200.0, weight, 0.0, 0.0, 0.0],
        )
        .unwrap();
        for fi in &f {
            assert!(fi.y.abs() <= 0.6 * fi.z + 1e-3, "{fi:?}");
        }
    }

    #[test]
    fn two_diagonal_feet_balance_pitch_and_roll() {
        let feet = [
            Vector3::new(0.18, -0.13, -0.27),
            Vector3::new(-0.18, 0.13, -0.27),
        ];
        let weight = 12.45 * 9.81;
        let f = solve(
            &ForceQpConfig::default(),
            &feet,
            &[0.0, 0.0, weight, 0.0, 0.0, 0.0],
        )
        .unwrap();
        let torque: Vector3<f64> = feet.iter().zip(&f).map(|(r, fi)| r.cross(fi)).sum();
        assert!(torque.norm() < 1.0, "net torque {torque:?}");
    }
}
