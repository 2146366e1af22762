//! Stance forces from a convex QP on the single-rigid-body model:
//!
//!   minimise  || A f - w ||^2_S + alpha ||f||^2
//!   subject to  fz_min <= fz_i <= fz_max,  |fx_i| <= mu fz_i,  |fy_i| <= mu fz_i
//!
//! where f stacks the ground reaction forces of the stance feet (world frame), A maps them to
//! the net force and torque about the centre of mass, and w is the desired wrench.
//!
//! The problem has at most 12 variables and 24 inequalities, and is solved at every control
//! step (500 Hz in the stack, and in every evaluation trial). A general sparse solver spent
//! most of its time building its factorisation and settings for a problem this small (36% of
//! an `eval force-tolerance` trial, profiled); this is a dense primal-dual interior-point
//! method (Mehrotra's predictor-corrector) on the normal equations, a 12x12 Cholesky per
//! iteration. `tests` checks its answers against the optimality conditions and against
//! clarabel.

use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector3};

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

/// Most stance feet, variables and inequalities.
const FEET: usize = 4;
const VARS: usize = 3 * FEET;
const ROWS: usize = 6 * FEET;

type Mat12 = SMatrix<f64, VARS, VARS>;
type Vec12 = SVector<f64, VARS>;
type Vec24 = SVector<f64, ROWS>;

/// The stance-force problem in the solver's form: minimise 0.5 x'Px + q'x subject to
/// G x <= h, where G is block-diagonal with one 6x3 block per foot (the same block for every
/// foot: a force box and a friction pyramid). Unused feet's variables have P = I, q = 0.
#[derive(Debug, Clone)]
pub struct StanceQp {
    pub feet: usize,
    pub p: Mat12,
    pub q: Vec12,
    pub g_foot: SMatrix<f64, 6, 3>,
    pub h_foot: SVector<f64, 6>,
}

/// The same problem with G and h written out: what the tests and the benchmark hand to a
/// general solver.
#[derive(Debug, Clone)]
pub struct DenseQp {
    pub p: DMatrix<f64>,
    pub q: DVector<f64>,
    pub g: DMatrix<f64>,
    pub h: DVector<f64>,
}

impl StanceQp {
    pub fn to_dense(&self) -> DenseQp {
        let (nv, nc) = (3 * self.feet, 6 * self.feet);
        let mut g = DMatrix::zeros(nc, nv);
        let mut h = DVector::zeros(nc);
        for i in 0..self.feet {
            g.view_mut((6 * i, 3 * i), (6, 3)).copy_from(&self.g_foot);
            h.rows_mut(6 * i, 6).copy_from(&self.h_foot);
        }
        DenseQp {
            p: self.p.view((0, 0), (nv, nv)).into_owned(),
            q: self.q.rows(0, nv).into_owned(),
            g,
            h,
        }
    }

    /// G x, foot by foot (rows of unused feet zero).
    fn g_times(&self, x: &Vec12) -> Vec24 {
        let mut out = Vec24::zeros();
        for i in 0..self.feet {
            let xi = x.fixed_rows::<3>(3 * i);
            out.fixed_rows_mut::<6>(6 * i)
                .copy_from(&(self.g_foot * xi));
        }
        out
    }

    /// G' v, foot by foot.
    fn gt_times(&self, v: &Vec24) -> Vec12 {
        let mut out = Vec12::zeros();
        for i in 0..self.feet {
            let vi = v.fixed_rows::<6>(6 * i);
            out.fixed_rows_mut::<3>(3 * i)
                .copy_from(&(self.g_foot.transpose() * vi));
        }
        out
    }

    fn h(&self) -> Vec24 {
        let mut out = Vec24::zeros();
        for i in 0..self.feet {
            out.fixed_rows_mut::<6>(6 * i).copy_from(&self.h_foot);
        }
        out
    }

    /// P + G' diag(w) G: G's blocks make the second term block-diagonal.
    fn p_plus_gt_w_g(&self, w: &Vec24) -> Mat12 {
        let mut out = self.p;
        for i in 0..self.feet {
            let mut wg = self.g_foot;
            for r in 0..6 {
                wg.row_mut(r).scale_mut(w[6 * i + r]);
            }
            let block = self.g_foot.transpose() * wg;
            let mut view = out.fixed_view_mut::<3, 3>(3 * i, 3 * i);
            view += block;
        }
        out
    }
}

/// The stance-force problem for these feet (relative to the centre of mass, world frame; at
/// most four: any beyond are left out).
pub fn stance_problem(
    config: &ForceQpConfig,
    feet: &[Vector3<f64>],
    wrench: &[f64; 6],
) -> StanceQp {
    let n = feet.len().min(FEET);
    let mut a = SMatrix::<f64, 6, VARS>::zeros();
    for (i, r) in feet.iter().take(n).enumerate() {
        for k in 0..3 {
            a[(k, 3 * i + k)] = 1.0;
        }
        a.fixed_view_mut::<3, 3>(3, 3 * i).copy_from(&skew(r));
    }
    let w = SVector::<f64, 6>::from_row_slice(wrench);
    let mut sa = a;
    for (r, weight) in config.weights.iter().enumerate() {
        sa.row_mut(r).scale_mut(*weight);
    }
    let mut p = (a.transpose() * sa + Mat12::identity() * config.alpha) * 2.0;
    for v in 3 * n..VARS {
        p[(v, v)] = 1.0;
    }
    let q = -(sa.transpose() * w) * 2.0;
    // Per foot: fz <= max, -fz <= -min, +-fx - mu fz <= 0, +-fy - mu fz <= 0.
    let mu = config.mu;
    let g_foot = SMatrix::<f64, 6, 3>::from_row_slice(&[
        0.0, 0.0, 1.0, //
        0.0, 0.0, -1.0, //
        1.0, 0.0, -mu, //
        -1.0, 0.0, -mu, //
        0.0, 1.0, -mu, //
        0.0, -1.0, -mu,
    ]);
    let h_foot =
        SVector::<f64, 6>::from_row_slice(&[config.fz_max_n, -config.fz_min_n, 0.0, 0.0, 0.0, 0.0]);
    StanceQp {
        feet: n,
        p,
        q,
        g_foot,
        h_foot,
    }
}

/// Solves for the stance forces. `feet` are the stance feet relative to the centre of mass
/// (world frame). Returns one force per foot, or None when the solver fails (non-finite
/// input, more than four feet).
pub fn solve(
    config: &ForceQpConfig,
    feet: &[Vector3<f64>],
    wrench: &[f64; 6],
) -> Option<Vec<Vector3<f64>>> {
    if feet.len() > FEET {
        return None;
    }
    if feet.is_empty() {
        return Some(Vec::new());
    }
    let x = solve_stance(&stance_problem(config, feet, wrench))?;
    Some(
        (0..feet.len())
            .map(|i| Vector3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]))
            .collect(),
    )
}

/// Iterations before giving up; the stance problems converge in 8 to 12.
const MAX_ITERATIONS: usize = 50;
/// Stop when the residuals are this small (relative to the problem's scale: forces of tens
/// of newtons)...
const TOLERANCE: f64 = 1e-9;
/// ...and the mean complementarity gap this small: a looser gap leaves multipliers of
/// millinewtons on constraints that are a millinewton from active.
const GAP_TOLERANCE: f64 = 1e-12;

/// Mehrotra's predictor-corrector on min 0.5 x'Px + q'x s.t. Gx + s = h, s >= 0, from an
/// infeasible start. P must be positive definite (the stance problem's alpha makes it so).
/// Returns x (unused feet's entries zero).
pub fn solve_stance(qp: &StanceQp) -> Option<Vec12> {
    let nc = 6 * qp.feet;
    let all_finite =
        qp.p.iter()
            .chain(qp.q.iter())
            .chain(qp.g_foot.iter())
            .chain(qp.h_foot.iter())
            .all(|v| v.is_finite());
    if !all_finite || qp.feet == 0 {
        return (all_finite && qp.feet == 0).then(Vec12::zeros);
    }
    let h = qp.h();
    // Entries of unused feet: slack and multiplier 1, so the elementwise divisions below
    // stay finite; they are left out of every sum.
    let used = |v: &mut Vec24| {
        for r in nc..ROWS {
            v[r] = 1.0;
        }
    };
    // The start CVXOPT uses: the least-squares point of the KKT system with unit scaling,
    // (P + G'G) x = -q + G'h, z = Gx - h, s = h - Gx, each shifted inside its cone. Slacks and
    // multipliers of one scale keep Mehrotra's correction from blowing the gap up (starting
    // from unit multipliers beside slacks of 150 N did, in a fifth of the stance problems).
    let mut x = qp
        .p_plus_gt_w_g(&Vec24::from_element(1.0))
        .cholesky()?
        .solve(&(qp.gt_times(&h) - qp.q));
    let residual = qp.g_times(&x) - h;
    let inside = |mut v: Vec24| {
        used(&mut v);
        let worst = v.rows(0, nc).min();
        if worst < 0.0 {
            v.rows_mut(0, nc).add_scalar_mut(1.0 - worst);
        }
        v
    };
    let mut s = inside(-residual);
    let mut z = inside(residual);
    let scale = 1.0 + qp.q.amax().max(qp.h_foot.amax());
    let gap = |s: &Vec24, z: &Vec24| s.rows(0, nc).dot(&z.rows(0, nc)) / nc as f64;
    let step_to_boundary = |v: &Vec24, dv: &Vec24| {
        (0..nc)
            .filter(|r| dv[*r] < 0.0)
            .map(|r| -v[r] / dv[r])
            .fold(1.0f64, f64::min)
    };
    for _ in 0..MAX_ITERATIONS {
        let r_d = qp.p * x + qp.q + qp.gt_times(&z);
        let mut r_p = qp.g_times(&x) + s - h;
        r_p.rows_mut(nc, ROWS - nc).fill(0.0);
        let mu = gap(&s, &z);
        if r_d.amax() < TOLERANCE * scale
            && r_p.amax() < TOLERANCE * scale
            && mu < GAP_TOLERANCE * scale
        {
            return Some(x);
        }
        // Normal equations: (P + G' W G) dx = -r_d - G' S^-1 (Z r_p - r_c), W = Z S^-1.
        let w = z.component_div(&s);
        let chol = qp.p_plus_gt_w_g(&w).cholesky()?;
        let direction = |r_c: &Vec24| {
            let rhs_c = (z.component_mul(&r_p) - r_c).component_div(&s);
            let dx = chol.solve(&(-r_d - qp.gt_times(&rhs_c)));
            let mut ds = -r_p - qp.g_times(&dx);
            ds.rows_mut(nc, ROWS - nc).fill(0.0);
            let mut dz = (-r_c - z.component_mul(&ds)).component_div(&s);
            dz.rows_mut(nc, ROWS - nc).fill(0.0);
            (dx, ds, dz)
        };
        // Predictor: the affine-scaling direction.
        let sz = s.component_mul(&z);
        let (_, ds_a, dz_a) = direction(&sz);
        let alpha_a = step_to_boundary(&s, &ds_a).min(step_to_boundary(&z, &dz_a));
        let mu_a = gap(&(s + ds_a * alpha_a), &(z + dz_a * alpha_a));
        let sigma = (mu_a / mu).powi(3).clamp(0.0, 1.0);
        // Corrector: centring plus the second-order term.
        let r_c = sz + ds_a.component_mul(&dz_a) - Vec24::from_element(sigma * mu);
        let (dx, ds, dz) = direction(&r_c);
        let alpha = (0.99 * step_to_boundary(&s, &ds).min(step_to_boundary(&z, &dz))).min(1.0);
        x += dx * alpha;
        s += ds * alpha;
        z += dz * alpha;
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    None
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

    use rand::{Rng, SeedableRng};

    /// Random stance problems as the controller poses them: 1 to 4 feet around the shoulders,
    /// wrenches from standing still to hard pushes.
    fn random_problem(rng: &mut rand_chacha::ChaCha8Rng) -> (Vec<Vector3<f64>>, [f64; 6]) {
        let n = rng.random_range(1..=4);
        let feet = (0..n)
            .map(|_| {
                Vector3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.35..-0.15),
                )
            })
            .collect();
        let weight = 12.45 * 9.81;
        let wrench = [
            rng.random_range(-150.0..150.0),
            rng.random_range(-150.0..150.0),
            weight + rng.random_range(-100.0..200.0),
            rng.random_range(-30.0..30.0),
            rng.random_range(-30.0..30.0),
            rng.random_range(-10.0..10.0),
        ];
        (feet, wrench)
    }

    /// The answer satisfies the optimality conditions, checked from the problem alone:
    /// feasible, and the gradient is a non-negative combination of the active constraints'
    /// normals (found by non-negative least squares over the active set).
    #[test]
    fn answers_meet_the_optimality_conditions() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let config = ForceQpConfig::default();
        for case in 0..500 {
            let (feet, wrench) = random_problem(&mut rng);
            let stance = stance_problem(&config, &feet, &wrench);
            let qp = stance.to_dense();
            let x = solve_stance(&stance).unwrap_or_else(|| panic!("case {case}: no answer"));
            let x = x.rows(0, qp.q.len()).into_owned();
            let slack = &qp.h - &qp.g * &x;
            assert!(
                slack.min() > -1e-5,
                "case {case}: infeasible by {}",
                -slack.min()
            );
            let gradient = &qp.p * &x + &qp.q;
            let active: Vec<usize> = (0..qp.h.len()).filter(|r| slack[*r] < 1e-3).collect();
            // -gradient = G_active' z, z >= 0: projected gradient on the multipliers.
            let ga = DMatrix::from_fn(active.len(), x.len(), |r, c| qp.g[(active[r], c)]);
            let mut z = DVector::<f64>::zeros(active.len());
            let gram = &ga * ga.transpose();
            let step = 1.0 / (gram.norm() + 1e-12);
            for _ in 0..20_000 {
                let residual = ga.transpose() * &z + &gradient;
                z -= (&ga * residual) * step;
                z.apply(|v| *v = v.max(0.0));
            }
            let residual = (ga.transpose() * &z + &gradient).amax();
            assert!(
                residual < 1e-3 * (1.0 + gradient.amax()),
                "case {case}: stationarity residual {residual} (gradient {})",
                gradient.amax()
            );
        }
    }

    /// At least as good an answer as a general-purpose conic solver's, and as feasible.
    #[test]
    fn agrees_with_clarabel() {
        use clarabel::algebra::CscMatrix;
        use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let config = ForceQpConfig::default();
        let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
            (0..m.nrows())
                .map(|r| (0..m.ncols()).map(|c| m[(r, c)]).collect())
                .collect()
        };
        for case in 0..1000 {
            let (feet, wrench) = random_problem(&mut rng);
            let stance = stance_problem(&config, &feet, &wrench);
            let qp = stance.to_dense();
            let ours = solve_stance(&stance).expect("an answer");
            let ours = ours.rows(0, qp.q.len()).into_owned();
            let p = CscMatrix::from(rows(&qp.p).iter().map(|r| r.as_slice())).to_triu();
            let g = CscMatrix::from(rows(&qp.g).iter().map(|r| r.as_slice()));
            let settings = DefaultSettings {
                verbose: false,
                ..DefaultSettings::default()
            };
            let cones = [NonnegativeConeT(qp.h.len())];
            let mut reference =
                DefaultSolver::new(&p, qp.q.as_slice(), &g, qp.h.as_slice(), &cones, settings)
                    .unwrap();
            reference.solve();
            let theirs = DVector::from_column_slice(&reference.solution.x);
            // The weight on the forces (alpha) is small, so the optimum is shallow (answers a
            // few tenths of a newton apart score alike): compare how good the answers are.
            let objective = |x: &DVector<f64>| 0.5 * x.dot(&(&qp.p * x)) + qp.q.dot(x);
            let (o_ours, o_theirs) = (objective(&ours), objective(&theirs));
            assert!(
                (&qp.g * &ours - &qp.h).max() < 1e-6,
                "case {case}: ours infeasible"
            );
            assert!(
                o_ours <= o_theirs + 1e-8 * o_theirs.abs().max(1.0),
                "case {case}: objective {o_ours}, clarabel's {o_theirs}"
            );
        }
    }

    #[test]
    fn refuses_non_finite_input() {
        let feet = [Vector3::new(0.18, f64::NAN, -0.27)];
        assert!(solve(
            &ForceQpConfig::default(),
            &feet,
            &[0.0, 0.0, 100.0, 0.0, 0.0, 0.0]
        )
        .is_none());
        let feet = [Vector3::new(0.18, 0.1, -0.27)];
        assert!(solve(
            &ForceQpConfig::default(),
            &feet,
            &[0.0, f64::INFINITY, 100.0, 0.0, 0.0, 0.0]
        )
        .is_none());
    }
}
