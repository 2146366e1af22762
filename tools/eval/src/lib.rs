//! Evaluations that drive the stack's libraries in-process, so that what is measured is
//! what runs. The `eval` binary's subcommands are thin shells over these.

pub mod demo;
pub mod force_tolerance;
pub mod localisation;
pub mod navigation;
pub mod paired;
pub mod tug_detection;
pub mod tug_signal;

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
