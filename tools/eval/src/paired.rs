//! Two controllers over the same push trials, compared trial by trial.
//!
//! `eval force-tolerance` draws each trial's push from its seed alone, so two controllers' CSVs
//! of one `--seed` hold the same pushes row for row. The proportions that fell then differ by
//! the trials one survived and the other did not, and McNemar's exact test on those discordant
//! trials says how often chance alone would split them so unevenly. Two rows 0.03 apart over
//! 1,000 trials are about two standard errors apart as independent samples, but paired they can
//! be far more (or less) certain than that.

use std::fmt::Write as _;

/// One trial of a force-tolerance CSV: what `compare` needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialRow {
    pub seed: u64,
    pub force_n: f64,
    pub direction_rad: f64,
    pub fell: bool,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PairedError {
    #[error("line {line}: {what}")]
    Parse { line: usize, what: String },
    #[error("no trials")]
    Empty,
    #[error("{a} trials against {b}: not the same run of trials")]
    Lengths { a: usize, b: usize },
    #[error("trial {row}: seed {seed_a}, push {force_a:.2} N at {dir_a:.4} rad against seed {seed_b}, {force_b:.2} N at {dir_b:.4} rad: not the same pushes (the same --seed and --trials?)")]
    Mismatch {
        row: usize,
        seed_a: u64,
        seed_b: u64,
        force_a: f64,
        force_b: f64,
        dir_a: f64,
        dir_b: f64,
    },
}

/// Reads `eval force-tolerance`'s CSV (`seed,force_n,direction_rad,...,fell,...`).
pub fn parse_csv(text: &str) -> Result<Vec<TrialRow>, PairedError> {
    let mut lines = text.lines().enumerate();
    let (_, header) = lines.next().ok_or(PairedError::Empty)?;
    let columns: Vec<&str> = header.split(',').map(str::trim).collect();
    let column = |name: &str| {
        columns
            .iter()
            .position(|c| *c == name)
            .ok_or_else(|| PairedError::Parse {
                line: 1,
                what: format!("no column `{name}` in the header"),
            })
    };
    let (seed, force, direction, fell) = (
        column("seed")?,
        column("force_n")?,
        column("direction_rad")?,
        column("fell")?,
    );
    let mut rows = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let field = |k: usize, name: &str| {
            fields.get(k).copied().ok_or_else(|| PairedError::Parse {
                line: i + 1,
                what: format!("no `{name}` field"),
            })
        };
        let bad = |name: &str, v: &str| PairedError::Parse {
            line: i + 1,
            what: format!("`{name}` is `{v}`"),
        };
        let s = field(seed, "seed")?;
        let f = field(force, "force_n")?;
        let d = field(direction, "direction_rad")?;
        let fl = field(fell, "fell")?;
        rows.push(TrialRow {
            seed: s.parse().map_err(|_| bad("seed", s))?,
            force_n: f
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| bad("force_n", f))?,
            direction_rad: d
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| bad("direction_rad", d))?,
            fell: match fl {
                "0" => false,
                "1" => true,
                _ => return Err(bad("fell", fl)),
            },
        });
    }
    if rows.is_empty() {
        return Err(PairedError::Empty);
    }
    Ok(rows)
}

/// The comparison of controller A against B over the same trials.
#[derive(Debug, Clone, PartialEq)]
pub struct Paired {
    pub trials: usize,
    pub fell_a: usize,
    pub fell_b: usize,
    /// Trials A fell in and B did not.
    pub only_a: usize,
    /// Trials B fell in and A did not.
    pub only_b: usize,
    /// McNemar's exact two-sided p-value on the discordant trials.
    pub p_value: f64,
    /// (lowest N, highest N, trials, A's share fell, B's) per push-force bin.
    pub bins: Vec<(f64, f64, usize, f64, f64)>,
}

/// Compares two runs of the same trials; errors when they are not the same pushes.
pub fn compare(a: &[TrialRow], b: &[TrialRow], bins: usize) -> Result<Paired, PairedError> {
    if a.is_empty() || b.is_empty() {
        return Err(PairedError::Empty);
    }
    if a.len() != b.len() {
        return Err(PairedError::Lengths {
            a: a.len(),
            b: b.len(),
        });
    }
    for (row, (x, y)) in a.iter().zip(b).enumerate() {
        // The CSV writes forces to 0.01 N and directions to 1e-4 rad.
        if x.seed != y.seed
            || (x.force_n - y.force_n).abs() > 0.006
            || (x.direction_rad - y.direction_rad).abs() > 6e-5
        {
            return Err(PairedError::Mismatch {
                row: row + 1,
                seed_a: x.seed,
                seed_b: y.seed,
                force_a: x.force_n,
                force_b: y.force_n,
                dir_a: x.direction_rad,
                dir_b: y.direction_rad,
            });
        }
    }
    let only_a = a.iter().zip(b).filter(|(x, y)| x.fell && !y.fell).count();
    let only_b = a.iter().zip(b).filter(|(x, y)| !x.fell && y.fell).count();
    let lo = a.iter().map(|t| t.force_n).fold(f64::INFINITY, f64::min);
    let hi = a
        .iter()
        .map(|t| t.force_n)
        .fold(f64::NEG_INFINITY, f64::max);
    let bins = bins.max(1);
    let width = ((hi - lo) / bins as f64).max(1e-9);
    let mut out_bins = Vec::new();
    for k in 0..bins {
        let (from, to) = (lo + k as f64 * width, lo + (k + 1) as f64 * width);
        let inside: Vec<usize> = (0..a.len())
            .filter(|&i| {
                let f = a[i].force_n;
                f >= from && (f < to || (k + 1 == bins && f <= hi))
            })
            .collect();
        if inside.is_empty() {
            continue;
        }
        let share = |t: &[TrialRow]| {
            inside.iter().filter(|&&i| t[i].fell).count() as f64 / inside.len() as f64
        };
        out_bins.push((from, to, inside.len(), share(a), share(b)));
    }
    Ok(Paired {
        trials: a.len(),
        fell_a: a.iter().filter(|t| t.fell).count(),
        fell_b: b.iter().filter(|t| t.fell).count(),
        only_a,
        only_b,
        p_value: mcnemar_exact_p(only_a, only_b),
        bins: out_bins,
    })
}

/// McNemar's exact two-sided test: the chance that n = `only_a + only_b` fair coin flips split
/// at least as unevenly as these did. 1 when there is no discordant trial.
pub fn mcnemar_exact_p(only_a: usize, only_b: usize) -> f64 {
    let n = only_a + only_b;
    let k = only_a.min(only_b);
    if n == 0 {
        return 1.0;
    }
    // Sum of C(n, i) / 2^n for i <= k, in logs: n reaches thousands.
    let ln_half_n = n as f64 * 0.5f64.ln();
    let mut ln_c = 0.0; // ln C(n, 0)
    let mut tail = 0.0;
    for i in 0..=k {
        if i > 0 {
            ln_c += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        tail += (ln_c + ln_half_n).exp();
    }
    (2.0 * tail).min(1.0)
}

/// The comparison as a person reads it.
pub fn report(p: &Paired, name_a: &str, name_b: &str) -> String {
    let n = p.trials as f64;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} trials, the same pushes: {name_a} fell {:.4}, {name_b} {:.4}",
        p.trials,
        p.fell_a as f64 / n,
        p.fell_b as f64 / n
    );
    let _ = writeln!(
        s,
        "fell in one only: {name_a} {}, {name_b} {}; McNemar exact two-sided p = {:.3e}",
        p.only_a, p.only_b, p.p_value
    );
    let _ = writeln!(s, "| push (N) | trials | {name_a} fell | {name_b} fell |");
    let _ = writeln!(s, "|---|---|---|---|");
    for (from, to, count, fa, fb) in &p.bins {
        let _ = writeln!(s, "| {from:.1}-{to:.1} | {count} | {fa:.3} | {fb:.3} |");
    }
    let _ = write!(
        s,
        "paired controller_a={name_a} controller_b={name_b} trials={} fell_a={:.4} fell_b={:.4} only_a={} only_b={} p={:.3e}",
        p.trials,
        p.fell_a as f64 / n,
        p.fell_b as f64 / n,
        p.only_a,
        p.only_b,
        p.p_value
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exact_test_matches_the_binomial_by_hand() {
        // 10 discordant trials all one way: 2 x (1/1024).
        assert!((mcnemar_exact_p(10, 0) - 2.0 / 1024.0).abs() < 1e-12);
        // 2 against 8: 2 x (1 + 10 + 45) / 1024.
        assert!((mcnemar_exact_p(2, 8) - 112.0 / 1024.0).abs() < 1e-12);
        assert_eq!(mcnemar_exact_p(5, 5), 1.0);
        assert_eq!(mcnemar_exact_p(0, 0), 1.0);
        // Large n stays finite and symmetric.
        let p = mcnemar_exact_p(27, 79);
        assert!(p > 0.0 && p < 1e-5, "{p}");
        assert_eq!(p, mcnemar_exact_p(79, 27));
    }

    fn rows(fell: &[bool]) -> Vec<TrialRow> {
        fell.iter()
            .enumerate()
            .map(|(i, &f)| TrialRow {
                seed: i as u64,
                force_n: 25.0 + i as f64,
                direction_rad: 0.1 * i as f64,
                fell: f,
            })
            .collect()
    }

    #[test]
    fn it_counts_the_trials_each_fell_in_alone() {
        let a = rows(&[true, true, false, false, true]);
        let b = rows(&[true, false, true, false, false]);
        let p = compare(&a, &b, 2).unwrap();
        assert_eq!((p.fell_a, p.fell_b, p.only_a, p.only_b), (3, 2, 2, 1));
        assert_eq!(p.bins.iter().map(|b| b.2).sum::<usize>(), 5);
    }

    #[test]
    fn other_pushes_are_refused() {
        let a = rows(&[true, false]);
        let mut b = rows(&[true, false]);
        b[1].force_n += 1.0;
        assert!(matches!(
            compare(&a, &b, 2),
            Err(PairedError::Mismatch { row: 2, .. })
        ));
        assert!(matches!(
            compare(&a, &b[..1], 2),
            Err(PairedError::Lengths { a: 2, b: 1 })
        ));
    }

    #[test]
    fn a_malformed_csv_names_the_line_and_the_field() {
        let text = "seed,force_n,direction_rad,duration_s,start_s,fell\n1,30.00,0.1,0.3,1.2,0\n2,31.00,0.2,0.3,1.2,maybe\n";
        assert_eq!(
            parse_csv(text),
            Err(PairedError::Parse {
                line: 3,
                what: "`fell` is `maybe`".into()
            })
        );
        assert!(matches!(
            parse_csv("seed,force_n\n1,2\n"),
            Err(PairedError::Parse { line: 1, .. })
        ));
        let ok = parse_csv("seed,force_n,direction_rad,fell\n7,40.5,1.0,1\n").unwrap();
        assert_eq!(
            ok,
            vec![TrialRow {
                seed: 7,
                force_n: 40.5,
                direction_rad: 1.0,
                fell: true
            }]
        );
    }
}
