//! `eval robustness`: every controller on every simulated robot under every push kind, the
//! cells the shipped figures do not cover. A cell is [`crate::force_tolerance::evaluate`]
//! for one controller, one [`sim::Condition`] and one [`PushKind`]; it reports both fall
//! criteria with 95% Wilson intervals, drift and the trials' peak roll and pitch.

use plotters::prelude::*;

use crate::force_tolerance::{PushKind, Summary};
use crate::wilson_interval_95;

/// One cell's figures.
#[derive(Debug, Clone)]
pub struct Cell {
    pub controller: String,
    pub condition: sim::Condition,
    pub pushes: PushKind,
    pub trials: usize,
    pub fell_contact: usize,
    pub fell_tilt: usize,
    pub drift_mean_m: f64,
    pub drift_sd_m: f64,
    pub peak_roll_mean_rad: f64,
    pub peak_pitch_mean_rad: f64,
    pub peak_roll_max_rad: f64,
    pub peak_pitch_max_rad: f64,
    pub wall_s: f64,
}

impl Cell {
    pub fn from_summary(
        controller: &str,
        condition: sim::Condition,
        pushes: PushKind,
        s: &Summary,
    ) -> Cell {
        let (roll, pitch) = s.peak_roll_pitch_mean();
        let max = |f: &dyn Fn(&crate::force_tolerance::Trial) -> f64| {
            s.trials.iter().map(f).fold(0.0, f64::max)
        };
        Cell {
            controller: controller.to_string(),
            condition,
            pushes,
            trials: s.trials.len(),
            fell_contact: s.fell_count(),
            fell_tilt: s.fell_tilt_count(),
            drift_mean_m: s.drift_mean,
            drift_sd_m: s.drift_sd,
            peak_roll_mean_rad: roll,
            peak_pitch_mean_rad: pitch,
            peak_roll_max_rad: max(&|t| t.peak_roll_rad),
            peak_pitch_max_rad: max(&|t| t.peak_pitch_rad),
            wall_s: s.wall_s,
        }
    }

    pub fn share_contact(&self) -> f64 {
        self.fell_contact as f64 / self.trials.max(1) as f64
    }

    pub fn share_tilt(&self) -> f64 {
        self.fell_tilt as f64 / self.trials.max(1) as f64
    }

    /// The line each cell ends in (ci95: the interval of `fell_tilt`).
    pub fn line(&self) -> String {
        let (lo, hi) = wilson_interval_95(self.fell_tilt, self.trials);
        format!(
            "robustness controller={} condition={} pushes={} trials={} fell_contact={:.3} fell_tilt={:.3} ci95={lo:.3}..{hi:.3} drift_mean={:.3}",
            self.controller,
            self.condition.name(),
            self.pushes.name(),
            self.trials,
            self.share_contact(),
            self.share_tilt(),
            self.drift_mean_m
        )
    }
}

/// The cells as CSV, a row each.
pub fn csv(cells: &[Cell]) -> String {
    let mut out = String::from(
        "controller,condition,pushes,trials,fell_contact,fell_contact_lo,fell_contact_hi,fell_tilt,fell_tilt_lo,fell_tilt_hi,drift_mean_m,drift_sd_m,peak_roll_mean_rad,peak_pitch_mean_rad,peak_roll_max_rad,peak_pitch_max_rad,wall_s\n",
    );
    for c in cells {
        let (clo, chi) = wilson_interval_95(c.fell_contact, c.trials);
        let (tlo, thi) = wilson_interval_95(c.fell_tilt, c.trials);
        out.push_str(&format!(
            "{},{},{},{},{:.4},{clo:.4},{chi:.4},{:.4},{tlo:.4},{thi:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.1}\n",
            c.controller,
            c.condition.name(),
            c.pushes.name(),
            c.trials,
            c.share_contact(),
            c.share_tilt(),
            c.drift_mean_m,
            c.drift_sd_m,
            c.peak_roll_mean_rad,
            c.peak_pitch_mean_rad,
            c.peak_roll_max_rad,
            c.peak_pitch_max_rad,
            c.wall_s
        ));
    }
    out
}

#[derive(Debug, thiserror::Error)]
#[error("{file}, line {line}: {reason}")]
pub struct CsvError {
    pub file: String,
    pub line: usize,
    pub reason: String,
}

/// Cells back from the CSV [`csv`] writes (counts from the shares and the trial count), so
/// that cells run apart (one `eval robustness` per cell) make one table and one heat map.
pub fn parse_csv(file: &str, text: &str) -> Result<Vec<Cell>, CsvError> {
    let err = |line: usize, reason: String| CsvError {
        file: file.into(),
        line,
        reason,
    };
    let mut lines = text.lines().enumerate();
    let header: Vec<&str> = match lines.next() {
        Some((_, h)) => h.split(',').collect(),
        None => return Err(err(1, "empty file".into())),
    };
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| err(1, format!("no column `{name}`")))
    };
    let idx = [
        "controller",
        "condition",
        "pushes",
        "trials",
        "fell_contact",
        "fell_tilt",
        "drift_mean_m",
        "drift_sd_m",
        "peak_roll_mean_rad",
        "peak_pitch_mean_rad",
        "peak_roll_max_rad",
        "peak_pitch_max_rad",
        "wall_s",
    ]
    .map(col);
    let mut idx_ok = [0usize; 13];
    for (i, r) in idx.into_iter().enumerate() {
        idx_ok[i] = r?;
    }
    let mut cells = Vec::new();
    for (n, row) in lines {
        let line = n + 1;
        if row.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = row.split(',').collect();
        let get = |k: usize| {
            f.get(idx_ok[k])
                .copied()
                .ok_or_else(|| err(line, format!("no column {}", idx_ok[k] + 1)))
        };
        let num = |k: usize| -> Result<f64, CsvError> {
            let v = get(k)?;
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| err(line, format!("`{v}` is not a number")))
        };
        // A cell where every trial fell has no drift to average: its CSV says NaN.
        let drift = |k: usize| -> Result<f64, CsvError> {
            match get(k)? {
                "NaN" => Ok(f64::NAN),
                _ => num(k),
            }
        };
        let condition = <sim::Condition as clap::ValueEnum>::from_str(get(1)?, false)
            .map_err(|e| err(line, format!("condition: {e}")))?;
        let pushes = <PushKind as clap::ValueEnum>::from_str(get(2)?, false)
            .map_err(|e| err(line, format!("pushes: {e}")))?;
        let trials = get(3)?
            .parse::<usize>()
            .map_err(|e| err(line, format!("trials: {e}")))?;
        let count = |share: f64| (share * trials as f64).round() as usize;
        cells.push(Cell {
            controller: get(0)?.to_string(),
            condition,
            pushes,
            trials,
            fell_contact: count(num(4)?),
            fell_tilt: count(num(5)?),
            drift_mean_m: drift(6)?,
            drift_sd_m: drift(7)?,
            peak_roll_mean_rad: num(8)?,
            peak_pitch_mean_rad: num(9)?,
            peak_roll_max_rad: num(10)?,
            peak_pitch_max_rad: num(11)?,
            wall_s: num(12)?,
        });
    }
    Ok(cells)
}

/// The table as Markdown: a row per controller and condition, a column per push kind,
/// each `fell_tilt [ci95] / fell_contact`.
pub fn markdown(cells: &[Cell]) -> String {
    let (rows, kinds) = axes(cells);
    let mut out = String::from("| controller | condition |");
    for k in &kinds {
        out.push_str(&format!(" {} |", k.name()));
    }
    out.push_str("\n|---|---|");
    out.push_str(&"---|".repeat(kinds.len()));
    out.push('\n');
    for (ctrl, cond) in &rows {
        out.push_str(&format!("| {ctrl} | {} |", cond.name()));
        for k in &kinds {
            match find(cells, ctrl, *cond, *k) {
                Some(c) => {
                    let (lo, hi) = wilson_interval_95(c.fell_tilt, c.trials);
                    out.push_str(&format!(
                        " {:.3} [{lo:.3}, {hi:.3}] / {:.3} |",
                        c.share_tilt(),
                        c.share_contact()
                    ));
                }
                None => out.push_str(" |"),
            }
        }
        out.push('\n');
    }
    out
}

fn find<'a>(
    cells: &'a [Cell],
    controller: &str,
    condition: sim::Condition,
    pushes: PushKind,
) -> Option<&'a Cell> {
    cells
        .iter()
        .find(|c| c.controller == controller && c.condition == condition && c.pushes == pushes)
}

/// The rows (controller, condition) and columns (push kinds) in first-seen order.
fn axes(cells: &[Cell]) -> (Vec<(String, sim::Condition)>, Vec<PushKind>) {
    let mut rows: Vec<(String, sim::Condition)> = Vec::new();
    let mut kinds: Vec<PushKind> = Vec::new();
    for c in cells {
        if !rows
            .iter()
            .any(|(n, k)| *n == c.controller && *k == c.condition)
        {
            rows.push((c.controller.clone(), c.condition));
        }
        if !kinds.contains(&c.pushes) {
            kinds.push(c.pushes);
        }
    }
    (rows, kinds)
}

#[derive(Debug, thiserror::Error)]
#[error("drawing the heat map: {0}")]
pub struct PlotError(String);

/// A heat map of `fell_tilt`: a row per controller and condition, a column per push kind,
/// white at 0 to dark red at the largest share, each cell labelled with its share and
/// interval.
pub fn heat_map_svg(cells: &[Cell]) -> Result<String, PlotError> {
    let (rows, kinds) = axes(cells);
    let (label_w, cell_w, cell_h, top) = (190u32, 150u32, 34u32, 60u32);
    let width = label_w + cell_w * kinds.len().max(1) as u32 + 20;
    let height = top + cell_h * rows.len().max(1) as u32 + 50;
    let worst = cells.iter().map(Cell::share_tilt).fold(0.05, f64::max);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        let e = |e: DrawingAreaErrorKind<_>| PlotError(e.to_string());
        root.fill(&WHITE).map_err(e)?;
        let trials: Vec<usize> = cells.iter().map(|c| c.trials).collect();
        let (tmin, tmax) = (
            trials.iter().min().copied().unwrap_or(0),
            trials.iter().max().copied().unwrap_or(0),
        );
        let n = if tmin == tmax {
            format!("{tmin}")
        } else {
            format!("{tmin}-{tmax}")
        };
        root.draw(&Text::new(
            format!(
                "eval robustness: share that failed the authors' tilt check ({n} trials a cell)"
            ),
            (10, 10),
            ("sans-serif", 15).into_font(),
        ))
        .map_err(e)?;
        root.draw(&Text::new(
            "in each cell: fell_tilt [95% interval]; colour scales to the worst cell",
            (10, 30),
            ("sans-serif", 11).into_font().color(&RGBColor(90, 90, 90)),
        ))
        .map_err(e)?;
        for (j, k) in kinds.iter().enumerate() {
            let x = (label_w + j as u32 * cell_w + 6) as i32;
            root.draw(&Text::new(
                format!("pushes: {}", k.name()),
                (x, top as i32 - 14),
                ("sans-serif", 12).into_font(),
            ))
            .map_err(e)?;
        }
        for (i, (ctrl, cond)) in rows.iter().enumerate() {
            let y = (top + i as u32 * cell_h) as i32;
            root.draw(&Text::new(
                format!("{ctrl} / {}", cond.name()),
                (8, y + cell_h as i32 / 2 - 6),
                ("sans-serif", 12).into_font(),
            ))
            .map_err(e)?;
            for (j, k) in kinds.iter().enumerate() {
                let x = (label_w + j as u32 * cell_w) as i32;
                let Some(c) = find(cells, ctrl, *cond, *k) else {
                    continue;
                };
                let v = (c.share_tilt() / worst).clamp(0.0, 1.0);
                let colour = RGBColor(
                    (255.0 - 75.0 * v) as u8,
                    (255.0 - 235.0 * v) as u8,
                    (255.0 - 225.0 * v) as u8,
                );
                root.draw(&Rectangle::new(
                    [(x, y), (x + cell_w as i32 - 2, y + cell_h as i32 - 2)],
                    colour.filled(),
                ))
                .map_err(e)?;
                let (lo, hi) = wilson_interval_95(c.fell_tilt, c.trials);
                let ink = if v > 0.55 { WHITE } else { BLACK };
                root.draw(&Text::new(
                    format!("{:.3} [{lo:.2}, {hi:.2}]", c.share_tilt()),
                    (x + 8, y + cell_h as i32 / 2 - 6),
                    ("sans-serif", 12).into_font().color(&ink),
                ))
                .map_err(e)?;
            }
        }
        root.present().map_err(e)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(controller: &str, condition: sim::Condition, pushes: PushKind, tilt: usize) -> Cell {
        Cell {
            controller: controller.into(),
            condition,
            pushes,
            trials: 100,
            fell_contact: tilt / 2,
            fell_tilt: tilt,
            drift_mean_m: 0.2,
            drift_sd_m: 0.1,
            peak_roll_mean_rad: 0.1,
            peak_pitch_mean_rad: 0.05,
            peak_roll_max_rad: 0.5,
            peak_pitch_max_rad: 0.3,
            wall_s: 1.0,
        }
    }

    #[test]
    fn cells_come_back_from_their_csv() {
        let cells = vec![
            cell("mpc", sim::Condition::Ideal, PushKind::Paper, 1),
            cell(
                "learned-no-est",
                sim::Condition::Latency5ms,
                PushKind::Double,
                37,
            ),
        ];
        let back = parse_csv("cells.csv", &csv(&cells)).expect("parses");
        assert_eq!(back.len(), 2);
        for (a, b) in cells.iter().zip(&back) {
            assert_eq!(
                (
                    &a.controller,
                    a.condition,
                    a.pushes,
                    a.trials,
                    a.fell_contact,
                    a.fell_tilt
                ),
                (
                    &b.controller,
                    b.condition,
                    b.pushes,
                    b.trials,
                    b.fell_contact,
                    b.fell_tilt
                )
            );
            assert!((a.drift_mean_m - b.drift_mean_m).abs() < 1e-4);
        }
        // Every trial fallen: no drift, and the cell still reads back.
        let mut all_fell = cell("learned", sim::Condition::Payload, PushKind::Paper, 100);
        all_fell.drift_mean_m = f64::NAN;
        all_fell.drift_sd_m = f64::NAN;
        let back = parse_csv("cells.csv", &csv(&[all_fell])).expect("NaN drift parses");
        assert!(back[0].drift_mean_m.is_nan() && back[0].fell_tilt == 100);
        let text = csv(&cells);
        let mut rows: Vec<String> = text.lines().map(String::from).collect();
        let mut fields: Vec<&str> = rows[1].split(',').collect();
        fields[12] = "NaN"; // peak_roll_mean_rad
        rows[1] = fields.join(",");
        let e = parse_csv("cells.csv", &rows.join("\n"))
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains("NaN"), "NaN only where drift is: {e}");
        let bad = csv(&cells).replace("ideal", "moon");
        let e = parse_csv("cells.csv", &bad).unwrap_err().to_string();
        assert!(
            e.contains("cells.csv, line 2") && e.contains("condition"),
            "{e}"
        );
    }

    #[test]
    fn a_cell_line_carries_the_tilt_interval() {
        let c = cell("mpc", sim::Condition::Hard, PushKind::Double, 10);
        let line = c.line();
        // 10 of 100: Wilson 0.0552..0.1744.
        assert!(line.contains("fell_tilt=0.100 ci95=0.055..0.174"), "{line}");
        assert!(line.contains("condition=hard pushes=double"), "{line}");
        assert!(line.contains("fell_contact=0.050"), "{line}");
    }

    #[test]
    fn the_table_and_map_have_a_row_per_controller_and_condition() {
        let cells = vec![
            cell("mpc", sim::Condition::Ideal, PushKind::Paper, 1),
            cell("mpc", sim::Condition::Ideal, PushKind::Handle, 4),
            cell("mpc", sim::Condition::Hard, PushKind::Paper, 30),
            cell("learned", sim::Condition::Hard, PushKind::Paper, 60),
        ];
        let md = markdown(&cells);
        assert_eq!(md.lines().count(), 2 + 3, "{md}");
        assert!(md.contains("| learned | hard | 0.600"), "{md}");
        // A cell that was not run stays empty rather than borrowing another's figure.
        assert!(
            md.lines()
                .any(|l| l.starts_with("| mpc | hard | 0.300") && l.ends_with("| |")),
            "{md}"
        );
        let svg = heat_map_svg(&cells).expect("svg");
        assert!(svg.starts_with("<svg"), "{}", &svg[..80.min(svg.len())]);
        assert!(svg.contains("learned / hard") && svg.contains("pushes: handle"));
        // The worst cell is the darkest.
        assert!(
            svg.contains("#B4141E") || svg.to_lowercase().contains("#b4141e"),
            "no darkest fill"
        );
    }
}
