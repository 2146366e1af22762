//! `train windows` sums a run's CSV over windows of iterations; the figures here are worked by
//! hand from the rows.

use train::windows::{table, windows, WindowsError};

const HEADER: &str =
    "iteration,env_steps,steps_per_s,mean_return,falls,kl,learning_rate,tracking_error_m_s";

fn csv(rows: &[(u64, u64, f64)]) -> String {
    // (iteration, env_steps running total, falls); the rest: return = iteration, kl 0.01,
    // lr 1e-5, tracking 0.2, steps/s 1000.
    let mut s = format!("{HEADER}\n");
    for &(it, steps, falls) in rows {
        s += &format!("{it},{steps},1000,{it},{falls},0.01,1e-5,0.2\n");
    }
    s
}

#[test]
fn falls_are_counted_per_simulated_minute_of_each_window() {
    // 100 steps an iteration at 0.02 s: 2 s of simulated time per iteration.
    let text = csv(&[
        (0, 100, 1.0),
        (1, 200, 2.0),
        (2, 300, 3.0),
        (3, 400, 4.0),
        (4, 500, 5.0),
    ]);
    let ws = windows(&text, 2, 0.02).unwrap();
    assert_eq!(ws.len(), 3);
    // 3 falls in 4 s, 7 in 4 s, 5 in 2 s.
    assert_eq!(
        (ws[0].from_iteration, ws[0].to_iteration, ws[0].rows),
        (0, 1, 2)
    );
    assert_eq!(ws[0].env_steps, 200);
    assert!((ws[0].falls_per_sim_min - 45.0).abs() < 1e-9);
    assert!((ws[1].falls_per_sim_min - 105.0).abs() < 1e-9);
    assert!((ws[2].falls_per_sim_min - 150.0).abs() < 1e-9);
    assert!((ws[1].mean_return - 2.5).abs() < 1e-12);
    assert!((ws[2].tracking_error_m_s - 0.2).abs() < 1e-12);
    let t = table(&ws);
    assert_eq!(t.lines().count(), 4);
    assert!(t.contains("105.00"), "{t}");
}

#[test]
fn a_resumed_run_starts_mid_window_and_its_first_row_counts_its_own_steps() {
    // Resumed at iteration 3 with 4,608 steps per iteration; the total carries the chain's
    // earlier steps (1,000), which are not this window's.
    let text = csv(&[(3, 5608, 2.0), (4, 10216, 2.0), (5, 14824, 2.0)]);
    let ws = windows(&text, 4, 0.02).unwrap();
    assert_eq!(ws.len(), 2);
    assert_eq!((ws[0].from_iteration, ws[0].to_iteration), (0, 3));
    assert_eq!(ws[0].env_steps, 4608);
    assert_eq!(ws[1].env_steps, 2 * 4608);
    // 4 falls in 2 x 4,608 x 0.02 s = 184.32 s.
    assert!((ws[1].falls_per_sim_min - 4.0 / (184.32 / 60.0)).abs() < 1e-9);
}

#[test]
fn bad_arguments_and_csvs_are_named() {
    let text = csv(&[(0, 100, 1.0)]);
    assert_eq!(windows(&text, 0, 0.02), Err(WindowsError::Every(0)));
    assert_eq!(windows(&text, 10, 0.0), Err(WindowsError::PolicyDt(0.0)));
    assert_eq!(
        windows("iteration,env_steps\n0,100\n", 10, 0.02),
        Err(WindowsError::NoColumn("falls"))
    );
    assert!(matches!(
        windows("iteration,falls\n0,x\n", 10, 0.02),
        Err(WindowsError::Csv(_))
    ));
}
