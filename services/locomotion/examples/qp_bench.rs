//! How long the stance-force QP takes: the dense interior-point solver the controller uses
//! (`locomotion::qp`) against clarabel, the general conic solver it replaced, on the same
//! problems in the same process. Problems are drawn as the trot poses them (2 or 4 feet,
//! wrenches from standing to a hard push).
//!
//! `cargo run --release -p locomotion --example qp_bench -- [PROBLEMS]`

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT};
use locomotion::qp::{self, DenseQp, ForceQpConfig, StanceQp};
use nalgebra::{DMatrix, Vector3};
use rand::{Rng, SeedableRng};

fn clarabel_solve(qp: &DenseQp) -> Option<Vec<f64>> {
    let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|r| (0..m.ncols()).map(|c| m[(r, c)]).collect())
            .collect()
    };
    let p = CscMatrix::from(rows(&qp.p).iter().map(|r| r.as_slice())).to_triu();
    let g = CscMatrix::from(rows(&qp.g).iter().map(|r| r.as_slice()));
    // The settings the controller used with clarabel.
    let settings = DefaultSettings {
        verbose: false,
        max_iter: 50,
        ..DefaultSettings::default()
    };
    let cones = [NonnegativeConeT(qp.h.len())];
    let mut solver =
        DefaultSolver::new(&p, qp.q.as_slice(), &g, qp.h.as_slice(), &cones, settings).ok()?;
    solver.solve();
    Some(solver.solution.x.clone())
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let problems: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20_000);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let config = ForceQpConfig::default();
    let weight = 12.45 * 9.81;
    let shoulders = [
        Vector3::new(0.18, -0.13, -0.27),
        Vector3::new(0.18, 0.13, -0.27),
        Vector3::new(-0.18, -0.13, -0.27),
        Vector3::new(-0.18, 0.13, -0.27),
    ];
    let cases: Vec<StanceQp> = (0..problems)
        .map(|i| {
            // Trot: a diagonal pair; every fourth problem all four feet (standing, switches).
            let legs: &[usize] = match i % 4 {
                0 => &[0, 1, 2, 3],
                1 | 3 => &[0, 3],
                _ => &[1, 2],
            };
            let feet: Vec<Vector3<f64>> = legs
                .iter()
                .map(|l| {
                    shoulders[*l]
                        + Vector3::new(
                            rng.random_range(-0.08..0.08),
                            rng.random_range(-0.04..0.04),
                            rng.random_range(-0.03..0.03),
                        )
                })
                .collect();
            let wrench = [
                rng.random_range(-120.0..120.0),
                rng.random_range(-120.0..120.0),
                weight + rng.random_range(-60.0..120.0),
                rng.random_range(-20.0..20.0),
                rng.random_range(-20.0..20.0),
                rng.random_range(-5.0..5.0),
            ];
            qp::stance_problem(&config, &feet, &wrench)
        })
        .collect();
    let time = |f: &dyn Fn(&StanceQp) -> bool| {
        let mut us = Vec::with_capacity(cases.len());
        let mut failed = 0;
        for case in &cases {
            let t = Instant::now();
            if !f(case) {
                failed += 1;
            }
            us.push(t.elapsed().as_secs_f64() * 1e6);
        }
        us.sort_by(f64::total_cmp);
        (percentile(&us, 0.5), percentile(&us, 0.99), failed)
    };
    // Both once before timing, so neither pays for first-touch page faults.
    for case in cases.iter().take(200) {
        std::hint::black_box(qp::solve_stance(case));
        std::hint::black_box(clarabel_solve(&case.to_dense()));
    }
    let (base_med, base_p99, base_failed) = time(&|c| clarabel_solve(&c.to_dense()).is_some());
    let (med, p99, failed) = time(&|c| qp::solve_stance(c).is_some());
    println!(
        "stance-force QP, {problems} problems (a quarter with 4 feet, the rest 2), one thread:"
    );
    println!("clarabel (baseline)     median {base_med:>7.2} us  p99 {base_p99:>7.2} us  failed {base_failed}");
    println!(
        "dense interior point    median {med:>7.2} us  p99 {p99:>7.2} us  failed {failed}  (ratio to baseline: median {:.3}, p99 {:.3})",
        med / base_med,
        p99 / base_p99
    );
}
