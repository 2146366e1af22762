//! Helpers for tests that run the stack's real binaries as separate processes.
//!
//! Every test gets its own iceoryx2 prefix, so tests running in parallel (and a stack a
//! developer has running) never see each other's topics.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The directory the workspace's binaries are built into for this test run.
fn bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        // Test executables live in <target>/<profile>/deps; binaries in <target>/<profile>.
        let exe = std::env::current_exe().expect("test executable path");
        let dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target/<profile>")
            .to_path_buf();
        let profile = dir
            .file_name()
            .and_then(|s| s.to_str())
            .unwrap_or("debug")
            .to_string();
        // Build every binary of the workspace with the profile this test was built with, so
        // `cargo test` alone tests current binaries. Cargo's lock is free while tests run.
        let cargo = std::env::var("CARGO")
            .unwrap_or_else(|_| option_env!("CARGO").unwrap_or("cargo").to_string());
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "--workspace", "--bins", "--quiet"]);
        cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
        if profile != "debug" {
            cmd.args([
                "--profile",
                if profile == "release" {
                    "release"
                } else {
                    &profile
                },
            ]);
        }
        let status = cmd.status().expect("run cargo build");
        assert!(status.success(), "cargo build --bins failed");
        dir
    })
}

/// Path of a workspace binary, built if needed.
pub fn bin(name: &str) -> PathBuf {
    let p = bin_dir().join(name);
    assert!(p.exists(), "{} was not built", p.display());
    p
}

/// Starts `publish ARGS` on the stack instance `prefix`, output discarded (kill it when done).
pub fn spawn_publish(prefix: &str, args: &[&str]) -> std::process::Child {
    Command::new(bin("publish"))
        .args(args)
        .env(ipc_runtime::IPC_PREFIX_ENV, prefix)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start publish")
}

/// `publish planner/cmd_vel` at 20 Hz asking `vx_m_s` forward, as a teleoperator (or the
/// planner) would; kill it when done.
pub fn spawn_teleop(prefix: &str, vx_m_s: f64) -> std::process::Child {
    let json = format!(r#"{{"vx_m_s": {vx_m_s}}}"#);
    spawn_publish(
        prefix,
        &["planner/cmd_vel", "--rate-hz", "20", "--json", &json],
    )
}

/// What the simulated robot did on a teleoperated walk ([`teleop_walk`]).
#[derive(Debug, Clone, Copy)]
pub struct Walk {
    /// Forward (world x) from the walk's start to its end.
    pub moved_m: f64,
    /// Simulated seconds the walk lasted.
    pub sim_s: f64,
    /// Whether the robot fell while standing up or walking.
    pub fallen: bool,
}

/// On a stack with `sim` and `locomotion`: waits for locomotion's estimate (it is up), gives
/// the stand-up ramp 2 s, then asks `vx_m_s` forward for `seconds` of wall time. Panics with
/// the stack's log if locomotion never comes up.
pub fn teleop_walk(stack: &Stack, vx_m_s: f64, seconds: f64) -> Walk {
    use ipc_types::topics;
    let config = ipc_runtime::ipc_config(Some(&stack.prefix)).unwrap();
    let ipc = ipc_runtime::Ipc::with_config("walk-observer", &config).unwrap();
    let mut truth = ipc.subscriber_with_buffer(&topics::SIM_TRUTH, 256).unwrap();
    let mut velocity = ipc.subscriber(&topics::BASE_VELOCITY).unwrap();
    wait_for(Duration::from_secs(30), || velocity.latest().unwrap()).unwrap_or_else(|| {
        panic!(
            "locomotion never published estimate/base_velocity:\n{}",
            stack.log_text()
        )
    });
    std::thread::sleep(Duration::from_secs(2));
    let start = wait_for(Duration::from_secs(5), || truth.latest().unwrap())
        .unwrap_or_else(|| panic!("no sim/truth:\n{}", stack.log_text()));
    let mut teleop = spawn_teleop(&stack.prefix, vx_m_s);
    std::thread::sleep(Duration::from_secs_f64(seconds));
    let _ = teleop.kill();
    let _ = teleop.wait();
    let mut fallen = start.fallen != 0;
    let mut last = start;
    while let Some(t) = truth.try_recv().unwrap() {
        fallen |= t.fallen != 0;
        last = t;
    }
    Walk {
        moved_m: last.position_m[0] - start.position_m[0],
        sim_s: (last.header.sim_time_ns - start.header.sim_time_ns) as f64 / 1e9,
        fallen,
    }
}

/// The repository root: services find `config/` relative to it, as under the supervisor.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// A prefix unique to this process and tag.
pub fn unique_prefix(tag: &str) -> String {
    format!("se_t{}_{tag}_", std::process::id())
}

/// Files under iceoryx2's directories whose names carry `prefix`.
pub fn leftover_files(prefix: &str) -> Vec<String> {
    let mut found = Vec::new();
    for root in ["/dev/shm", "/tmp/iceoryx2"] {
        let mut stack = vec![PathBuf::from(root)];
        while let Some(dir) = stack.pop() {
            let Ok(rd) = std::fs::read_dir(&dir) else {
                continue;
            };
            for e in rd.flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p.clone());
                }
                if e.file_name().to_string_lossy().contains(prefix) {
                    found.push(p.display().to_string());
                }
            }
        }
    }
    found
}

/// Polls `f` every 10 ms until it returns Some or `timeout` passes. The timeout is a
/// watchdog against hangs, not a speed requirement.
pub fn wait_for<T>(timeout: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let start = Instant::now();
    loop {
        if let Some(v) = f() {
            return Some(v);
        }
        if start.elapsed() > timeout {
            return None;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Whether a process with this pid exists (and is not a zombie of ours).
pub fn pid_alive(pid: u32) -> bool {
    ipc_runtime::procfs::is_alive(pid)
}

/// Pids of the processes whose parent is `pid`, with their command names (/proc's `comm`).
pub fn children_of(pid: u32) -> Vec<(u32, String)> {
    ipc_runtime::procfs::children_of(pid)
        .into_iter()
        .map(|s| (s.pid, s.comm))
        .collect()
}

/// The pid of the child of `supervisor` running the binary `name` (comm is cut at 15 bytes).
pub fn child_named(supervisor: u32, name: &str) -> Option<u32> {
    ipc_runtime::procfs::child_named(supervisor, name).map(|s| s.pid)
}

pub fn send_signal(pid: u32, sig: i32) {
    // SAFETY: plain kill(2).
    unsafe { libc::kill(pid as libc::pid_t, sig) };
}

/// A running supervisor, killed (with its process group's children) if the test fails.
pub struct Stack {
    pub child: Child,
    pub prefix: String,
    pub log: PathBuf,
}

impl Stack {
    /// Starts `supervisor --config <config>` under `prefix`, logging to a file in `dir`.
    pub fn start(config: &Path, prefix: &str, dir: &Path) -> Stack {
        Self::start_with(config, prefix, dir, &[], &[])
    }

    /// As [`Stack::start`], with extra environment for the supervisor and its children and
    /// extra supervisor arguments (`--without record`). Returns once the supervisor has swept
    /// the prefix (its `starting` line), so that a test's own node created next is not taken
    /// for a dead run's leftovers and removed under it (seen: a health subscriber that never
    /// heard anything, under load).
    pub fn start_with(
        config: &Path,
        prefix: &str,
        dir: &Path,
        env: &[(&str, String)],
        args: &[&str],
    ) -> Stack {
        let mut stack = Self::launch(config, prefix, dir, env, args);
        let swept = wait_for(Duration::from_secs(30), || {
            (stack.log_text().contains("starting stack=")
                || stack.child.try_wait().ok().flatten().is_some())
            .then_some(())
        });
        assert!(
            swept.is_some(),
            "the supervisor did not start in 30 s:\n{}",
            stack.log_text()
        );
        stack
    }

    /// Starts the supervisor and returns at once, wherever its start-up has got to (for the
    /// drills that signal or kill it during start-up).
    pub fn launch(
        config: &Path,
        prefix: &str,
        dir: &Path,
        env: &[(&str, String)],
        args: &[&str],
    ) -> Stack {
        let log = dir.join("supervisor.log");
        let out = std::fs::File::create(&log).expect("log file");
        let child = Command::new(bin("supervisor"))
            .current_dir(workspace_root())
            .arg("--no-build")
            .arg("--config")
            .arg(config)
            .args(args)
            .env(ipc_runtime::IPC_PREFIX_ENV, prefix)
            .env("RUST_LOG", "info")
            .envs(env.iter().map(|(k, v)| (*k, v.as_str())))
            .stdin(Stdio::null())
            .stdout(out.try_clone().unwrap())
            .stderr(out)
            .spawn()
            .expect("start supervisor");
        Stack {
            child,
            prefix: prefix.to_string(),
            log,
        }
    }

    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// SIGINT, as Ctrl-C would, and waits for the exit (watchdog 20 s).
    pub fn interrupt(&mut self) -> std::process::ExitStatus {
        send_signal(self.child.id(), libc::SIGINT);
        let status = wait_for(Duration::from_secs(20), || {
            self.child.try_wait().ok().flatten()
        });
        status.unwrap_or_else(|| {
            let _ = self.child.kill();
            panic!("supervisor did not stop on SIGINT:\n{}", self.log_text())
        })
    }
}

impl Drop for Stack {
    /// A test that failed (or never stopped its stack) kills the supervisor, whose children
    /// follow it (PDEATHSIG); then the prefix is swept as the next supervisor would sweep it,
    /// so that a failed test leaves nothing in /dev/shm or the temp folder either.
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
            if let Ok(config) = ipc_runtime::ipc_config(Some(&self.prefix)) {
                wait_for(Duration::from_secs(2), || {
                    ipc_runtime::alive_nodes(&config)
                        .is_ok_and(|a| a.is_empty())
                        .then_some(())
                });
                let _ = ipc_runtime::clean_domain(&config);
            }
            ipc_runtime::StateFile::remove_all(&self.prefix);
        }
    }
}

/// A scratch directory removed at drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("seeing-eye-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).expect("temp dir");
        Self(p)
    }

    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).expect("write file");
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The figures of the referee's last line, `demo reached=1 time_s=... falls=0 ...`.
pub fn demo_figures(log: &str) -> Option<Vec<(String, f64)>> {
    Some(demo::summary_figures(log)?.into_iter().collect())
}
