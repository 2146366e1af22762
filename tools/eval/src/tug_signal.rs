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

#[cfg(test)]
mod tests {
    use super::*;

    fn file(name: &str, text: &str) -> std::path::PathBuf {
        let p = std::env::temp_dir().join(format!("tug-signal-{}-{name}", std::process::id()));
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn reads_plain_values_headers_and_columns() {
        let p = file("plain", "0.1\n-0.2\n\n0.3\n");
        assert_eq!(read_signal(&p, None).unwrap(), vec![0.1, -0.2, 0.3]);
        let p = file("header", "fy\n0.5\n");
        assert_eq!(read_signal(&p, None).unwrap(), vec![0.5]);
        let p = file("columns", "t,fy\n0.00,1.5\n0.02,-1.5\n");
        assert_eq!(read_signal(&p, Some("fy")).unwrap(), vec![1.5, -1.5]);
    }

    #[test]
    fn errors_name_the_file_and_line() {
        let p = file("bad", "0.1\nabc\n");
        let e = read_signal(&p, None).unwrap_err().to_string();
        assert!(e.contains(":2:") && e.contains("abc"), "{e}");
        let p = file("nocol", "t,fy\n0,1\n");
        let e = read_signal(&p, Some("fx")).unwrap_err().to_string();
        assert!(e.contains("no column `fx`") && e.contains("t, fy"), "{e}");
        let p = file("short", "t,fy\n0\n");
        assert!(read_signal(&p, Some("fy")).is_err());
    }
}
