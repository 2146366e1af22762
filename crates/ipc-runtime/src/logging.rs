//! Logging setup shared by every binary: `RUST_LOG` filters (default `info`), and
//! `SEEING_EYE_LOG_FORMAT=json` (or `--log-format json` where a binary offers it) switches to
//! one JSON object per line for machines.

use tracing_subscriber::EnvFilter;

/// Environment variable that selects the log format: `plain` (default) or `json`.
pub const LOG_FORMAT_ENV: &str = "SEEING_EYE_LOG_FORMAT";

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LogFormat {
    #[default]
    Plain,
    Json,
}

impl std::str::FromStr for LogFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "plain" | "text" => Ok(Self::Plain),
            "json" => Ok(Self::Json),
            other => Err(format!("unknown log format `{other}` (plain | json)")),
        }
    }
}

/// Installs the global tracing subscriber, logging to stderr. `format` overrides the
/// environment. Calling it twice is harmless (the second call does nothing).
pub fn init(format: Option<LogFormat>) {
    let format = format
        .or_else(|| {
            std::env::var(LOG_FORMAT_ENV)
                .ok()
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or_default();
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    use std::io::IsTerminal;
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal());
    let _ = match format {
        LogFormat::Plain => builder.with_target(false).try_init(),
        LogFormat::Json => builder.json().flatten_event(true).try_init(),
    };
    // iceoryx2 logs through tracing too; its info level is chatty about normal cleanup.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Warn);
}
