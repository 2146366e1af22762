//! `eval tug-signal FILE`: the tug detector over a recorded signal, so a user can check it
//! on their own robot's recordings.

use std::path::Path;

use anyhow::{bail, Context, Result};

/// Reads one column of numbers from a CSV: with `column`, the first line is a header naming
/// the columns; without, one value per line (a first line that is not a number is taken as
/// a header). Errors name the file and the line.
pub fn read_signal(path: &Path, column: Option<&str>) -> Result<Vec<f32>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let mut out = Vec::new();
    let index = match column {
        Some(name) => {
            let (_, header) = lines
                .next()
                .with_context(|| format!("{}: empty file", path.display()))?;
            let cols: Vec<&str> = header.split(',').map(str::trim).collect();
            Some(cols.iter().position(|c| *c == name).with_context(|| {
                format!(
                    "{}: no column `{name}` in the header (columns: {})",
                    path.display(),
                    cols.join(", ")
                )
            })?)
        }
        None => None,
    };
    for (n, line) in lines {
        let field = match index {
            Some(i) => line.split(',').nth(i).map(str::trim).with_context(|| {
                format!("{}:{}: fewer than {} columns", path.display(), n + 1, i + 1)
            })?,
            None => line.trim(),
        };
        match field.parse::<f32>() {
            Ok(v) if v.is_finite() => out.push(v),
            Ok(_) => bail!("{}:{}: `{field}` is not finite", path.display(), n + 1),
            Err(_) if index.is_none() && out.is_empty() && n == 0 => {} // a header
            Err(_) => bail!("{}:{}: `{field}` is not a number", path.display(), n + 1),
        }
    }
    if out.is_empty() {
        bail!("{}: no values", path.display());
    }
    Ok(out)
}
