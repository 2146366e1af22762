//! TOML configuration loading with errors that name the file and the key.
//!
//! Parsing goes through serde (configs use `#[serde(deny_unknown_fields)]`), so a typo'd key
//! is an error with its line and column; semantic checks after parsing report the dotted key
//! path (`service[2].restart.max_backoff_ms`) through [`Invalid`].

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

/// Why a config file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    // The cause is in the message and not a `source`: anyhow's chain printed it twice.
    #[error("{}: cannot read: {error}", path.display())]
    Read {
        path: PathBuf,
        error: std::io::Error,
    },
    /// Syntax errors, unknown keys, wrong types: `message` carries the line, column and key.
    #[error("{}: {message}", path.display())]
    Parse {
        path: PathBuf,
        line: Option<usize>,
        message: String,
    },
    /// Parsed, but a value is out of range or inconsistent.
    #[error("{}: {}", path.display(), list(problems))]
    Invalid {
        path: PathBuf,
        problems: Vec<Invalid>,
    },
}

fn list(problems: &[Invalid]) -> String {
    problems
        .iter()
        .map(|p| p.to_string())
        .collect::<Vec<_>>()
        .join("; ")
}

/// One semantic problem: the dotted key and what is wrong with it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{key}`: {reason}")]
pub struct Invalid {
    pub key: String,
    pub reason: String,
}

impl Invalid {
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Semantic checks run after parsing. Report every problem at once, not just the first, each
/// under its key in the file (dotted for nested tables: [`validate_table`]). The one shape of
/// validation in the stack: configs, their tables, and values built in code ([`check`]).
pub trait Validate {
    fn validate(&self, problems: &mut Vec<Invalid>);
}

/// Checks `inner` as the table `key` of the file: its problems come out as `key.field` (or as
/// `key` for a problem of the table as a whole, reported with an empty key).
pub fn validate_table(problems: &mut Vec<Invalid>, key: &str, inner: &impl Validate) {
    let mut own = Vec::new();
    inner.validate(&mut own);
    problems.extend(own.into_iter().map(|i| Invalid {
        key: if i.key.is_empty() {
            key.to_string()
        } else {
            format!("{key}.{}", i.key)
        },
        reason: i.reason,
    }));
}

/// The problems of a value built in code (a command line's, a test's), as one message:
/// `key: reason; key: reason`.
pub fn check(value: &impl Validate) -> Result<(), String> {
    let mut problems = Vec::new();
    value.validate(&mut problems);
    if problems.is_empty() {
        return Ok(());
    }
    Err(problems
        .iter()
        .map(|i| {
            if i.key.is_empty() {
                i.reason.clone()
            } else {
                format!("{}: {}", i.key, i.reason)
            }
        })
        .collect::<Vec<_>>()
        .join("; "))
}

/// Reads, parses and validates a TOML file.
pub fn load<T: DeserializeOwned + Validate>(path: &Path) -> Result<T, ConfigError> {
    parse(path, &read(path)?)
}

/// A config file's text.
pub fn read(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|error| ConfigError::Read {
        path: path.into(),
        error,
    })
}

/// A TOML error in `text` (from `path`), with its line.
pub fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> ConfigError {
    ConfigError::Parse {
        path: path.into(),
        line: e
            .span()
            .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1),
        message: e.to_string().trim_end().to_string(),
    }
}

/// `value`, or its problems as the error of `path`.
pub fn validated<T: Validate>(path: &Path, value: T) -> Result<T, ConfigError> {
    let mut problems = Vec::new();
    value.validate(&mut problems);
    if problems.is_empty() {
        Ok(value)
    } else {
        Err(ConfigError::Invalid {
            path: path.into(),
            problems,
        })
    }
}

/// Parses and validates TOML text that came from `path` (named in errors).
pub fn parse<T: DeserializeOwned + Validate>(path: &Path, text: &str) -> Result<T, ConfigError> {
    let value: T = toml::from_str(text).map_err(|e| toml_error(path, text, &e))?;
    validated(path, value)
}

/// A check for finite values in a range; NaN fails it.
pub fn check_range(
    problems: &mut Vec<Invalid>,
    key: impl Into<String>,
    value: f64,
    min: f64,
    max: f64,
) {
    if !(value >= min && value <= max) {
        problems.push(Invalid::new(
            key,
            format!("{value} is outside [{min}, {max}]"),
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Demo {
        rate_hz: f64,
        #[serde(default)]
        name: String,
    }

    impl Validate for Demo {
        fn validate(&self, problems: &mut Vec<Invalid>) {
            check_range(problems, "rate_hz", self.rate_hz, 1.0, 1000.0);
        }
    }

    #[test]
    fn unknown_key_names_file_line_and_key() {
        let err =
            parse::<Demo>(Path::new("cfg/demo.toml"), "rate_hz = 5.0\nrat = 3\n").unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("cfg/demo.toml"), "{msg}");
        assert!(msg.contains("rat"), "{msg}");
        assert!(
            matches!(err, ConfigError::Parse { line: Some(2), .. }),
            "{err:?}"
        );
    }

    #[test]
    fn range_check_rejects_nan_and_names_key() {
        let err = parse::<Demo>(Path::new("d.toml"), "rate_hz = nan\n").unwrap_err();
        assert!(err.to_string().contains("`rate_hz`"), "{err}");
        let ok = parse::<Demo>(Path::new("d.toml"), "rate_hz = 50.0\nname = 'x'").unwrap();
        assert_eq!((ok.rate_hz, ok.name.as_str()), (50.0, "x"));
    }

    #[test]
    fn missing_file_names_the_file() {
        let err = load::<Demo>(Path::new("/nonexistent/x.toml")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/x.toml"), "{err}");
    }
}

/// Whether two paths name one file (compared after resolving links and `..`; paths that do
/// not resolve are compared as written). A stack names its map once (`[stack] map`) and the
/// processes that also read one from a scenario or a config check the two agree.
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}
