//! `train plot`: a `train policy` run's CSV as an SVG of small panels, one per column,
//! against the iteration. Written by hand: a few polylines do not need a plotting crate.

use std::fmt::Write;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlotError {
    #[error("empty CSV: no header")]
    Empty,
    #[error("no column `iteration` in the header")]
    NoIteration,
    #[error("line {line}: {found} values, the header has {expected}")]
    Width {
        line: usize,
        found: usize,
        expected: usize,
    },
    #[error("line {line}, column {column}: `{value}` is not a number")]
    Number {
        line: usize,
        column: String,
        value: String,
    },
}

/// A column's name and its (iteration, value) points.
pub type Column = (String, Vec<(f64, f64)>);

/// The columns but `iteration`, NaN values left out.
pub fn parse(csv: &str) -> Result<Vec<Column>, PlotError> {
    let mut lines = csv.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .ok_or(PlotError::Empty)?
        .split(',')
        .map(|h| h.trim().to_string())
        .collect();
    let it = header
        .iter()
        .position(|h| h == "iteration")
        .ok_or(PlotError::NoIteration)?;
    let mut cols: Vec<Column> = header.iter().map(|h| (h.clone(), Vec::new())).collect();
    for (k, line) in lines.enumerate() {
        let values: Vec<&str> = line.split(',').map(str::trim).collect();
        if values.len() != header.len() {
            return Err(PlotError::Width {
                line: k + 2,
                found: values.len(),
                expected: header.len(),
            });
        }
        let num = |j: usize| -> Result<f64, PlotError> {
            values[j].parse::<f64>().map_err(|_| PlotError::Number {
                line: k + 2,
                column: header[j].clone(),
                value: values[j].to_string(),
            })
        };
        let x = num(it)?;
        for (j, col) in cols.iter_mut().enumerate() {
            let y = num(j)?;
            if y.is_finite() {
                col.1.push((x, y));
            }
        }
    }
    cols.remove(it);
    Ok(cols)
}

/// The SVG: a grid of panels, three across.
pub fn svg(csv: &str) -> Result<String, PlotError> {
    let cols = parse(csv)?;
    let (w, h, across) = (320.0, 180.0, 3usize);
    let rows = cols.len().div_ceil(across).max(1);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" font-family="sans-serif" font-size="11">"#,
        w * across as f64,
        h * rows as f64
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for (k, (name, pts)) in cols.iter().enumerate() {
        let (ox, oy) = ((k % across) as f64 * w, (k / across) as f64 * h);
        let (l, r, t, b) = (ox + 50.0, ox + w - 10.0, oy + 20.0, oy + h - 25.0);
        let _ = writeln!(
            out,
            r#"<text x="{}" y="{}" font-weight="bold">{name}</text>"#,
            ox + 50.0,
            oy + 14.0
        );
        let _ = writeln!(
            out,
            r##"<rect x="{l}" y="{t}" width="{}" height="{}" fill="none" stroke="#999"/>"##,
            r - l,
            b - t
        );
        if pts.is_empty() {
            let _ = writeln!(
                out,
                r##"<text x="{}" y="{}" fill="#999">no values</text>"##,
                l + 10.0,
                (t + b) / 2.0
            );
            continue;
        }
        let fold = |f: fn(f64, f64) -> f64, init: f64, sel: fn(&(f64, f64)) -> f64| {
            pts.iter().map(sel).fold(init, f)
        };
        let (x0, x1) = (
            fold(f64::min, f64::INFINITY, |p| p.0),
            fold(f64::max, f64::NEG_INFINITY, |p| p.0),
        );
        let (mut y0, mut y1) = (
            fold(f64::min, f64::INFINITY, |p| p.1),
            fold(f64::max, f64::NEG_INFINITY, |p| p.1),
        );
        if y1 - y0 < 1e-12 {
            y0 -= 0.5 * y0.abs().max(1e-6);
            y1 += 0.5 * y1.abs().max(1e-6);
        }
        let sx = |x: f64| {
            if x1 > x0 {
                l + (x - x0) / (x1 - x0) * (r - l)
            } else {
                (l + r) / 2.0
            }
        };
        let sy = |y: f64| b - (y - y0) / (y1 - y0) * (b - t);
        let path: Vec<String> = pts
            .iter()
            .map(|&(x, y)| format!("{:.1},{:.1}", sx(x), sy(y)))
            .collect();
        let _ = writeln!(
            out,
            r##"<polyline fill="none" stroke="#1f5fa8" stroke-width="1.2" points="{}"/>"##,
            path.join(" ")
        );
        for (y, yy) in [(y1, t + 4.0), (y0, b)] {
            let _ = writeln!(
                out,
                r#"<text x="{}" y="{yy}" text-anchor="end">{}</text>"#,
                l - 3.0,
                short(y)
            );
        }
        for (x, anchor) in [(x0, "start"), (x1, "end")] {
            let _ = writeln!(
                out,
                r#"<text x="{}" y="{}" text-anchor="{anchor}">{}</text>"#,
                sx(x),
                b + 13.0,
                short(x)
            );
        }
    }
    out.push_str("</svg>\n");
    Ok(out)
}

fn short(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-2..1e5).contains(&a) {
        format!("{v:.2e}")
    } else {
        format!("{v:.3}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}
