//! `train windows`: a `train policy` run's CSV summed over windows of iterations, so the
//! figures a closing note or docs/ quote (falls per simulated minute, the mean learning
//! rate and KL) come from a command rather than a throwaway script.
//!
//! Falls are normalised by simulated time, not by iteration: runs resumed with another batch
//! (48 x 24 against 96 x 48 environment steps per iteration) are only comparable that way.

use crate::plot::{self, Column, PlotError};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WindowsError {
    #[error(transparent)]
    Csv(#[from] PlotError),
    #[error("no column `{0}` in the header")]
    NoColumn(&'static str),
    #[error("a window of {0} iterations: it must be at least 1")]
    Every(u64),
    #[error("the policy step of {0} s: it must be positive")]
    PolicyDt(f64),
}

/// One window's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    /// The first iteration of the window (a multiple of `every`).
    pub from_iteration: u64,
    /// The last iteration the CSV has in it.
    pub to_iteration: u64,
    /// How many CSV rows fell in it.
    pub rows: usize,
    /// Environment steps the window's iterations took, all environments together.
    pub env_steps: u64,
    pub falls: f64,
    /// `falls` over the simulated time of `env_steps` policy steps.
    pub falls_per_sim_min: f64,
    pub mean_return: f64,
    pub tracking_error_m_s: f64,
    pub kl: f64,
    pub learning_rate: f64,
    pub steps_per_s: f64,
}

fn column<'a>(cols: &'a [Column], name: &'static str) -> Result<&'a [(f64, f64)], WindowsError> {
    cols.iter()
        .find(|(n, _)| n == name)
        .map(|(_, pts)| pts.as_slice())
        .ok_or(WindowsError::NoColumn(name))
}

/// The values of `pts` whose iteration lies in `[lo, hi)`.
fn in_window(pts: &[(f64, f64)], lo: f64, hi: f64) -> impl Iterator<Item = f64> + '_ {
    pts.iter()
        .filter(move |(x, _)| *x >= lo && *x < hi)
        .map(|(_, y)| *y)
}

fn mean_in(pts: &[(f64, f64)], lo: f64, hi: f64) -> f64 {
    let (sum, n) = in_window(pts, lo, hi).fold((0.0, 0usize), |(s, n), y| (s + y, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        sum / n as f64
    }
}

/// The CSV in windows of `every` iterations (aligned to multiples of it, so a run resumed at
/// 3,400 gives 3,400-3,499, 3,500-3,599, ...). `env_steps` is the CSV's running total after
/// each iteration; the first row's own steps are taken as the second row's (one run keeps
/// one batch).
pub fn windows(csv: &str, every: u64, policy_dt_s: f64) -> Result<Vec<Window>, WindowsError> {
    if every == 0 {
        return Err(WindowsError::Every(every));
    }
    if !(policy_dt_s > 0.0 && policy_dt_s.is_finite()) {
        return Err(WindowsError::PolicyDt(policy_dt_s));
    }
    let cols = plot::parse(csv)?;
    let steps = column(&cols, "env_steps")?;
    let falls = column(&cols, "falls")?;
    let ret = column(&cols, "mean_return")?;
    let tracking = column(&cols, "tracking_error_m_s")?;
    let kl = column(&cols, "kl")?;
    let lr = column(&cols, "learning_rate")?;
    let sps = column(&cols, "steps_per_s")?;

    // Each row's own steps from the running total.
    let mut own: Vec<(f64, f64)> = Vec::with_capacity(steps.len());
    for (k, &(it, total)) in steps.iter().enumerate() {
        let d = if k > 0 {
            total - steps[k - 1].1
        } else if steps.len() > 1 {
            steps[1].1 - total
        } else {
            total
        };
        own.push((it, d));
    }
    let mut out: Vec<Window> = Vec::new();
    let mut k = 0;
    while k < own.len() {
        let from = (own[k].0.max(0.0) as u64 / every) * every;
        let (lo, hi) = (from as f64, (from + every) as f64);
        let mut env_steps = 0.0;
        let mut rows = 0;
        let mut last = from;
        while k < own.len() && own[k].0 < hi {
            env_steps += own[k].1;
            last = own[k].0 as u64;
            rows += 1;
            k += 1;
        }
        let fell: f64 = in_window(falls, lo, hi).sum();
        let sim_min = env_steps * policy_dt_s / 60.0;
        out.push(Window {
            from_iteration: from,
            to_iteration: last,
            rows,
            env_steps: env_steps.max(0.0) as u64,
            falls: fell,
            falls_per_sim_min: if sim_min > 0.0 {
                fell / sim_min
            } else {
                f64::NAN
            },
            mean_return: mean_in(ret, lo, hi),
            tracking_error_m_s: mean_in(tracking, lo, hi),
            kl: mean_in(kl, lo, hi),
            learning_rate: mean_in(lr, lo, hi),
            steps_per_s: mean_in(sps, lo, hi),
        });
    }
    Ok(out)
}

/// The table `train windows` prints.
pub fn table(ws: &[Window]) -> String {
    use std::fmt::Write;
    let mut s = String::from(
        "iterations     rows  env steps   falls  falls/sim-min  return  tracking m/s  kl      lr       steps/s\n",
    );
    for w in ws {
        let _ = writeln!(
            s,
            "{:>5}-{:<6} {:>5} {:>10} {:>7} {:>14.2} {:>7.3} {:>13.3} {:>7.4} {:>8.1e} {:>8.0}",
            w.from_iteration,
            w.to_iteration,
            w.rows,
            w.env_steps,
            w.falls,
            w.falls_per_sim_min,
            w.mean_return,
            w.tracking_error_m_s,
            w.kl,
            w.learning_rate,
            w.steps_per_s
        );
    }
    s
}
