//! Evaluations that drive the stack's libraries in-process, so that what is measured is
//! what runs. The `eval` binary's subcommands are thin shells over these.

pub mod chaos;
pub mod cue_detection;
pub mod demo;
pub mod force_tolerance;
pub mod localisation;
pub mod navigation;
pub mod paired;
pub mod robustness;

pub mod tug_detection;
pub mod tug_signal;
pub mod tug_sweep;

/// Runs `job(k)` for k in 0..n on `threads` threads (k, k + threads, ... on each), and
/// `report(done, n, eta_s, &result)` as each finishes; the results in k order.
pub fn run_parallel<T: Send>(
    n: usize,
    threads: usize,
    job: impl Fn(usize) -> T + Sync,
    report: impl Fn(usize, usize, f64, &T) + Sync,
) -> Vec<T> {
    let threads = threads.max(1);
    let start = std::time::Instant::now();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<(usize, T)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let (done, job, report) = (&done, &job, &report);
                scope.spawn(move || {
                    let mut out = Vec::new();
                    for k in (t..n).step_by(threads) {
                        let r = job(k);
                        let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                        let el = start.elapsed().as_secs_f64();
                        report(d, n, el / d as f64 * (n - d) as f64, &r);
                        out.push((k, r));
                    }
                    out
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("worker thread"))
            .collect()
    });
    out.sort_by_key(|(k, _)| *k);
    out.into_iter().map(|(_, r)| r).collect()
}

/// [`run_parallel`] with a progress line on stderr every tenth of the trials
/// (`  WHAT: D/N trials, S s, eta E s`).
pub fn run_trials_with_progress<T: Send>(
    n: usize,
    threads: usize,
    what: &str,
    job: impl Fn(usize) -> T + Sync,
) -> Vec<T> {
    let start = std::time::Instant::now();
    let step = (n / 10).max(1);
    run_parallel(n, threads, job, |d, n, eta, _| {
        if d.is_multiple_of(step) || d == n {
            let el = start.elapsed().as_secs_f64();
            eprintln!("  {what}: {d}/{n} trials, {el:.0} s, eta {eta:.0} s");
        }
    })
}

/// The 95% Wilson score interval of `k` successes in `n` trials (falls in trials): unlike the
/// normal approximation it stays inside [0, 1] and means something at 0 or n successes.
pub fn wilson_interval_95(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n, z) = (k as f64, n as f64, 1.959_963_985);
    let p = k / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

#[cfg(test)]
mod tests {
    #[test]
    fn wilson_intervals_match_worked_values() {
        // 1 of 10: p = 0.1, z = 1.96: centre (0.1 + 0.19208) / 1.38415 = 0.21100, half
        // 1.96 / 1.38415 * sqrt(0.009 + 0.0096040) = 0.19314.
        let (lo, hi) = super::wilson_interval_95(1, 10);
        assert!(
            (lo - 0.01787).abs() < 1e-4 && (hi - 0.40415).abs() < 1e-4,
            "{lo} {hi}"
        );
        // None of 100 still leaves room for falls: up to 3.7%.
        let (lo, hi) = super::wilson_interval_95(0, 100);
        assert!(lo == 0.0 && (hi - 0.03699).abs() < 1e-4, "{lo} {hi}");
        assert_eq!(super::wilson_interval_95(0, 0), (0.0, 1.0));
    }
}
