//! `eval tug-sweep`: the tug detector's settings chosen offline, on the signals of walks
//! recorded by `eval demo --tuning --signals DIR`. Each setting runs over every walk's
//! estimate and is scored against the tugs the person gave: a hit is a detection of the
//! tug's side peaking within the tug or the second after it, anything else is false.
//!
//! A replay, not a walk: the recorded walk went where the stack's detector of the day sent
//! it, so a setting is judged on the signal that walk produced. What it measures well is
//! how often each setting fires where nobody tugged, which is what turns the guide wrong.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use intent::tug::{detect_all, TugDetectorConfig};
use intent::Side;

use crate::demo::SIGNAL_HEADER;

/// A detection peaking this long before a tug begins still belongs to it (s): the
/// estimator's window lets the estimate lead the force by a sample or two.
pub const HIT_BEFORE_S: f64 = 0.2;
/// ... and this long after it ends (s): the estimate lags the force by its window.
pub const HIT_AFTER_S: f64 = 1.0;

/// A tug the person gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GivenTug {
    pub start_s: f64,
    pub end_s: f64,
    pub side: Side,
}

/// One recorded walk.
#[derive(Debug, Clone)]
pub struct Walk {
    pub seed: u64,
    pub path: PathBuf,
    pub t_s: Vec<f64>,
    pub estimate: Vec<f32>,
    pub tugs: Vec<GivenTug>,
}

/// Reads a walk's signal file (the columns of [`SIGNAL_HEADER`]); its seed from the name
/// `walk-SEED.csv`. Errors name the file and the line.
pub fn read_walk(path: &Path) -> Result<Walk> {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let seed: u64 = name
        .strip_prefix("walk-")
        .and_then(|n| n.strip_suffix(".csv"))
        .and_then(|n| n.parse().ok())
        .with_context(|| format!("{}: not named walk-SEED.csv", path.display()))?;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines().enumerate();
    let header = lines.next().map(|(_, l)| l.trim()).unwrap_or("");
    let cols: Vec<&str> = header.split(',').collect();
    let col = |name: &str| {
        cols.iter().position(|c| *c == name).with_context(|| {
            format!(
                "{}: no column `{name}` (the header should be `{SIGNAL_HEADER}`)",
                path.display()
            )
        })
    };
    let (ti, ei, gi) = (col("t_s")?, col("estimate_y")?, col("tug_y_n")?);
    let mut walk = Walk {
        seed,
        path: path.to_path_buf(),
        t_s: Vec::new(),
        estimate: Vec::new(),
        tugs: Vec::new(),
    };
    let mut open: Option<GivenTug> = None;
    for (n, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        let number = |i: usize, what: &str| -> Result<f64> {
            let f = fields.get(i).map(|f| f.trim()).unwrap_or("");
            match f.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => bail!("{}:{}: {what} `{f}` is not a number", path.display(), n + 1),
            }
        };
        let (t, e, g) = (
            number(ti, "t_s")?,
            number(ei, "estimate_y")?,
            number(gi, "tug_y_n")?,
        );
        let side = (g != 0.0).then_some(if g > 0.0 { Side::Left } else { Side::Right });
        match (open.as_mut(), side) {
            (Some(o), Some(s)) if o.side == s => o.end_s = t,
            (_, s) => {
                walk.tugs.extend(open.take());
                open = s.map(|side| GivenTug {
                    start_s: t,
                    end_s: t,
                    side,
                });
            }
        }
        walk.t_s.push(t);
        walk.estimate.push(e as f32);
    }
    walk.tugs.extend(open);
    if walk.t_s.is_empty() {
        bail!("{}: no samples", path.display());
    }
    Ok(walk)
}

/// Every `walk-*.csv` in `dir`, refusing any walked on evaluation seeds: settings are chosen
/// on tuning walks only (`eval demo --tuning`), so no evaluation judges what it tuned.
pub fn read_walks(dir: &Path) -> Result<Vec<Walk>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("walk-") && n.ends_with(".csv"))
        })
        .collect();
    paths.sort();
    if paths.is_empty() {
        bail!(
            "{}: no walk-SEED.csv files (record them with `eval demo --tuning --seed S --signals {}`)",
            dir.display(),
            dir.display()
        );
    }
    let walks: Vec<Walk> = paths.iter().map(|p| read_walk(p)).collect::<Result<_>>()?;
    if let Some(w) = walks
        .iter()
        .find(|w| sim::seeds::EVALUATION.contains(&w.seed))
    {
        bail!(
            "{}: walked on evaluation seed {}; choose settings on tuning walks only (`eval demo --tuning`)",
            w.path.display(),
            w.seed
        );
    }
    Ok(walks)
}

/// How one setting does over the walks.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Score {
    pub walks: usize,
    pub tugs: usize,
    /// Tugs detected on their side.
    pub hits: usize,
    /// Detections no tug explains, or of the side opposite the tug they fall in.
    pub false_detections: usize,
    /// Walks with every tug hit and nothing false.
    pub clean_walks: usize,
    pub minutes: f64,
}

impl Score {
    /// Tugs missed plus detections false: at a decision point either turns the guide wrong.
    pub fn errors(&self) -> usize {
        self.tugs - self.hits + self.false_detections
    }

    pub fn hit_rate(&self) -> f64 {
        if self.tugs == 0 {
            0.0
        } else {
            self.hits as f64 / self.tugs as f64
        }
    }

    pub fn false_per_minute(&self) -> f64 {
        if self.minutes > 0.0 {
            self.false_detections as f64 / self.minutes
        } else {
            0.0
        }
    }
}

/// Judges one walk's detections: (hits, false detections).
fn judge(walk: &Walk, config: TugDetectorConfig) -> (usize, usize) {
    let found = detect_all(&walk.estimate, config);
    let mut hit = vec![false; walk.tugs.len()];
    let mut false_detections = 0;
    for d in &found {
        let t = walk.t_s[(d.sample as usize).min(walk.t_s.len() - 1)];
        let within = walk
            .tugs
            .iter()
            .position(|g| t >= g.start_s - HIT_BEFORE_S && t <= g.end_s + HIT_AFTER_S);
        match within {
            Some(k) if walk.tugs[k].side == d.side && !hit[k] => hit[k] = true,
            _ => false_detections += 1,
        }
    }
    (hit.iter().filter(|h| **h).count(), false_detections)
}

/// Scores `config` over `walks`.
pub fn score(walks: &[Walk], config: TugDetectorConfig) -> Score {
    let mut s = Score {
        walks: walks.len(),
        ..Score::default()
    };
    for w in walks {
        let (hits, false_detections) = judge(w, config);
        s.tugs += w.tugs.len();
        s.hits += hits;
        s.false_detections += false_detections;
        s.clean_walks += usize::from(hits == w.tugs.len() && false_detections == 0);
        s.minutes += (w.t_s.last().unwrap_or(&0.0) - w.t_s[0]) / 60.0;
    }
    s
}

/// The settings a sweep tries: every combination of the lists, the rest from `base`.
#[derive(Debug, Clone)]
pub struct Grid {
    pub deltas: Vec<f32>,
    pub min_peaks: Vec<f32>,
    pub refractories: Vec<usize>,
    pub subtract_median: Vec<bool>,
}

impl Grid {
    pub fn settings(&self, base: TugDetectorConfig) -> Vec<TugDetectorConfig> {
        let mut out = Vec::new();
        for &delta in &self.deltas {
            for &min_peak in &self.min_peaks {
                for &refractory in &self.refractories {
                    for &subtract_median in &self.subtract_median {
                        out.push(TugDetectorConfig {
                            delta,
                            min_peak,
                            refractory,
                            subtract_median,
                            ..base
                        });
                    }
                }
            }
        }
        out
    }
}

/// Best first: the fewest errors, then the most clean walks, then the fewest false
/// detections (a miss leaves the walk going straight, which a person can tug again).
pub fn rank(scored: &mut [(TugDetectorConfig, Score)]) {
    scored.sort_by(|a, b| {
        a.1.errors()
            .cmp(&b.1.errors())
            .then(b.1.clean_walks.cmp(&a.1.clean_walks))
            .then(a.1.false_detections.cmp(&b.1.false_detections))
    });
}

/// The sweep as CSV, one row per setting.
pub fn csv(scored: &[(TugDetectorConfig, Score)]) -> String {
    let mut s = String::from(
        "delta,min_peak,refractory,subtract_median,lookahead,window,recent,every,first_peak,walks,tugs,hits,false_detections,clean_walks,false_per_min\n",
    );
    for (c, r) in scored {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.3}\n",
            c.delta,
            c.min_peak,
            c.refractory,
            c.subtract_median,
            c.lookahead,
            c.window,
            c.recent,
            c.every,
            c.first_peak,
            r.walks,
            r.tugs,
            r.hits,
            r.false_detections,
            r.clean_walks,
            r.false_per_minute()
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        std::fs::create_dir_all(dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    fn dir(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("tug-sweep-{}-{name}", std::process::id()))
    }

    /// 20 s at 50 Hz with a constant offset, and a half-sine LEFT tug of `peak` at 10 s.
    fn walk_text(offset: f32, peak: f32, noise: f32) -> String {
        let mut s = format!("{SIGNAL_HEADER}\n");
        for i in 0..1000 {
            let t = i as f64 * 0.02;
            let tug = (10.0..10.4).contains(&t);
            let bump = if (10.0..10.6).contains(&t) {
                peak * (std::f64::consts::PI * (t - 10.0) / 0.6).sin() as f32
            } else {
                0.0
            };
            // A deterministic wobble: walking noise whose troughs reach -noise.
            let wobble = noise * ((i as f32) * 0.9).sin();
            s.push_str(&format!(
                "{t:.3},{:.5},{},0,0,0.5,0\n",
                offset + bump + wobble,
                if tug { 40.0 } else { 0.0 }
            ));
        }
        s
    }

    #[test]
    fn reads_tugs_as_spans_and_names_bad_lines() {
        let d = dir("read");
        let p = write(&d, "walk-17.csv", &walk_text(0.0, 0.5, 0.05));
        let w = read_walk(&p).unwrap();
        assert_eq!(w.seed, 17);
        assert_eq!(w.t_s.len(), 1000);
        assert_eq!(w.tugs.len(), 1);
        assert_eq!(w.tugs[0].side, Side::Left);
        assert!((w.tugs[0].start_s - 10.0).abs() < 1e-9, "{:?}", w.tugs);
        assert!((w.tugs[0].end_s - 10.38).abs() < 1e-9, "{:?}", w.tugs);

        let bad = write(
            &d,
            "walk-18.csv",
            &format!("{SIGNAL_HEADER}\n0.0,0.1,0,0,0,0,0\n0.02,x,0,0,0,0,0\n"),
        );
        let e = format!("{:#}", read_walk(&bad).unwrap_err());
        assert!(
            e.contains("walk-18.csv:3") && e.contains("estimate_y"),
            "{e}"
        );
        let misnamed = write(&d, "walk.csv", &walk_text(0.0, 0.5, 0.0));
        assert!(format!("{:#}", read_walk(&misnamed).unwrap_err()).contains("walk-SEED"));
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn refuses_walks_on_evaluation_seeds() {
        let d = dir("seeds");
        write(&d, "walk-5000.csv", &walk_text(0.0, 0.5, 0.0));
        assert_eq!(read_walks(&d).unwrap().len(), 1);
        write(&d, "walk-1000000003.csv", &walk_text(0.0, 0.5, 0.0));
        let e = format!("{:#}", read_walks(&d).unwrap_err());
        assert!(e.contains("1000000003") && e.contains("tuning"), "{e}");
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn the_median_keeps_a_standing_offset_from_making_false_tugs() {
        // An estimate sitting 0.12 to the right, walking noise of +-0.2: its troughs reach
        // -0.32, past a 0.3 min peak; judged from the median they stay at -0.2.
        let d = dir("median");
        let p = write(&d, "walk-5.csv", &walk_text(-0.12, 0.4, 0.2));
        let walks = vec![read_walk(&p).unwrap()];
        let base = TugDetectorConfig {
            delta: 0.3,
            min_peak: 0.3,
            refractory: 75,
            first_peak: true,
            ..TugDetectorConfig::default()
        };
        let plain = score(&walks, base);
        let centred = score(
            &walks,
            TugDetectorConfig {
                subtract_median: true,
                ..base
            },
        );
        assert!(plain.false_detections > 0, "{plain:?}");
        assert_eq!(
            (centred.hits, centred.false_detections),
            (1, 0),
            "{centred:?}"
        );
        assert_eq!(centred.clean_walks, 1);
        std::fs::remove_dir_all(&d).ok();
    }
}
