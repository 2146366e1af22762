//! The stack config: which services to run, in which order, and how to restart them.
//!
//! ```toml
//! [stack]
//! name = "sim"
//! shutdown_grace_ms = 3000
//! map = "maps/hallway.yaml" # the floor walked on: `{map}` in any service's args
//!
//! [restart]                 # defaults for every service
//! policy = "always"         # always | on-failure | never
//! initial_backoff_ms = 250
//! max_backoff_ms = 8000
//! max_restarts = 5          # more exits than this within window_s: give up
//! window_s = 60
//! stall_ms = 2000           # no health for this long (or stopped): killed and restarted; 0: off
//!
//! [[service]]
//! name = "sim"
//! binary = "sim"            # next to the supervisor's own binary, else on PATH, else a path
//! args = ["--config", "config/sim/world.toml"]
//! env = { RUST_LOG = "info" }
//! restart = { policy = "on-failure" }   # overrides the defaults key by key
//! ends_stack = false        # true: its exit stops the stack, with its exit code
//! ```
//!
//! A config may extend another ([`load_stack`]): `extends = "sim.toml"` (a path beside the
//! file) takes that config, and this file's keys replace its keys, table by table; a
//! `[[service]]` named like one of the base's changes that service key by key (`args`
//! whole), any other is added after the base's, and `enabled = false` drops one. So a
//! variant of the stack says only how it differs (`config/sim-learned.toml`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ipc_runtime::config::{ConfigError, Invalid, Validate};
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StackConfig {
    #[serde(default)]
    pub stack: StackSection,
    #[serde(default)]
    pub restart: RestartPolicy,
    #[serde(default, rename = "service")]
    pub services: Vec<ServiceConfig>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StackSection {
    pub name: String,
    /// iceoryx2 resource prefix; `SEEING_EYE_IPC_PREFIX` in the supervisor's environment wins.
    pub ipc_prefix: Option<String>,
    /// How long a service gets to exit after SIGTERM before SIGKILL.
    pub shutdown_grace_ms: u64,
    /// Supervision cycle.
    pub rate_hz: f64,
    /// The map_server map the stack walks on, named once: every `{map}` in a service's
    /// args becomes this path (localisation, planner, intent, and in simulation the
    /// simulation and the referee, which check it against their scenario's).
    pub map: Option<String>,
}

/// What `{map}` in a service's args stands for.
pub const MAP_PLACEHOLDER: &str = "{map}";

impl Default for StackSection {
    fn default() -> Self {
        Self {
            name: "stack".into(),
            ipc_prefix: None,
            shutdown_grace_ms: 3000,
            // Fast enough to catch a 250 ms stall within a cycle or two.
            rate_hz: 50.0,
            map: None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// Restart whenever it exits.
    Always,
    /// Restart when it exits non-zero or by a signal.
    OnFailure,
    /// Never restart.
    Never,
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RestartPolicy {
    pub policy: Policy,
    pub initial_backoff_ms: u64,
    pub max_backoff_ms: u64,
    pub max_restarts: u32,
    pub window_s: f64,
    /// A running service that publishes no health on `system/health` for this long, or stays
    /// stopped (SIGSTOP) for this long, is taken for dead: SIGKILLed and restarted at once.
    /// The supervisor asks it to report five times per stall window. 0 turns the watch off.
    /// A service is watched for silence only once it has reported health.
    pub stall_ms: u64,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        Self {
            policy: Policy::Always,
            initial_backoff_ms: 250,
            max_backoff_ms: 8000,
            max_restarts: 5,
            window_s: 60.0,
            stall_ms: 2000,
        }
    }
}

/// The shortest stall window: health is a message, and a loaded 2-core machine delays them.
pub const MIN_STALL_MS: u64 = 100;

impl RestartPolicy {
    /// How often a watched service is asked to publish its health: five reports per stall
    /// window, between 20 ms and the runtime's default half second.
    pub fn health_period_ms(&self) -> Option<u64> {
        (self.stall_ms > 0).then(|| (self.stall_ms / 5).clamp(20, 500))
    }
}

/// Per-service restart settings: each key left out takes the `[restart]` default.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RestartOverride {
    pub policy: Option<Policy>,
    pub initial_backoff_ms: Option<u64>,
    pub max_backoff_ms: Option<u64>,
    pub max_restarts: Option<u32>,
    pub window_s: Option<f64>,
    pub stall_ms: Option<u64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServiceConfig {
    pub name: String,
    pub binary: String,
    #[serde(default)]
    pub args: Vec<String>,
    #[serde(default)]
    pub env: BTreeMap<String, String>,
    #[serde(default)]
    pub restart: RestartOverride,
    /// Set false to keep an entry in the file without starting it.
    #[serde(default = "yes")]
    pub enabled: bool,
    /// When this service exits, the whole stack stops and the supervisor exits with its exit
    /// code (a walk's referee, a test driver). It is never restarted.
    #[serde(default)]
    pub ends_stack: bool,
    /// The services after this one start once it has reported health on `system/health`, or
    /// after this many milliseconds (0: at once). The recorder's, so that it has subscribed
    /// before anyone publishes.
    #[serde(default)]
    pub ready_timeout_ms: u64,
    /// The process's nice value, 0 (the default) to 19: how far below the control loop's
    /// processes it runs. On two cores the planner's, localisation's and the recorder's
    /// bursts delayed the state-to-command path by milliseconds (`ipc-bench
    /// --control-loop`); niced, they yield the core when a control process wakes. Only
    /// lowering is offered: raising a priority needs privileges the stack does not ask for.
    #[serde(default)]
    pub nice: i32,
    /// SCHED_FIFO priority, 1 to 90, for the control path's processes (the robot side and
    /// the controller); 0 (the default) leaves the process on the normal scheduler. On two
    /// cores a niced burst still holds a core for the length of a scheduler slice; a
    /// real-time process preempts it at once (`ipc-bench --control-loop` measures the
    /// path). Needs CAP_SYS_NICE or an `rtprio` limit (`ulimit -r`): without either the
    /// process runs on the normal scheduler and the supervisor says so. Its children start on
    /// the normal scheduler (SCHED_RESET_ON_FORK).
    #[serde(default)]
    pub realtime_priority: u8,
}

/// The highest `realtime_priority` a service may ask for: the kernel's own threads
/// (migration, watchdogs) stay above every stack process.
pub const MAX_REALTIME_PRIORITY: u8 = 90;

fn yes() -> bool {
    true
}

impl ServiceConfig {
    pub fn restart_policy(&self, defaults: &RestartPolicy) -> RestartPolicy {
        let o = &self.restart;
        RestartPolicy {
            policy: o.policy.unwrap_or(defaults.policy),
            initial_backoff_ms: o.initial_backoff_ms.unwrap_or(defaults.initial_backoff_ms),
            max_backoff_ms: o.max_backoff_ms.unwrap_or(defaults.max_backoff_ms),
            max_restarts: o.max_restarts.unwrap_or(defaults.max_restarts),
            window_s: o.window_s.unwrap_or(defaults.window_s),
            stall_ms: o.stall_ms.unwrap_or(defaults.stall_ms),
        }
    }
}

fn check_policy(problems: &mut Vec<Invalid>, key: &str, p: &RestartPolicy) {
    if p.initial_backoff_ms == 0 {
        problems.push(Invalid::new(
            format!("{key}.initial_backoff_ms"),
            "must be at least 1",
        ));
    }
    if p.max_backoff_ms < p.initial_backoff_ms {
        problems.push(Invalid::new(
            format!("{key}.max_backoff_ms"),
            format!(
                "{} is below initial_backoff_ms {}",
                p.max_backoff_ms, p.initial_backoff_ms
            ),
        ));
    }
    if p.stall_ms != 0 && p.stall_ms < MIN_STALL_MS {
        problems.push(Invalid::new(
            format!("{key}.stall_ms"),
            format!(
                "{} ms is below {MIN_STALL_MS} ms (0 turns the watch off)",
                p.stall_ms
            ),
        ));
    }
    if !(p.window_s > 0.0 && p.window_s.is_finite()) {
        problems.push(Invalid::new(
            format!("{key}.window_s"),
            format!("{} must be a positive number of seconds", p.window_s),
        ));
    }
}

/// A service name doubles as its iceoryx2 node name and its log prefix.
fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 31
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

impl Validate for StackConfig {
    fn validate(&self, problems: &mut Vec<Invalid>) {
        if self.stack.shutdown_grace_ms == 0 {
            problems.push(Invalid::new(
                "stack.shutdown_grace_ms",
                "must be at least 1",
            ));
        }
        ipc_runtime::config::check_range(
            problems,
            "stack.rate_hz",
            self.stack.rate_hz,
            0.5,
            1000.0,
        );
        check_policy(problems, "restart", &self.restart);
        let mut seen = std::collections::HashSet::new();
        for (i, s) in self.services.iter().enumerate() {
            let key = format!("service[{i}]");
            if !valid_name(&s.name) {
                problems.push(Invalid::new(
                    format!("{key}.name"),
                    format!("`{}` must be 1 to 31 characters of [A-Za-z0-9_-]", s.name),
                ));
            }
            if !seen.insert(s.name.as_str()) {
                problems.push(Invalid::new(
                    format!("{key}.name"),
                    format!("`{}` is listed twice", s.name),
                ));
            }
            check_policy(
                problems,
                &format!("{key}.restart"),
                &s.restart_policy(&self.restart),
            );
            if !(0..=19).contains(&s.nice) {
                problems.push(Invalid::new(
                    format!("{key}.nice"),
                    format!("{} is outside 0 to 19", s.nice),
                ));
            }
            if s.realtime_priority > MAX_REALTIME_PRIORITY {
                problems.push(Invalid::new(
                    format!("{key}.realtime_priority"),
                    format!(
                        "{} is outside 0 (normal scheduling) to {MAX_REALTIME_PRIORITY}",
                        s.realtime_priority
                    ),
                ));
            }
            if self.stack.map.is_none() && s.args.iter().any(|a| a.contains(MAP_PLACEHOLDER)) {
                problems.push(Invalid::new(
                    format!("{key}.args"),
                    format!("`{MAP_PLACEHOLDER}` needs `map` in [stack]"),
                ));
            }
            if s.enabled {
                if let Err(reason) = resolve_binary(&s.binary) {
                    problems.push(Invalid::new(format!("{key}.binary"), reason));
                }
            }
        }
    }
}

/// How deep `extends` may chain.
const MAX_EXTENDS: usize = 8;

/// Loads a stack config, following `extends` (see the module's comment); errors name the
/// file and the key, and for an extended config the base it extends.
pub fn load_stack(path: &Path) -> Result<StackConfig, ConfigError> {
    use ipc_runtime::config::{read, toml_error, validated};
    let text = read(path)?;
    let table: toml::Table = text.parse().map_err(|e| toml_error(path, &text, &e))?;
    if !table.contains_key("extends") {
        // Plain: parsed from the text, so that errors carry their line.
        let config: StackConfig = ipc_runtime::config::parse(path, &text)?;
        return config.with_map_substituted(path);
    }
    let mut chain = vec![path.to_path_buf()];
    let merged = extend(path, table, &mut chain)?;
    let bases = chain[1..]
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", extending ");
    let config =
        StackConfig::deserialize(toml::Value::Table(merged)).map_err(|e| ConfigError::Parse {
            path: path.into(),
            line: None,
            message: format!("{} (extending {bases})", e.to_string().trim_end()),
        })?;
    validated(path, config)?.with_map_substituted(path)
}

impl StackConfig {
    /// Every `{map}` in the services' args replaced by `[stack] map` (validation has made
    /// sure there is one wherever it is used), once the map is known to be there: a stack
    /// started on a missing floor would only fail service by service.
    fn with_map_substituted(mut self, path: &Path) -> Result<Self, ConfigError> {
        if let Some(map) = &self.stack.map {
            if !Path::new(map).is_file() {
                return Err(ConfigError::Invalid {
                    path: path.into(),
                    problems: vec![Invalid::new(
                        "stack.map",
                        format!(
                            "`{map}` is not a file (paths are relative to the working directory)"
                        ),
                    )],
                });
            }
        }
        if let Some(map) = self.stack.map.clone() {
            for s in &mut self.services {
                for a in &mut s.args {
                    *a = a.replace(MAP_PLACEHOLDER, &map);
                }
            }
        }
        Ok(self)
    }
}

/// `table` (read from `path`) over the config it extends, recursively.
fn extend(
    path: &Path,
    mut table: toml::Table,
    chain: &mut Vec<PathBuf>,
) -> Result<toml::Table, ConfigError> {
    let invalid = |key: &str, reason: String| ConfigError::Invalid {
        path: path.into(),
        problems: vec![Invalid::new(key, reason)],
    };
    let Some(extends) = table.remove("extends") else {
        return Ok(table);
    };
    let Some(name) = extends.as_str() else {
        return Err(invalid("extends", format!("{extends} is not a file name")));
    };
    let base_path = path.parent().unwrap_or(Path::new(".")).join(name);
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    };
    if chain.iter().any(|p| same(p, &base_path)) {
        return Err(invalid(
            "extends",
            format!("{} extends itself through the chain", base_path.display()),
        ));
    }
    if chain.len() > MAX_EXTENDS {
        return Err(invalid(
            "extends",
            format!("more than {MAX_EXTENDS} configs deep"),
        ));
    }
    chain.push(base_path.clone());
    let base_text = ipc_runtime::config::read(&base_path)?;
    let base: toml::Table = base_text
        .parse()
        .map_err(|e| ipc_runtime::config::toml_error(&base_path, &base_text, &e))?;
    let mut merged = extend(&base_path, base, chain)?;
    for (key, value) in table {
        if key == "service" {
            merge_services(path, &mut merged, value)?;
        } else {
            merge_value(
                merged.entry(key).or_insert(toml::Value::Boolean(false)),
                value,
            );
        }
    }
    Ok(merged)
}

/// Tables merge key by key; anything else replaces.
fn merge_value(into: &mut toml::Value, value: toml::Value) {
    match (into, value) {
        (toml::Value::Table(into), toml::Value::Table(value)) => {
            for (k, v) in value {
                match into.get_mut(&k) {
                    Some(slot) => merge_value(slot, v),
                    None => {
                        into.insert(k, v);
                    }
                }
            }
        }
        (into, value) => *into = value,
    }
}

fn merge_services(
    path: &Path,
    merged: &mut toml::Table,
    services: toml::Value,
) -> Result<(), ConfigError> {
    let invalid = |key: String, reason: &str| ConfigError::Invalid {
        path: path.into(),
        problems: vec![Invalid::new(key, reason)],
    };
    let toml::Value::Array(services) = services else {
        return Err(invalid("service".into(), "must be [[service]] tables"));
    };
    let base = merged
        .entry("service")
        .or_insert_with(|| toml::Value::Array(Vec::new()));
    let toml::Value::Array(base) = base else {
        return Err(invalid(
            "service".into(),
            "the base's is not [[service]] tables",
        ));
    };
    for (i, service) in services.into_iter().enumerate() {
        let Some(name) = service
            .get("name")
            .and_then(|n| n.as_str())
            .map(String::from)
        else {
            return Err(invalid(
                format!("service[{i}].name"),
                "is needed: it says which of the base's services this changes, or names a new one",
            ));
        };
        match base
            .iter_mut()
            .find(|b| b.get("name").and_then(|n| n.as_str()) == Some(name.as_str()))
        {
            Some(existing) => merge_value(existing, service),
            None => base.push(service),
        }
    }
    Ok(())
}

/// Finds a service's executable: a path if it contains `/`, else next to the supervisor's
/// own executable (so `cargo run --release` finds the workspace's binaries), else on PATH.
pub fn resolve_binary(binary: &str) -> Result<PathBuf, String> {
    let is_exec = |p: &Path| {
        use std::os::unix::fs::PermissionsExt;
        p.metadata()
            .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
            .unwrap_or(false)
    };
    if binary.is_empty() {
        return Err("is empty".into());
    }
    if binary.contains('/') {
        let p = PathBuf::from(binary);
        return if is_exec(&p) {
            Ok(p)
        } else {
            Err(format!("`{binary}` is not an executable file"))
        };
    }
    let mut searched = Vec::new();
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        let p = dir.join(binary);
        if is_exec(&p) {
            return Ok(p);
        }
        searched.push(dir.display().to_string());
    }
    for dir in std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()) {
        let p = dir.join(binary);
        if is_exec(&p) {
            return Ok(p);
        }
    }
    searched.push("PATH".into());
    Err(format!(
        "`{binary}` not found in {} (build it first: cargo build --release --bin {binary})",
        searched.join(" or ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_runtime::config::parse;

    fn parse_str(text: &str) -> Result<StackConfig, ConfigError> {
        parse(Path::new("config/test.toml"), text)
    }

    #[test]
    fn unknown_key_is_named_with_its_line() {
        let err = parse_str(
            "[stack]\nname = 'x'\n\n[[service]]\nname = 'a'\nbinary = 'sh'\nrestrat = 1\n",
        )
        .unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("config/test.toml") && msg.contains("restrat"),
            "{msg}"
        );
        assert!(
            matches!(err, ConfigError::Parse { line: Some(7), .. }),
            "{err:?}"
        );
    }

    #[test]
    fn missing_binary_names_the_service_key() {
        let err =
            parse_str("[[service]]\nname = 'a'\nbinary = 'no-such-binary-xyz'\n").unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("service[0].binary") && msg.contains("no-such-binary-xyz"),
            "{msg}"
        );
    }

    #[test]
    fn bad_restart_policy_is_rejected() {
        let err = parse_str(
            "[[service]]\nname = 'a'\nbinary = 'sh'\nrestart = { policy = 'sometimes' }\n",
        )
        .unwrap_err();
        assert!(err.to_string().contains("sometimes"), "{err}");
        let err =
            parse_str("[restart]\ninitial_backoff_ms = 500\nmax_backoff_ms = 100\n").unwrap_err();
        assert!(err.to_string().contains("restart.max_backoff_ms"), "{err}");
    }

    #[test]
    fn overrides_merge_key_by_key() {
        let c = parse_str("[restart]\nmax_restarts = 9\n[[service]]\nname = 'a'\nbinary = 'sh'\nrestart = { policy = 'never' }\n")
            .unwrap();
        let p = c.services[0].restart_policy(&c.restart);
        assert_eq!(
            (p.policy, p.max_restarts, p.initial_backoff_ms),
            (Policy::Never, 9, 250)
        );
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("se-extends-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    const BASE: &str = "[stack]\nname = 'base'\nshutdown_grace_ms = 1500\n[restart]\nmax_restarts = 3\n\
        [[service]]\nname = 'a'\nbinary = 'sh'\nargs = ['-c', 'one']\nrestart = { stall_ms = 500, max_backoff_ms = 900 }\n\
        [[service]]\nname = 'b'\nbinary = 'sh'\n";

    #[test]
    fn an_extending_config_changes_what_it_names_and_keeps_the_rest() {
        let d = scratch("merge");
        std::fs::write(d.join("base.toml"), BASE).unwrap();
        std::fs::write(
            d.join("variant.toml"),
            "extends = 'base.toml'\n[stack]\nname = 'variant'\n\
             [[service]]\nname = 'a'\nargs = ['-c', 'two']\nrestart = { stall_ms = 300 }\n\
             [[service]]\nname = 'b'\nenabled = false\n\
             [[service]]\nname = 'c'\nbinary = 'sh'\n",
        )
        .unwrap();
        let c = load_stack(&d.join("variant.toml")).unwrap();
        assert_eq!(c.stack.name, "variant");
        assert_eq!(c.stack.shutdown_grace_ms, 1500, "the base's, untouched");
        assert_eq!(c.restart.max_restarts, 3);
        let names: Vec<&str> = c.services.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["a", "b", "c"], "the base's order, new ones after");
        let a = &c.services[0];
        assert_eq!(
            (a.binary.as_str(), a.args.clone()),
            ("sh", vec!["-c".into(), "two".into()])
        );
        let p = a.restart_policy(&c.restart);
        assert_eq!(
            (p.stall_ms, p.max_backoff_ms),
            (300, 900),
            "merged key by key"
        );
        assert!(!c.services[1].enabled);
        // The base read alone is as written.
        let base = load_stack(&d.join("base.toml")).unwrap();
        assert_eq!(base.services[0].args, ["-c", "one"]);
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn the_stack_map_is_named_once_and_reaches_every_service_that_asks() {
        let d = scratch("map");
        let map = d.join("office.yaml");
        std::fs::write(&map, "image: office.pgm\n").unwrap();
        let base = format!(
            "[stack]\nname = 'base'\nmap = '{}'\n\
             [[service]]\nname = 'a'\nbinary = 'sh'\nargs = ['--map', '{{map}}']\n\
             [[service]]\nname = 'b'\nbinary = 'sh'\nargs = ['--config', 'b.toml']\n",
            d.join("hallway.yaml").display()
        );
        std::fs::write(d.join("hallway.yaml"), "image: hallway.pgm\n").unwrap();
        std::fs::write(d.join("base.toml"), base).unwrap();
        let c = load_stack(&d.join("base.toml")).unwrap();
        assert_eq!(
            c.services[0].args[1],
            d.join("hallway.yaml").display().to_string()
        );
        assert_eq!(c.services[1].args, ["--config", "b.toml"], "untouched");
        // A variant changes the floor in one line.
        std::fs::write(
            d.join("office.toml"),
            format!(
                "extends = 'base.toml'\n[stack]\nmap = '{}'\n",
                map.display()
            ),
        )
        .unwrap();
        let c = load_stack(&d.join("office.toml")).unwrap();
        assert_eq!(c.services[0].args[1], map.display().to_string());
        // `{map}` without a map, and a map that is not there, are named.
        std::fs::write(
            d.join("nomap.toml"),
            "[[service]]\nname = 'a'\nbinary = 'sh'\nargs = ['--map', '{map}']\n",
        )
        .unwrap();
        let e = load_stack(&d.join("nomap.toml")).unwrap_err().to_string();
        assert!(
            e.contains("service[0].args") && e.contains("[stack]"),
            "{e}"
        );
        std::fs::write(
            d.join("missing.toml"),
            "extends = 'base.toml'\n[stack]\nmap = 'no/such/map.yaml'\n",
        )
        .unwrap();
        let e = load_stack(&d.join("missing.toml")).unwrap_err().to_string();
        assert!(
            e.contains("stack.map") && e.contains("no/such/map.yaml"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn extending_errors_name_the_file_the_key_and_the_base() {
        let d = scratch("errors");
        std::fs::write(d.join("base.toml"), BASE).unwrap();
        let write = |text: &str| std::fs::write(d.join("v.toml"), text).unwrap();
        let load = || load_stack(&d.join("v.toml")).unwrap_err().to_string();

        write("extends = 'base.toml'\n[[service]]\nname = 'a'\nargz = []\n");
        let msg = load();
        assert!(
            msg.contains("v.toml") && msg.contains("argz") && msg.contains("base.toml"),
            "{msg}"
        );

        write("extends = 'missing.toml'\n");
        let msg = load();
        assert!(
            msg.contains("missing.toml") && msg.contains("cannot read"),
            "{msg}"
        );

        write("extends = 'v.toml'\n");
        assert!(load().contains("extends itself"), "{}", load());

        write("extends = 'base.toml'\n[[service]]\nbinary = 'sh'\n");
        assert!(load().contains("service[0].name"), "{}", load());

        write("extends = 'base.toml'\n[[service]]\nname = 'a'\nrestart = { max_backoff_ms = 100, initial_backoff_ms = 400 }\n");
        assert!(
            load().contains("service[0].restart.max_backoff_ms"),
            "{}",
            load()
        );
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn duplicate_and_bad_names() {
        let err = parse_str("[[service]]\nname = 'a'\nbinary = 'sh'\n[[service]]\nname = 'a'\nbinary = 'sh'\n[[service]]\nname = 'b c'\nbinary = 'sh'\n").unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("service[1].name") && msg.contains("service[2].name"),
            "{msg}"
        );
    }
}
