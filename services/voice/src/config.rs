//! `config/voice.toml` and the phrase file it names.

use std::path::{Path, PathBuf};

use ipc_runtime::config::{check_range, ConfigError, Invalid, Validate};
use serde::Deserialize;

/// The voice process's settings.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VoiceConfig {
    /// The phrase file (relative to the working directory).
    pub phrases: PathBuf,
    /// `espeak-ng` (spoken where it is installed, else logged) or `log`.
    pub engine: String,
    /// espeak-ng's voice (`espeak-ng --voices` lists them).
    pub voice: String,
    pub words_per_minute: u32,
    /// The same phrase is not said again within this long (s).
    pub repeat_after_s: f64,
    /// Phrases waiting while one is spoken, at most (the oldest ordinary one goes first).
    pub queue_max: usize,
    /// Services whose failure is spoken (a warning), besides localisation being lost.
    pub watch: Vec<String>,
}

impl Default for VoiceConfig {
    fn default() -> Self {
        Self {
            phrases: PathBuf::from("config/voice/phrases.toml"),
            engine: "espeak-ng".into(),
            voice: "en".into(),
            words_per_minute: 165,
            repeat_after_s: 4.0,
            queue_max: 3,
            watch: [
                "sim",
                "hardware-a1",
                "locomotion",
                "force-estimator",
                "planner",
                "intent",
            ]
            .map(String::from)
            .to_vec(),
        }
    }
}

impl Validate for VoiceConfig {
    fn validate(&self, p: &mut Vec<Invalid>) {
        if !matches!(self.engine.as_str(), "espeak-ng" | "log") {
            p.push(Invalid::new(
                "engine",
                format!("`{}` is not espeak-ng or log", self.engine),
            ));
        }
        if self.voice.is_empty() || self.voice.starts_with('-') {
            p.push(Invalid::new("voice", "must name an espeak-ng voice"));
        }
        check_range(
            p,
            "words_per_minute",
            self.words_per_minute as f64,
            80.0,
            450.0,
        );
        check_range(p, "repeat_after_s", self.repeat_after_s, 0.0, 60.0);
        if self.queue_max == 0 {
            p.push(Invalid::new("queue_max", "must be at least 1"));
        }
    }
}

/// What is said, one line each. `{service}` in `service_failing` becomes the service's name.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Phrases {
    /// At a point where the robot waits for a tug (no way straight on).
    pub junction: String,
    pub turning_left: String,
    pub turning_right: String,
    /// A tug toward a wall or a closed way.
    pub refused: String,
    /// The planner found its way blocked and is going round or waiting.
    pub blocked: String,
    /// A stop the guide asked for away from a decision point.
    pub stopping: String,
    /// The handler's gentle pull back, acted on.
    pub slowing: String,
    /// The handler's firm pull back: standing where it is.
    pub stopped_by_handler: String,
    /// The handler's push forward: walking on.
    pub walking_on: String,
    /// At the walk's goal.
    pub arrived: String,
    /// Localisation lost its pose.
    pub localisation_lost: String,
    pub localisation_back: String,
    /// A watched service failing or gone.
    pub service_failing: String,
}

impl Validate for Phrases {
    fn validate(&self, p: &mut Vec<Invalid>) {
        for (key, text) in [
            ("junction", &self.junction),
            ("turning_left", &self.turning_left),
            ("turning_right", &self.turning_right),
            ("refused", &self.refused),
            ("blocked", &self.blocked),
            ("stopping", &self.stopping),
            ("slowing", &self.slowing),
            ("stopped_by_handler", &self.stopped_by_handler),
            ("walking_on", &self.walking_on),
            ("arrived", &self.arrived),
            ("localisation_lost", &self.localisation_lost),
            ("localisation_back", &self.localisation_back),
            ("service_failing", &self.service_failing),
        ] {
            if text.trim().is_empty() {
                p.push(Invalid::new(key, "must say something"));
            } else if text.len() > 120 {
                p.push(Invalid::new(
                    key,
                    "over 120 characters: a phrase must be brief",
                ));
            } else if text.trim_start().starts_with('-') {
                // espeak-ng would read it as an option.
                p.push(Invalid::new(key, "must not start with '-'"));
            }
        }
    }
}

impl Phrases {
    /// Loads and checks a phrase file; errors name the file and the key.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        ipc_runtime::config::load(path)
    }
}
