//! `ipc-bench --control-loop`: the latency of the stack's control path through the real
//! binaries.
//!
//! The supervisor starts the stack under a prefix of its own: `sim` and `locomotion` alone
//! (`--only sim,locomotion`; this process then commands a slow circle on planner/cmd_vel, so
//! that the controller computes a walk, not a stand), or the whole stack of the config (the
//! guided walk: recorder, estimator, localisation, planner, intent, referee). This process
//! subscribes to robot/low_cmd as the robot side does, on the path `ipc-runtime` gives
//! that topic by default, and takes each command's `state_seq` and `state_stamp_ns` (the
//! LowState it was computed from, LowCmd.v2): the latency is the command's arrival here
//! minus the state's publish stamp, both CLOCK_MONOTONIC. Beside it, the publish-to-publish
//! time (the command's own stamp minus the state's), which leaves out the last wake-up.
//! The CPU of each process comes from /proc over the measured window.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use ipc_runtime::{ipc_config, monotonic_ns, procfs, Ipc};
use ipc_types::{topics, VelocityCommand, WakeUp};

use crate::percentile;

#[derive(Debug, clap::Args)]
pub struct ControlLoopArgs {
    /// Controllers to measure: model-based (config/sim.toml's stack), learned
    /// (config/sim-learned.toml's).
    #[arg(long, value_delimiter = ',', default_value = "model-based,learned")]
    pub controllers: Vec<String>,
    /// alone: sim and locomotion only; full: every process of the stack config.
    #[arg(long, value_delimiter = ',', default_value = "alone,full")]
    pub setups: Vec<String>,
    /// Seconds measured per cell, after the warm-up.
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f64,
    /// Seconds from the first command to the start of the measurement (the stand-up).
    #[arg(long, default_value_t = 6.0)]
    pub warmup_s: f64,
    /// Where the stack's binaries are (default: beside this one, e.g. target/release).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// The stack config of each controller.
    #[arg(long, default_value = "config/sim.toml")]
    pub model_based_config: PathBuf,
    #[arg(long, default_value = "config/sim-learned.toml")]
    pub learned_config: PathBuf,
    /// How locomotion waits for robot/low_state (SEEING_EYE_CONTROL_WAKE, its
    /// `control_subscriber`): paced (the stack's default), event (as before it), or both,
    /// one cell each (the default).
    #[arg(long, value_delimiter = ',', default_value = "paced,event")]
    pub control_wake: Vec<Wake>,
    /// How this process waits for each robot/low_cmd: event (as every subscriber but the
    /// control loop's does, the default) or paced (a robot side that waits for its command).
    #[arg(long, value_enum, default_value_t = Wake::Event)]
    pub command_wake: Wake,
    /// on: the stack's own scheduling (the config's `realtime_priority` for sim and
    /// locomotion) and this process's subscriber, the robot side's stand-in, at
    /// `--realtime-priority`; off: everything on the normal scheduler (`supervisor
    /// --no-realtime`); or both, one cell each (the default).
    #[arg(long, value_delimiter = ',', default_value = "on,off")]
    pub realtime: Vec<Realtime>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Realtime {
    On,
    Off,
}

impl Realtime {
    fn name(self) -> &'static str {
        match self {
            Realtime::On => "on",
            Realtime::Off => "off",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Wake {
    Event,
    Paced,
}

impl Wake {
    fn name(self) -> &'static str {
        match self {
            Wake::Event => "event",
            Wake::Paced => "paced",
        }
    }
}

/// One cell's figures.
struct Cell {
    commands: usize,
    lost: u64,
    median_us: f64,
    p99_us: f64,
    max_us: f64,
    publish_median_us: f64,
    publish_p99_us: f64,
    cpu_pct: Vec<(String, f64)>,
    wake: Option<String>,
}

pub fn run(args: &ControlLoopArgs, realtime_priority: u8) -> Result<()> {
    for c in &args.controllers {
        if !["model-based", "learned"].contains(&c.as_str()) {
            bail!("unknown controller `{c}` (known: model-based, learned)");
        }
    }
    for s in &args.setups {
        if !["alone", "full"].contains(&s.as_str()) {
            bail!("unknown setup `{s}` (known: alone, full)");
        }
    }
    if !(args.seconds > 0.0 && args.seconds.is_finite()) {
        bail!("--seconds must be positive");
    }
    let bin_dir = match &args.bin_dir {
        Some(d) => d.clone(),
        None => std::env::current_exe()?
            .parent()
            .context("the binary's folder")?
            .to_path_buf(),
    };
    let supervisor = bin_dir.join("supervisor");
    if !supervisor.exists() {
        bail!(
            "{} not found: build the stack first (`cargo build --release --workspace --bins`) or give --bin-dir",
            supervisor.display()
        );
    }
    println!(
        "control-loop: robot/low_state from sim to the robot/low_cmd answering it from locomotion, {} s per cell after {} s of warm-up, on {} cores; wake: locomotion's wake-up on robot/low_state (the stack's: paced); commands received here on the {} wake-up",
        args.seconds,
        args.warmup_s,
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        args.command_wake.name(),
    );
    for controller in &args.controllers {
        let config = if controller == "learned" {
            &args.learned_config
        } else {
            &args.model_based_config
        };
        for (setup, wake, rt) in args.setups.iter().flat_map(|s| {
            args.control_wake
                .iter()
                .flat_map(move |w| args.realtime.iter().map(move |r| (s, *w, *r)))
        }) {
            // A thread per cell, so that its scheduler is the cell's alone.
            let cell = std::thread::scope(|scope| {
                scope
                    .spawn(|| {
                        let scheduler = match rt {
                            Realtime::On => crate::realtime(realtime_priority),
                            Realtime::Off => "normal scheduler".into(),
                        };
                        println!("  cell: {controller}, stack {setup}, locomotion wake {}, realtime {}: this process's subscriber on the {scheduler}", wake.name(), rt.name());
                        measure(&supervisor, config, setup, wake, rt, args)
                    })
                    .join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("the measuring thread panicked")))
            })
            .with_context(|| {
                format!(
                    "controller {controller}, stack {setup}, wake {}, realtime {}",
                    wake.name(),
                    rt.name()
                )
            })?;
            let loco = cell
                .cpu_pct
                .iter()
                .find(|(n, _)| n.starts_with("locomotion"))
                .map(|(_, c)| *c)
                .unwrap_or(f64::NAN);
            println!(
                "control-latency controller={controller} stack={setup} wake={} realtime={} median_us={:.1} p99_us={:.1} max_us={:.1} locomotion_cpu_pct={loco:.1} commands={} lost={} publish_to_publish_median_us={:.1} p99_us={:.1}",
                wake.name(), rt.name(), cell.median_us, cell.p99_us, cell.max_us, cell.commands, cell.lost,
                cell.publish_median_us, cell.publish_p99_us
            );
            let others: Vec<String> = cell
                .cpu_pct
                .iter()
                .map(|(n, c)| format!("{n}={c:.1}"))
                .collect();
            println!("  cpu_pct of one core: {}", others.join(" "));
            if let Some(w) = &cell.wake {
                println!("  this process's wake-ups on robot/low_cmd: {w}");
            }
        }
    }
    Ok(())
}

/// Stops the supervisor (SIGINT, as Ctrl-C) when dropped, whatever happened.
struct Stack {
    child: Child,
    prefix: String,
}

impl Drop for Stack {
    fn drop(&mut self) {
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGINT) };
        let end = Instant::now() + Duration::from_secs(15);
        while Instant::now() < end {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        if !matches!(self.child.try_wait(), Ok(Some(_))) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        if let Ok(config) = ipc_config(Some(&self.prefix)) {
            let _ = ipc_runtime::clean_domain(&config);
        }
    }
}

fn measure(
    supervisor: &Path,
    config: &Path,
    setup: &str,
    wake: Wake,
    rt: Realtime,
    args: &ControlLoopArgs,
) -> Result<Cell> {
    let prefix = format!("se_ctl_{}_{setup}_", std::process::id());
    let mut cmd = Command::new(supervisor);
    cmd.arg("--no-build").arg("--config").arg(config);
    if setup == "alone" {
        cmd.args(["--only", "sim,locomotion"]);
    }
    if rt == Realtime::Off {
        cmd.arg("--no-realtime");
    }
    let child = cmd
        .env(ipc_runtime::IPC_PREFIX_ENV, &prefix)
        .env(ipc_runtime::CONTROL_WAKE_ENV, wake.name())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .with_context(|| format!("starting {}", supervisor.display()))?;
    let mut stack = Stack { child, prefix };
    let sup_pid = stack.child.id();

    let ipc = Ipc::with_config("control-loop-bench", &ipc_config(Some(&stack.prefix))?)?;
    let mut low_cmd = ipc.subscriber_with_buffer(&topics::LOW_CMD, 64)?;
    low_cmd.set_wake(match args.command_wake {
        Wake::Event => WakeUp::Event,
        Wake::Paced => WakeUp::Paced,
    });
    let mut cmd_vel = if setup == "alone" {
        Some(ipc.publisher(&topics::CMD_VEL)?)
    } else {
        None
    };
    let walk = VelocityCommand {
        vx_m_s: 0.3,
        wz_rad_s: 0.3,
        ..Default::default()
    };

    // Warm-up: until commands flow, then the stand-up.
    let start = Instant::now();
    let mut first_command: Option<Instant> = None;
    let mut last_cmd_vel = Instant::now() - Duration::from_secs(1);
    let mut latencies = Vec::new();
    let mut publish = Vec::new();
    let mut measuring_since: Option<(Instant, CpuTicks)> = None;
    let mut last_seq: Option<u64> = None;
    let mut lost = 0u64;
    loop {
        if ipc_runtime::termination_signalled() {
            bail!("interrupted");
        }
        // std keeps the status once reaped, so the Drop's wait still sees it.
        if let Ok(Some(status)) = stack.child.try_wait() {
            bail!("the supervisor exited early ({status}): run it by hand with the same config to see why");
        }
        if let Some(p) = cmd_vel.as_mut() {
            if last_cmd_vel.elapsed() > Duration::from_millis(50) {
                p.send(walk)?;
                last_cmd_vel = Instant::now();
            }
        }
        low_cmd.wait(Duration::from_millis(50))?;
        while let Some(c) = low_cmd.try_recv()? {
            let now = monotonic_ns();
            first_command.get_or_insert_with(Instant::now);
            if c.state_stamp_ns == 0 {
                continue; // not an answer to a state (a LowCmd.v2 sender that leaves it out)
            }
            if let Some((_, _)) = &measuring_since {
                latencies.push(now.saturating_sub(c.state_stamp_ns));
                publish.push(c.header.stamp_ns.saturating_sub(c.state_stamp_ns));
                if let Some(prev) = last_seq {
                    lost += c.state_seq.saturating_sub(prev + 1);
                }
            }
            last_seq = Some(c.state_seq);
        }
        match (&measuring_since, first_command) {
            (None, Some(t)) if t.elapsed().as_secs_f64() >= args.warmup_s => {
                measuring_since = Some((Instant::now(), cpu_of_children(sup_pid)));
            }
            (Some((t, _)), _) if t.elapsed().as_secs_f64() >= args.seconds => break,
            (None, None) if start.elapsed() > Duration::from_secs(60) => {
                bail!("no robot/low_cmd within 60 s of starting the stack")
            }
            _ => {}
        }
    }
    let (t0, cpu0) = measuring_since.expect("measured");
    let wall = t0.elapsed().as_secs_f64();
    let cpu1 = cpu_of_children(sup_pid);
    let hz = procfs::clock_ticks_per_s();
    let mut cpu_pct: Vec<(String, f64)> = cpu1
        .iter()
        .filter_map(|(pid, (name, ticks))| {
            let before = cpu0.get(pid)?.1;
            let name = match ipc_runtime::sched::scheduler_of(*pid) {
                Some(ipc_runtime::sched::Scheduler::Fifo(p)) => format!("{name}[fifo{p}]"),
                _ => name.clone(),
            };
            Some((
                name,
                100.0 * ticks.saturating_sub(before) as f64 / hz / wall,
            ))
        })
        .collect();
    cpu_pct.sort_by(|a, b| a.0.cmp(&b.0));
    let wake = low_cmd.wake_stats().map(|w| {
        format!(
            "polled={} late_wake={} event={} polling_ms={:.1} ({})",
            w.polled,
            w.late_wake,
            w.event,
            w.polling_ns as f64 / 1e6,
            low_cmd.wake_state().unwrap_or_default()
        )
    });
    // This node first, so that the stack's cleanup finds nothing of the prefix alive.
    drop((low_cmd, cmd_vel, ipc));
    drop(stack);
    if latencies.is_empty() {
        bail!("no command answering a state arrived in the measured window");
    }
    latencies.sort_unstable();
    publish.sort_unstable();
    Ok(Cell {
        commands: latencies.len(),
        lost,
        median_us: percentile(&latencies, 50.0),
        p99_us: percentile(&latencies, 99.0),
        max_us: *latencies.last().expect("non-empty") as f64 / 1e3,
        publish_median_us: percentile(&publish, 50.0),
        publish_p99_us: percentile(&publish, 99.0),
        cpu_pct,
        wake,
    })
}

/// Command name and CPU ticks, by pid.
type CpuTicks = HashMap<u32, (String, u64)>;

/// CPU ticks of the supervisor's children (and the supervisor's, under its own name), by pid.
fn cpu_of_children(sup_pid: u32) -> CpuTicks {
    let mut out: CpuTicks = procfs::children_of(sup_pid)
        .into_iter()
        .map(|s| (s.pid, (s.comm, s.cpu_ticks)))
        .collect();
    if let Some(s) = procfs::stat(sup_pid) {
        out.insert(s.pid, (s.comm, s.cpu_ticks));
    }
    // This process too: its subscriber is the robot side's stand-in.
    if let Some(s) = procfs::stat(std::process::id()) {
        out.insert(s.pid, ("(ipc-bench)".into(), s.cpu_ticks));
    }
    out
}
