//! `supervisor --config config/sim.toml`: runs the stack. See the crate docs.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Parser;
use ipc_runtime::{logging, HealthReporter, Ipc, RateLoop};
use ipc_types::HealthState;
use supervisor::{config::StackConfig, log_event, Event, PrefixLock, Supervisor};
use tracing::{info, warn};

/// Starts every process of the seeing-eye stack, each as its own OS process, restarts the
/// ones that die (capped exponential backoff, gives up on a crash loop), cleans the shared
/// memory of dead processes, and on Ctrl-C or SIGTERM stops them in reverse start order.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    /// The stack config (TOML): services, their order, arguments and restart policies; one
    /// may extend another (`extends = "sim.toml"`) and list only what differs (docs/supervisor.md).
    #[arg(long, short, default_value = "config/sim.toml")]
    config: PathBuf,
    /// Run only these services (comma-separated names).
    #[arg(long, value_delimiter = ',', conflicts_with = "without")]
    only: Vec<String>,
    /// Run every service but these (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    without: Vec<String>,
    /// Check the config (keys, values, binaries) and exit.
    #[arg(long)]
    check: bool,
    /// Remove what earlier runs left under the stack's iceoryx2 prefix (dead nodes, half
    /// removed services, stale shared memory) and exit; refuses while another supervisor runs
    /// on it, and lists any process of the prefix still alive. Every start does the same.
    #[arg(long, conflicts_with = "check")]
    clean: bool,
    /// Under `cargo run`, the supervisor first builds the workspace's other binaries with its
    /// own profile so that every service it starts is current; this skips that step.
    #[arg(long)]
    no_build: bool,
    /// Run every service on the normal scheduler, whatever its `realtime_priority` (to
    /// compare, or on a machine where a real-time process is unwelcome).
    #[arg(long)]
    no_realtime: bool,
    /// Log format: plain or json (default: SEEING_EYE_LOG_FORMAT, else plain).
    #[arg(long)]
    log_format: Option<logging::LogFormat>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    logging::init(cli.log_format);
    match run(cli) {
        Ok(code) => ExitCode::from(u8::try_from(code).unwrap_or(1)),
        Err(e) => {
            eprintln!("supervisor: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// `cargo run -p supervisor` builds only the supervisor; the services it starts are the
/// workspace's other binaries. Cargo tells a process it runs through `CARGO`, so build them
/// here (a no-op when they are fresh) rather than asking every user for a second command.
fn build_services_under_cargo(cli: &Cli) -> Result<()> {
    let (Ok(cargo), false) = (std::env::var("CARGO"), cli.no_build) else {
        return Ok(());
    };
    let Ok(manifest_dir) = std::env::var("CARGO_MANIFEST_DIR") else {
        return Ok(());
    };
    let exe = std::env::current_exe()?;
    let profile = exe
        .parent()
        .and_then(|d| d.file_name())
        .and_then(|n| n.to_str())
        .unwrap_or("debug");
    let profile = if profile == "debug" { "dev" } else { profile };
    info!("building the stack's binaries (cargo build --profile {profile} --workspace --bins)");
    let status = std::process::Command::new(cargo)
        .args([
            "build",
            "--quiet",
            "--workspace",
            "--bins",
            "--profile",
            profile,
        ])
        .current_dir(manifest_dir)
        .status()
        .context("cannot run cargo to build the services")?;
    if !status.success() {
        bail!("building the services failed (cargo build --workspace --bins)");
    }
    Ok(())
}

/// Says what an earlier run left under the prefix and what was done about it.
fn report_stale(prefix: &str, stale: &ipc_runtime::DomainCleanup) {
    if !stale.dead_nodes_removed.is_empty() {
        warn!(nodes = ?stale.dead_nodes_removed, "removed resources of dead nodes from an earlier run");
    }
    if !stale.dead_nodes_failed.is_empty() {
        warn!(nodes = ?stale.dead_nodes_failed, "dead nodes iceoryx2 could not clean (their files go by name once nothing of the prefix is alive)");
    }
    if !stale.half_removed_services.is_empty() {
        warn!(services = ?stale.half_removed_services, "removed services an earlier run left half removed");
    }
    if !stale.files_removed.is_empty() {
        warn!(
            files = stale.files_removed.len(),
            "removed files an earlier run left under prefix {prefix}"
        );
    }
    if !stale.alive_nodes.is_empty() {
        warn!(
            nodes = ?stale.alive_nodes,
            "processes of prefix {prefix} are alive without a supervisor (an earlier run's, or tools): \
             their topics are shared with this stack; `kill PID` ends them"
        );
    }
    if !stale.removed_anything() && stale.alive_nodes.is_empty() {
        info!("prefix {prefix} is clean");
    }
}

/// The supervisor's exit code: 0, or that of the service whose exit ended the stack.
fn run(cli: Cli) -> Result<i32> {
    build_services_under_cargo(&cli)?;
    let mut stack: StackConfig = supervisor::config::load_stack(&cli.config)?;
    if cli.no_realtime {
        for s in &mut stack.services {
            s.realtime_priority = 0;
        }
    }
    for name in cli.only.iter().chain(&cli.without) {
        if !stack.services.iter().any(|s| &s.name == name) {
            bail!(
                "{}: no service named `{name}` (--only/--without)",
                cli.config.display()
            );
        }
    }
    let prefix = std::env::var(ipc_runtime::IPC_PREFIX_ENV)
        .ok()
        .or_else(|| stack.stack.ipc_prefix.clone())
        .unwrap_or_else(|| ipc_runtime::DEFAULT_PREFIX.to_string());
    let filter = |n: &str| {
        (cli.only.is_empty() || cli.only.iter().any(|o| o == n))
            && !cli.without.iter().any(|w| w == n)
    };
    let mut sup = Supervisor::new(&stack, prefix.clone(), filter)
        .with_context(|| format!("{}", cli.config.display()))?;
    if cli.check {
        println!(
            "{}: ok, {} service(s) would start, in this order:",
            cli.config.display(),
            sup.services.len()
        );
        // What would run, spelled out: with `extends` the file alone does not say.
        for s in stack
            .services
            .iter()
            .filter(|s| s.enabled && filter(&s.name))
        {
            println!("  {}: {} {}", s.name, s.binary, s.args.join(" "));
            if s.realtime_priority > 0 {
                println!("      on SCHED_FIFO {}", s.realtime_priority);
            }
        }
        return Ok(0);
    }

    // From here a Ctrl-C or SIGTERM is noted and acted on in order (nothing started yet is
    // started; what runs is stopped and swept), never the default death mid-start.
    ipc_runtime::catch_termination_signals();
    // Held until this process exits, however it exits: no second supervisor starts on the
    // prefix meanwhile, so what the sweep below finds dead is really dead.
    let _claim = PrefixLock::acquire(&prefix)?;
    let ipc_config = ipc_runtime::ipc_config(Some(&prefix))?;
    let stale = ipc_runtime::clean_domain(&ipc_config)
        .with_context(|| format!("cleaning the iceoryx2 prefix {prefix}"))?;
    report_stale(&prefix, &stale);
    // What a dead run's processes saved for their successors is not this run's.
    let old_state = ipc_runtime::StateFile::remove_all(&prefix);
    if old_state > 0 {
        info!(
            files = old_state,
            "removed the saved state of an earlier run"
        );
    }
    if cli.clean {
        if !stale.dead_nodes_failed.is_empty() {
            println!(
                "iceoryx2 could not clean {} dead node(s) ({}); their files were removed by name{}",
                stale.dead_nodes_failed.len(),
                stale.dead_nodes_failed.join("; "),
                if stale.alive_nodes.is_empty() {
                    ""
                } else {
                    " once nothing is alive"
                }
            );
        }
        println!(
            "prefix {prefix}: removed {} dead node(s), {} half-removed service(s), {} file(s); {} process(es) alive{}",
            stale.dead_nodes_removed.len() + stale.dead_nodes_failed.len(),
            stale.half_removed_services.len(),
            stale.files_removed.len(),
            stale.alive_nodes.len(),
            if stale.alive_nodes.is_empty() {
                String::new()
            } else {
                format!(": {}", stale.alive_nodes.join(", "))
            }
        );
        return Ok(if stale.alive_nodes.is_empty() { 0 } else { 1 });
    }
    let ipc = Ipc::with_config("supervisor", &ipc_config).context("supervisor node")?;
    let mut health = HealthReporter::new(&ipc).context("topic system/health")?;
    // Every child's health is also its heartbeat (the stall watch).
    let mut heartbeats = ipc
        .subscriber_with_buffer(&ipc_types::topics::HEALTH, 256)
        .context("topic system/health")?;

    info!(stack = %stack.stack.name, config = %cli.config.display(), prefix, services = sup.services.len(), "starting");
    if sup.services.is_empty() {
        warn!("no services to start: the config lists none that are enabled");
    }
    if ipc.termination_requested() {
        info!("stopped by a signal before any service started");
        drop(heartbeats);
        drop(health);
        drop(ipc);
        ipc_runtime::clean_domain(&ipc_config)?;
        return Ok(0);
    }
    let (events, _) = sup.start_in_order(|pid, timeout| {
        let until = Instant::now() + timeout;
        while Instant::now() < until && !ipc.termination_requested() {
            while let Ok(Some(h)) = heartbeats.try_recv() {
                if h.pid == pid {
                    return true;
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        warn!(
            pid,
            "no health within {} ms: starting the next services anyway",
            timeout.as_millis()
        );
        !ipc.termination_requested()
    });
    for e in events {
        log_event(&e);
    }
    info!("status\n{}", sup.status_table());

    let mut rate = RateLoop::new(stack.stack.rate_hz);
    let mut exit_code = 0;
    let mut last_sweep = Instant::now();
    health.set_state(HealthState::Running);
    while rate.tick(&ipc) {
        loop {
            match heartbeats.try_recv() {
                Ok(Some(h)) => sup.on_health(h.pid, Instant::now()),
                Ok(None) => break,
                Err(e) => {
                    health.error(format!("reading system/health: {e}"));
                    break;
                }
            }
        }
        let events = sup.poll();
        let someone_died = events.iter().any(|e| matches!(e, Event::Exited { .. }));
        for e in &events {
            log_event(e);
        }
        // A dead child's node still holds publisher slots and files: free them before its
        // restart, and sweep now and then for nodes that died some other way.
        if someone_died || last_sweep.elapsed() >= Duration::from_secs(1) {
            last_sweep = Instant::now();
            match ipc_runtime::clean_domain(&ipc_config) {
                Ok(c) => {
                    if !c.dead_nodes_removed.is_empty() {
                        info!(nodes = ?c.dead_nodes_removed, "cleaned dead nodes");
                    }
                    if !c.half_removed_services.is_empty() {
                        warn!(services = ?c.half_removed_services, "removed half-removed services");
                    }
                }
                Err(e) => health.error(format!("dead node sweep: {e}")),
            }
        }
        if !events.is_empty() {
            info!("status\n{}", sup.status_table());
        }
        let given_up = sup.given_up();
        if !given_up.is_empty() && health.state() != HealthState::Degraded {
            health.set_state(HealthState::Degraded);
            health.error(format!("gave up on: {}", given_up.join(", ")));
        }
        if let Err(e) = health.maybe_report(&mut rate) {
            warn!("health: {e}");
        }
        if let Some((name, code)) = sup.ended_by() {
            info!(service = name, code, "its exit ends the stack");
            exit_code = code;
            break;
        }
    }

    info!(
        "stopping {} service(s) in reverse order",
        sup.services.len()
    );
    health.set_state(HealthState::Stopping);
    let _ = health.report(rate.stats());
    sup.stop_all();
    drop(heartbeats);
    drop(health);
    drop(ipc);
    let cleanup = ipc_runtime::clean_domain(&ipc_config)?;
    ipc_runtime::StateFile::remove_all(&prefix);
    if !cleanup.dead_nodes_removed.is_empty() {
        info!(nodes = ?cleanup.dead_nodes_removed, "cleaned nodes that did not exit cleanly");
    }
    if !cleanup.half_removed_services.is_empty() {
        warn!(services = ?cleanup.half_removed_services, "removed half-removed services");
    }
    if cleanup.alive_nodes.is_empty() {
        info!("stopped; no shared memory left under prefix {prefix}");
    } else {
        warn!(nodes = ?cleanup.alive_nodes, "stopped, but nodes not started by this supervisor still use prefix {prefix}");
    }
    Ok(exit_code)
}
