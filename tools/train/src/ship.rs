//! `train ship`: a finished `train policy` run into `config/models/`, with a manifest that
//! holds every command of the run's resume chain (each run's `manifest.json` names the
//! checkpoint it resumed from), so the shipped weights say how to make them again.
//!
//! A chain is followed through `RUN/checkpoints/iter_N.safetensors` (the run's own
//! `RUN/manifest.json`) or through a shipped checkpoint (`NAME.manifest.json` beside it,
//! which `train ship --keep-checkpoint` writes), so a training continued from the shipped
//! checkpoint on a fresh clone ships with its whole history.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

#[derive(Debug, thiserror::Error)]
pub enum ShipError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error("{path}: field `{field}` {what}")]
    Field {
        path: PathBuf,
        field: &'static str,
        what: String,
    },
    #[error(
        "{checkpoint}: resumed from here, but neither its run's manifest.json, its .run.json nor {manifest} exists: the chain's earlier commands are unknown"
    )]
    BrokenChain {
        checkpoint: PathBuf,
        manifest: PathBuf,
    },
    #[error(
        "{checkpoint}: the resume chain comes back to this checkpoint (a run resumed into its own directory, from before checkpoints carried their .run.json): its earlier commands are unknown"
    )]
    Cycle { checkpoint: PathBuf },
}

/// What `train ship` writes as NAME.json.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ShippedManifest {
    pub what: String,
    /// Every command of the chain, oldest first: run them in order to make these weights.
    pub commands: Vec<String>,
    /// The checkpoint (iteration) of the last command these weights are, when that command
    /// was stopped there or ran past it (`train checkpoint-weights`): its `--iterations` is
    /// then not where the weights come from. Absent when the last command ran to its end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped_at_checkpoint: Option<u64>,
    /// Each command's wall time, s.
    pub wall_s: Vec<f64>,
    pub seed: u64,
    /// The simulated robot the last run's episodes walked, and the seeds they could draw
    /// (absent for runs from before manifests said so).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub condition: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed_range: Option<Value>,
    pub force_input: Value,
    pub ppo_env_steps: u64,
    pub machine: String,
    pub final_metrics: Value,
    /// Every run's stage measurements (the warm start's, then each run's end).
    pub stages: Vec<Value>,
    pub weights: String,
    pub force_estimator: Option<String>,
    pub env_config: Value,
    pub ppo_config: Value,
}

fn read_json(path: &Path) -> Result<Value, ShipError> {
    let text = std::fs::read_to_string(path).map_err(|source| ShipError::Io {
        path: path.into(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| ShipError::Json {
        path: path.into(),
        source,
    })
}

fn field<'a>(v: &'a Value, path: &Path, field: &'static str) -> Result<&'a Value, ShipError> {
    v.get(field).ok_or_else(|| ShipError::Field {
        path: path.into(),
        field,
        what: "is missing".into(),
    })
}

/// A chain's commands, their wall times, every run's stages and the run directories it passed
/// through (each once), oldest first. A shipped checkpoint ends the walk: its runs' CSVs were
/// kept beside it when it shipped.
#[derive(Default)]
struct History {
    commands: Vec<String>,
    wall_s: Vec<f64>,
    stages: Vec<Value>,
    runs: Vec<PathBuf>,
}

/// The run directory a run's `manifest.json` or a checkpoint's `.run.json` belongs to.
fn run_dir_of(path: &Path) -> Option<PathBuf> {
    let parent = path.parent()?;
    if parent.file_name().is_some_and(|n| n == "checkpoints") {
        parent.parent().map(Path::to_path_buf)
    } else {
        Some(parent.to_path_buf())
    }
}

/// `DIR/STEM.safetensors` -> `DIR/STEM{suffix}`.
fn beside(checkpoint: &Path, suffix: &str) -> PathBuf {
    let stem = checkpoint
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    checkpoint.with_file_name(format!("{stem}{suffix}"))
}

/// The shipped-checkpoint manifest's path for a checkpoint file.
pub fn checkpoint_manifest_path(checkpoint: &Path) -> PathBuf {
    beside(checkpoint, ".manifest.json")
}

/// The record `train policy` writes beside each checkpoint (`iter_N.run.json`: its command,
/// the wall time to that checkpoint, what it resumed from, the stages so far), so a run
/// stopped before its end (a session's end, a kill) still has a history.
pub fn checkpoint_run_path(checkpoint: &Path) -> PathBuf {
    beside(checkpoint, ".run.json")
}

/// The commands, wall times and stages before a run that resumed from `checkpoint`: from a
/// shipped checkpoint's manifest, else the record the run wrote at that checkpoint, else (a
/// checkpoint older than records) its run's `manifest.json`. The record comes first because
/// a run resumed into its own directory overwrites the manifest with the later part's.
/// `seen` holds the checkpoints already followed: a chain that comes back to one is an error,
/// not an endless walk.
fn history_before(checkpoint: &Path, seen: &mut Vec<PathBuf>) -> Result<History, ShipError> {
    if seen.iter().any(|p| p == checkpoint) {
        return Err(ShipError::Cycle {
            checkpoint: checkpoint.into(),
        });
    }
    seen.push(checkpoint.into());
    let shipped = checkpoint_manifest_path(checkpoint);
    if shipped.exists() {
        let v = read_json(&shipped)?;
        let m: ShippedManifest = serde_json::from_value(v).map_err(|source| ShipError::Json {
            path: shipped.clone(),
            source,
        })?;
        return Ok(History {
            commands: m.commands,
            wall_s: m.wall_s,
            stages: m.stages,
            runs: Vec::new(),
        });
    }
    let record = checkpoint_run_path(checkpoint);
    if record.exists() {
        return history_through(&record, &read_json(&record)?, seen);
    }
    let run_manifest = checkpoint
        .parent()
        .filter(|p| p.file_name().is_some_and(|n| n == "checkpoints"))
        .and_then(Path::parent)
        .map(|d| d.join("manifest.json"));
    match run_manifest {
        Some(m) if m.exists() => history_through(&m, &read_json(&m)?, seen),
        _ => Err(ShipError::BrokenChain {
            checkpoint: checkpoint.into(),
            manifest: shipped,
        }),
    }
}

/// The chain up to and including the run whose manifest (read from `path`) is `m`.
fn history_through(path: &Path, m: &Value, seen: &mut Vec<PathBuf>) -> Result<History, ShipError> {
    let mut h = match m.get("resumed_from") {
        Some(Value::String(c)) => history_before(Path::new(c), seen)?,
        _ => History::default(),
    };
    let command = field(m, path, "command")?
        .as_str()
        .ok_or_else(|| ShipError::Field {
            path: path.into(),
            field: "command",
            what: "is not a string".into(),
        })?;
    h.commands.push(command.to_string());
    h.wall_s
        .push(field(m, path, "wall_s")?.as_f64().unwrap_or(f64::NAN));
    if let Some(Value::Array(s)) = m.get("stages") {
        h.stages.extend(s.iter().cloned());
    }
    if let Some(dir) = run_dir_of(path).filter(|d| !h.runs.contains(d)) {
        h.runs.push(dir);
    }
    Ok(h)
}

/// The manifest for shipping `run_dir` as `name` (weights `NAME.safetensors`, and
/// `NAME_force_estimator.safetensors` when the policy read the estimate).
pub fn manifest(
    run_dir: &Path,
    name: &str,
    what: &str,
    machine: &str,
) -> Result<ShippedManifest, ShipError> {
    let path = run_dir.join("manifest.json");
    let m = read_json(&path)?;
    let History {
        commands,
        wall_s,
        stages,
        ..
    } = history_through(&path, &m, &mut Vec::new())?;
    let force_input = field(&m, &path, "force_input")?.clone();
    let reads_estimate = force_input == Value::String("estimate".into());
    let stopped_at_checkpoint = match m.get("stopped_at_checkpoint") {
        None | Some(Value::Null) => None,
        Some(v) => Some(v.as_u64().ok_or_else(|| ShipError::Field {
            path: path.clone(),
            field: "stopped_at_checkpoint",
            what: "is not an iteration count".into(),
        })?),
    };
    Ok(ShippedManifest {
        what: what.into(),
        commands,
        stopped_at_checkpoint,
        wall_s,
        seed: field(&m, &path, "seed")?.as_u64().unwrap_or(0),
        condition: m
            .get("condition")
            .or_else(|| m.get("env_config").and_then(|e| e.get("condition")))
            .and_then(Value::as_str)
            .map(str::to_string),
        seed_range: m.get("seed_range").cloned(),
        force_input,
        ppo_env_steps: field(&m, &path, "env_steps")?.as_u64().unwrap_or(0),
        machine: machine.into(),
        final_metrics: field(&m, &path, "final_metrics")?.clone(),
        stages,
        weights: format!("{name}.safetensors"),
        force_estimator: reads_estimate.then(|| format!("{name}_force_estimator.safetensors")),
        env_config: field(&m, &path, "env_config")?.clone(),
        ppo_config: field(&m, &path, "ppo_config")?.clone(),
    })
}

/// A run's manifest for one of its checkpoints (`RUN/checkpoints/iter_N.safetensors`), so
/// that `train checkpoint-weights` makes a directory `train ship` ships like a finished run's:
/// the command, wall time, what it resumed from and the stages from the record beside the
/// checkpoint (`iter_N.run.json`), seed, force input, steps and environment from its
/// `iter_N.json`, the final metrics from the run's `progress.csv` row of iteration N - 1
/// (null without one), the PPO table from the run's `manifest.json` when that was written by
/// the same command (else null), and `stopped_at_checkpoint`: N, since the command's
/// `--iterations` may go past it.
pub fn checkpoint_as_run_manifest(checkpoint: &Path) -> Result<Value, ShipError> {
    let record_path = checkpoint_run_path(checkpoint);
    let record = read_json(&record_path)?;
    let info_path = checkpoint.with_extension("json");
    let info = read_json(&info_path)?;
    let iteration = field(&info, &info_path, "iteration")?
        .as_u64()
        .ok_or_else(|| ShipError::Field {
            path: info_path.clone(),
            field: "iteration",
            what: "is not a count".into(),
        })?;
    let settings = field(&info, &info_path, "settings")?;
    let command = field(&record, &record_path, "command")?.clone();
    let run_dir = run_dir_of(checkpoint);
    let final_metrics = match run_dir.as_ref().map(|d| d.join("progress.csv")) {
        Some(csv) if csv.exists() => csv_row_of(&csv, iteration.wrapping_sub(1))?,
        _ => Value::Null,
    };
    let ppo_config = run_dir
        .map(|d| d.join("manifest.json"))
        .filter(|m| m.exists())
        .map(|m| read_json(&m))
        .transpose()?
        .filter(|m| m.get("command") == Some(&command))
        .and_then(|m| m.get("ppo_config").cloned())
        .unwrap_or(Value::Null);
    Ok(serde_json::json!({
        "command": command,
        "seed": field(settings, &info_path, "seed")?,
        "force_input": field(settings, &info_path, "force_input")?,
        "iterations": iteration,
        "stopped_at_checkpoint": iteration,
        "env_steps": field(&info, &info_path, "env_steps")?,
        "wall_s": field(&record, &record_path, "wall_s")?,
        "resumed_from": record.get("resumed_from").cloned().unwrap_or(Value::Null),
        "final_metrics": final_metrics,
        "stages": record.get("stages").cloned().unwrap_or(Value::Array(Vec::new())),
        "policy": "policy.safetensors",
        "force_estimator": "force_estimator.safetensors",
        "env_config": field(&info, &info_path, "env_config")?,
        "ppo_config": ppo_config,
    }))
}

/// The row of `iteration` in a run's CSV as an object of its header's names (numbers where
/// they parse, NaN as null), or null when the CSV has no such row.
fn csv_row_of(csv: &Path, iteration: u64) -> Result<Value, ShipError> {
    let text = std::fs::read_to_string(csv).map_err(|source| ShipError::Io {
        path: csv.into(),
        source,
    })?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let want = iteration.to_string();
    let Some(row) = lines.find(|l| l.split(',').next() == Some(want.as_str())) else {
        return Ok(Value::Null);
    };
    let object = header
        .iter()
        .zip(row.split(','))
        .map(|(k, v)| {
            let value = v
                .parse::<f64>()
                .ok()
                .and_then(serde_json::Number::from_f64)
                .map_or(Value::Null, Value::Number);
            (k.to_string(), value)
        })
        .collect();
    Ok(Value::Object(object))
}

/// The run directories of `run_dir`'s resume chain, oldest first, `run_dir` last, back to
/// the first run or to a shipped checkpoint (whose runs' CSVs were kept when it shipped):
/// whose `progress.csv` `train ship --keep-checkpoint` keeps. A run resumed into its own
/// directory is listed once (its CSV holds both parts).
pub fn chain_runs(run_dir: &Path) -> Result<Vec<PathBuf>, ShipError> {
    let path = run_dir.join("manifest.json");
    let m = read_json(&path)?;
    Ok(history_through(&path, &m, &mut Vec::new())?.runs)
}

/// The newest checkpoint of a run (`RUN/checkpoints/iter_N.safetensors`), if any.
pub fn newest_checkpoint(run_dir: &Path) -> Result<Option<PathBuf>, ShipError> {
    let dir = run_dir.join("checkpoints");
    let entries = std::fs::read_dir(&dir).map_err(|source| ShipError::Io {
        path: dir.clone(),
        source,
    })?;
    let mut best = None;
    for e in entries.flatten() {
        let p = e.path();
        let n = p.file_name().map(|n| n.to_string_lossy().into_owned());
        if n.as_deref()
            .is_some_and(|n| n.starts_with("iter_") && n.ends_with(".safetensors"))
            && best.as_ref().is_none_or(|b: &PathBuf| p > *b)
        {
            best = Some(p);
        }
    }
    Ok(best)
}
