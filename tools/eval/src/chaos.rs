//! `eval chaos`: the real stack (the supervisor and its processes, as the README's main command
//! runs them) walks the demo again and again while a seeded schedule signals its services at
//! random moments: SIGKILL, SIGTERM, or SIGSTOP for a while and then SIGCONT. Unlike the other
//! evaluations nothing here runs in-process: what is judged is what a user runs.
//!
//! Each walk is one run of the supervisor on one iceoryx2 prefix, so every start also meets
//! whatever the previous, killed-at-random run left. The harness watches from outside:
//! - falls from `sim/truth` (the simulation's ground truth, not the referee's word);
//! - every `robot/low_cmd` reaching the robot: the longest silence, the time spent past the
//!   robot side's hold (20 ms) and how often the robot side would have damped (1 s);
//! - each service's pid (a restart is a new one) and resident memory, from /proc;
//! - every recording of the walk, read back message by message: each publisher's sequence
//!   must run without a gap, except across a restart of the recorder itself (a new file) or
//!   while the recorder was stopped ([`audit_recordings`]);
//! - a hang: a stack that does not stop within [`STOP_TIMEOUT`] of SIGINT, or a walk that
//!   does not end on its own within the walk time-out (then interrupted).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use ipc_runtime::procfs;
use ipc_types::{topics, Header, Layout};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How long a stack may take to stop after SIGINT before it counts as hung (and is killed).
pub const STOP_TIMEOUT: Duration = Duration::from_secs(20);
/// The robot side's hold and damping deadlines without commands (config/sim/sim.toml).
pub const HOLD_AFTER_MS: f64 = 20.0;
pub const DAMP_AFTER_MS: f64 = 1000.0;
/// A gap at the start of a publisher's stream is the recorder's outage only when it shows
/// in a recorder's first seconds (the publisher started while no recorder ran).
const RECORDER_START_S: f64 = 3.0;

/// What a fault does to the process it hits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    Kill,
    Term,
    /// SIGSTOP, then SIGCONT after this long (if the process is still there: the supervisor
    /// kills a stalled service after its `stall_ms`).
    Stop {
        for_s: f64,
    },
}

impl FaultKind {
    pub fn label(&self) -> String {
        match self {
            FaultKind::Kill => "SIGKILL".into(),
            FaultKind::Term => "SIGTERM".into(),
            FaultKind::Stop { for_s } => format!("SIGSTOP {for_s:.1}s"),
        }
    }
}

/// One planned fault, `at_s` after the run's start.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    pub at_s: f64,
    pub service: String,
    pub kind: FaultKind,
}

/// The seeded fault plan: intervals uniform in [0.5, 1.5] x `mean_interval_s`, the service
/// uniform over `targets`, half SIGKILL, a quarter SIGTERM, a quarter SIGSTOP for 0.3 to 5 s.
pub struct Schedule {
    rng: ChaCha8Rng,
    targets: Vec<String>,
    mean_interval_s: f64,
    next_at_s: f64,
}

impl Schedule {
    pub fn new(seed: u64, targets: Vec<String>, mean_interval_s: f64) -> Self {
        assert!(!targets.is_empty() && mean_interval_s > 0.0);
        let mut s = Schedule {
            rng: ChaCha8Rng::seed_from_u64(seed),
            targets,
            mean_interval_s,
            next_at_s: 0.0,
        };
        s.next_at_s = s.interval();
        s
    }

    fn interval(&mut self) -> f64 {
        self.mean_interval_s * self.rng.random_range(0.5..1.5)
    }

    /// When the next fault is due.
    pub fn next_at_s(&self) -> f64 {
        self.next_at_s
    }

    /// The next fault (due at [`Schedule::next_at_s`]).
    pub fn pop(&mut self) -> Fault {
        let service = self.targets[self.rng.random_range(0..self.targets.len())].clone();
        let kind = match self.rng.random_range(0..4) {
            0 | 1 => FaultKind::Kill,
            2 => FaultKind::Term,
            _ => FaultKind::Stop {
                for_s: self.rng.random_range(0.3..5.0),
            },
        };
        let fault = Fault {
            at_s: self.next_at_s,
            service,
            kind,
        };
        self.next_at_s += self.interval();
        fault
    }
}

/// One message of a recording, as the audit needs it.
#[derive(Debug, Clone, Copy)]
pub struct RecordedMessage {
    pub publisher_id: u32,
    pub seq: u64,
    pub log_time_ns: u64,
}

/// The raw channels of one recording, read until its data ends (a killed recorder's file too,
/// up to its last complete chunk): topic -> messages in file order. Errors name the file.
pub fn read_recording(path: &Path) -> Result<BTreeMap<String, Vec<RecordedMessage>>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut reader = mcap::sans_io::LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_record_length_limit(bytes.len().max(1 << 20)),
    );
    let mut rest = &bytes[..];
    let mut raw_channels: HashMap<u16, String> = HashMap::new();
    let mut out: BTreeMap<String, Vec<RecordedMessage>> = BTreeMap::new();
    while let Some(event) = reader.next_event() {
        let record = match event {
            Ok(mcap::sans_io::LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
                continue;
            }
            Ok(mcap::sans_io::LinearReadEvent::Record { data, opcode }) => {
                mcap::parse_record(opcode, data)
            }
            // A killed writer's file ends mid-chunk: what came before stands.
            Err(_) => break,
        };
        match record {
            Ok(mcap::records::Record::Channel(c)) if c.message_encoding == "seeing_eye.raw" => {
                raw_channels.insert(c.id, c.topic);
            }
            Ok(mcap::records::Record::Message { header, data }) => {
                let Some(topic) = raw_channels.get(&header.channel_id) else {
                    continue;
                };
                let size = std::mem::size_of::<Header>();
                let Some(h) = data.get(..size).and_then(|b| Header::from_bytes(b).ok()) else {
                    return Err(format!(
                        "{}: a {topic} message of {} bytes has no header",
                        path.display(),
                        data.len()
                    ));
                };
                out.entry(topic.clone()).or_default().push(RecordedMessage {
                    publisher_id: h.publisher_id,
                    seq: h.seq,
                    log_time_ns: header.log_time,
                });
            }
            Ok(mcap::records::Record::DataEnd(_)) => break,
            Ok(_) => {}
            Err(_) => break,
        }
    }
    Ok(out)
}

/// What the recordings of one walk account for.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SequenceAudit {
    pub messages: u64,
    pub publishers: usize,
    /// Messages missing with no recorder outage to explain them: the figure that must be 0.
    pub lost: u64,
    /// Messages missing while the recorder was dead or stopped.
    pub recorder_outage: u64,
    /// A publisher's sequence number seen twice.
    pub duplicates: u64,
    /// The unexplained gaps, as `topic publisher=ID after=SEQ missing=N`, the first few.
    pub examples: Vec<String>,
}

/// Accounts for every publisher's sequence across the recordings of one walk, in the order
/// the recorders wrote them. A gap is the recorder's outage when the messages on either side
/// are in different files (the recorder restarted between them), when it overlaps a window
/// in which the recorder was stopped (`recorder_stopped_ns`, wall clock like the MCAP log
/// times), or, at the
/// start of a publisher's stream, when that stream begins in a later recorder's first
/// seconds. Every other missing message is lost.
pub fn audit_recordings(
    files: &[BTreeMap<String, Vec<RecordedMessage>>],
    recorder_stopped_ns: &[(u64, u64)],
) -> SequenceAudit {
    let mut audit = SequenceAudit::default();
    // (topic, publisher) -> (file index, message) in recording order.
    let mut streams: BTreeMap<(String, u32), Vec<(usize, RecordedMessage)>> = BTreeMap::new();
    let mut file_start_ns = vec![u64::MAX; files.len()];
    for (k, file) in files.iter().enumerate() {
        for (topic, messages) in file {
            for m in messages {
                audit.messages += 1;
                file_start_ns[k] = file_start_ns[k].min(m.log_time_ns);
                streams
                    .entry((topic.clone(), m.publisher_id))
                    .or_default()
                    .push((k, *m));
            }
        }
    }
    audit.publishers = streams.len();
    let stopped_between = |a: u64, b: u64| {
        recorder_stopped_ns
            .iter()
            .any(|&(from, to)| from <= b && to >= a)
    };
    for ((topic, publisher), stream) in &streams {
        let unexplained = |audit: &mut SequenceAudit, after: i64, missing: u64| {
            audit.lost += missing;
            if audit.examples.len() < 8 {
                audit.examples.push(format!(
                    "{topic} publisher={publisher} after={after} missing={missing}"
                ));
            }
        };
        let (first_file, first) = stream[0];
        if first.seq > 0 {
            let late_start = first_file > 0
                && first.log_time_ns < file_start_ns[first_file] + (RECORDER_START_S * 1e9) as u64;
            if late_start || stopped_between(0, first.log_time_ns) {
                audit.recorder_outage += first.seq;
            } else {
                unexplained(&mut audit, -1, first.seq);
            }
        }
        for pair in stream.windows(2) {
            let ((fa, a), (fb, b)) = (pair[0], pair[1]);
            if b.seq <= a.seq {
                // A restarted recorder is handed each publisher's last sample again (the
                // topic's history): a repeat, not a second copy within one recording.
                if fa == fb {
                    audit.duplicates += 1;
                }
                continue;
            }
            let missing = b.seq - a.seq - 1;
            if missing == 0 {
                continue;
            }
            if fa != fb || stopped_between(a.log_time_ns, b.log_time_ns) {
                audit.recorder_outage += missing;
            } else {
                unexplained(&mut audit, a.seq as i64, missing);
            }
        }
    }
    audit
}

/// A copy of the stack config with the recorder writing into `recordings`: the same stack,
/// its files kept apart from the user's own recordings. Errors name the file.
pub fn stack_config_recording_into(config: &Path, recordings: &Path) -> Result<String, String> {
    let text = std::fs::read_to_string(config).map_err(|e| format!("{}: {e}", config.display()))?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|e| format!("{}: {e}", config.display()))?;
    let services = table
        .get_mut("service")
        .and_then(|s| s.as_array_mut())
        .ok_or_else(|| format!("{}: no [[service]] tables", config.display()))?;
    for service in services {
        let Some(t) = service.as_table_mut() else {
            continue;
        };
        if t.get("binary").and_then(|b| b.as_str()) != Some("record") {
            continue;
        }
        let mut args: Vec<String> = t
            .get("args")
            .and_then(|a| a.as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        match args.iter().position(|a| a == "--output") {
            Some(i) if i + 1 < args.len() => args[i + 1] = recordings.display().to_string(),
            _ => args.extend(["--output".into(), recordings.display().to_string()]),
        }
        t.insert(
            "args".into(),
            toml::Value::Array(args.into_iter().map(toml::Value::String).collect()),
        );
    }
    toml::to_string(&table).map_err(|e| format!("{}: {e}", config.display()))
}

/// The run's settings.
#[derive(Debug, Clone)]
pub struct ChaosOptions {
    pub minutes: f64,
    pub seed: u64,
    /// The stack config (the README's main command's, `config/sim.toml`).
    pub config: PathBuf,
    pub output: PathBuf,
    pub mean_interval_s: f64,
    pub targets: Vec<String>,
    pub walk_timeout_s: f64,
    pub keep_recordings: bool,
    /// The iceoryx2 prefix every walk runs under.
    pub prefix: String,
    /// The folder holding `supervisor` and the services.
    pub bin_dir: PathBuf,
}

/// One walk's figures.
#[derive(Debug, Clone, Default)]
pub struct WalkReport {
    pub index: usize,
    pub reached: bool,
    /// Interrupted by the end of the run (not judged as a walk).
    pub cut: bool,
    pub timed_out: bool,
    pub hung: bool,
    pub wall_s: f64,
    pub faults: usize,
    pub falls: u32,
    pub restarts: usize,
    pub wrong_turns: f64,
    pub collisions: f64,
    pub max_cmd_gap_ms: f64,
    pub past_hold_s: f64,
    pub damped: u32,
    /// Services the supervisor gave up on (crash loop: more exits in its window than its
    /// `max_restarts`), by name.
    pub gave_up: Vec<String>,
    pub audit: SequenceAudit,
}

/// A service instance's memory over its life.
#[derive(Debug, Clone)]
struct Instance {
    service: String,
    first_seen: Instant,
    /// RSS once the process had run `SETTLE`, and the last one read.
    settled_rss: Option<u64>,
    last_rss: u64,
    last_seen: Instant,
}

/// Memory is judged from this long into a process's life (its start-up allocations done).
const SETTLE: Duration = Duration::from_secs(10);

/// The run's outcome.
#[derive(Debug, Clone, Default)]
pub struct ChaosReport {
    pub walks: Vec<WalkReport>,
    pub faults: Vec<(Fault, u32, bool)>,
    /// Per service: largest RSS growth of one instance after [`SETTLE`] (MB), the longest
    /// life seen (s), the largest RSS (MB).
    pub memory: BTreeMap<String, (f64, f64, f64)>,
    /// Files of the prefix left after the last stack stopped.
    pub leftovers: Vec<PathBuf>,
    pub minutes: f64,
}

impl ChaosReport {
    pub fn kills(&self) -> usize {
        self.faults
            .iter()
            .filter(|(_, _, applied)| *applied)
            .count()
    }
    pub fn walks_completed(&self) -> usize {
        self.walks.iter().filter(|w| w.reached).count()
    }
    pub fn falls(&self) -> u32 {
        self.walks.iter().map(|w| w.falls).sum()
    }
    pub fn lost(&self) -> u64 {
        self.walks.iter().map(|w| w.audit.lost).sum()
    }
    pub fn hangs(&self) -> usize {
        self.walks.iter().filter(|w| w.hung).count()
    }
    pub fn rss_growth_mb(&self) -> f64 {
        self.memory.values().map(|m| m.0).fold(0.0, f64::max)
    }
    pub fn summary_line(&self) -> String {
        format!(
            "chaos minutes={:.0} kills={} walks={} falls={} lost_sequences={} rss_growth_mb={:.1} hangs={}",
            self.minutes,
            self.kills(),
            self.walks_completed(),
            self.falls(),
            self.lost(),
            self.rss_growth_mb(),
            self.hangs()
        )
    }
}

/// The per-service memory table: growth of the worst instance after its first
/// [`SETTLE`] seconds, the longest life, the largest resident set.
pub fn memory_table(report: &ChaosReport) -> String {
    let mut out = format!(
        "{:<16} {:>16} {:>14} {:>12}\n",
        "service", "rss_growth_mb", "longest_life_s", "max_rss_mb"
    );
    for (service, (growth, life, max)) in &report.memory {
        out += &format!("{service:<16} {growth:>16.1} {life:>14.0} {max:>12.1}\n");
    }
    out
}

/// Writes chaos.csv (one row per walk) and faults.csv (one per planned fault) into `dir`.
pub fn write_report(report: &ChaosReport, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut walks = String::from(
        "walk,reached,cut,timed_out,hung,wall_s,faults,restarts,falls,wrong_turns,collisions,\
         max_cmd_gap_ms,past_hold_s,damped,gave_up,messages,lost,recorder_outage,duplicates\n",
    );
    for w in &report.walks {
        walks += &format!(
            "{},{},{},{},{},{:.1},{},{},{},{},{},{:.1},{:.3},{},{},{},{},{},{}\n",
            w.index,
            w.reached as u8,
            w.cut as u8,
            w.timed_out as u8,
            w.hung as u8,
            w.wall_s,
            w.faults,
            w.restarts,
            w.falls,
            w.wrong_turns,
            w.collisions,
            w.max_cmd_gap_ms,
            w.past_hold_s,
            w.damped,
            w.gave_up.join(" "),
            w.audit.messages,
            w.audit.lost,
            w.audit.recorder_outage,
            w.audit.duplicates
        );
    }
    let mut faults = String::from("at_s,service,signal,pid,applied\n");
    for (f, pid, applied) in &report.faults {
        faults += &format!(
            "{:.2},{},{},{pid},{}\n",
            f.at_s,
            f.service,
            f.kind.label(),
            *applied as u8
        );
    }
    let mut written = Vec::new();
    for (name, text) in [
        ("chaos.csv", walks),
        ("faults.csv", faults),
        ("memory.txt", memory_table(report)),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// A fault in force: a stopped process to continue later.
struct Stopped {
    pid: u32,
    supervisor: u32,
    until: Instant,
    service: String,
    from_ns: u64,
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: plain kill(2) on a pid we just found as the supervisor's child.
    unsafe { libc::kill(pid as libc::pid_t, sig) };
}

/// Runs the drill. `progress` gets one line per event worth a person's attention.
pub fn run(opts: &ChaosOptions, mut progress: impl FnMut(&str)) -> Result<ChaosReport, String> {
    let recordings = opts.output.join("recordings");
    std::fs::create_dir_all(&recordings).map_err(|e| format!("{}: {e}", recordings.display()))?;
    let stack_config = opts.output.join("stack.toml");
    let text = stack_config_recording_into(&opts.config, &recordings)?;
    std::fs::write(&stack_config, text).map_err(|e| format!("{}: {e}", stack_config.display()))?;
    let supervisor_bin = opts.bin_dir.join("supervisor");
    if !supervisor_bin.exists() {
        return Err(format!(
            "{} not found: build the stack first (cargo build --release --workspace --bins)",
            supervisor_bin.display()
        ));
    }
    let ipc_config =
        ipc_runtime::ipc_config(Some(&opts.prefix)).map_err(|e| format!("iceoryx2 config: {e}"))?;
    let mut schedule = Schedule::new(opts.seed, opts.targets.clone(), opts.mean_interval_s);
    let run_start = Instant::now();
    let run_end = run_start + Duration::from_secs_f64(opts.minutes * 60.0);
    let mut report = ChaosReport {
        minutes: opts.minutes,
        ..Default::default()
    };
    // By walk and pid: pids come round again within an hour, processes never outlive a walk.
    let mut instances: HashMap<(usize, u32), Instance> = HashMap::new();
    let mut index = 0;
    // Ctrl-C ends the run as its time would: the walk under way is cut, the stack stopped,
    // and what was measured reported.
    ipc_runtime::catch_termination_signals();
    while Instant::now() < run_end && !ipc_runtime::termination_signalled() {
        index += 1;
        let walk = run_walk(
            opts,
            index,
            &supervisor_bin,
            &stack_config,
            &recordings,
            &ipc_config,
            &mut schedule,
            run_start,
            run_end,
            &mut report.faults,
            &mut instances,
            &mut progress,
        )?;
        progress(&format!(
            "walk {:>3}: {} in {:>5.1} s, {} faults, {} restarts, falls {}, wrong turns {}, \
             longest command silence {:.0} ms, damped {}, lost {} (recorder outage {}){}",
            walk.index,
            if walk.reached {
                "reached"
            } else if walk.cut {
                "cut at the end of the run"
            } else if walk.timed_out {
                "TIMED OUT"
            } else {
                "NOT reached"
            },
            walk.wall_s,
            walk.faults,
            walk.restarts,
            walk.falls,
            walk.wrong_turns,
            walk.max_cmd_gap_ms,
            walk.damped,
            walk.audit.lost,
            walk.audit.recorder_outage,
            if walk.hung { ", HUNG on stop" } else { "" },
        ));
        if !walk.gave_up.is_empty() {
            progress(&format!(
                "  the supervisor gave up on {}",
                walk.gave_up.join(", ")
            ));
        }
        for e in &walk.audit.examples {
            progress(&format!("  unexplained gap: {e}"));
        }
        report.walks.push(walk);
    }
    if ipc_runtime::termination_signalled() {
        // Interrupted: the figures cover the minutes that ran.
        report.minutes = run_start.elapsed().as_secs_f64() / 60.0;
        progress("interrupted: the run's figures cover the minutes before the signal");
    }
    for inst in instances.values() {
        let life_s = (inst.last_seen - inst.first_seen).as_secs_f64();
        let growth = inst
            .settled_rss
            .map(|s| inst.last_rss.saturating_sub(s) as f64 / 1e6)
            .unwrap_or(0.0);
        let e = report
            .memory
            .entry(inst.service.clone())
            .or_insert((0.0, 0.0, 0.0));
        e.0 = e.0.max(growth);
        e.1 = e.1.max(life_s);
        e.2 = e.2.max(inst.last_rss as f64 / 1e6);
    }
    report.leftovers = ipc_runtime::prefix_files(&ipc_config);
    Ok(report)
}

#[allow(clippy::too_many_arguments)]
fn run_walk(
    opts: &ChaosOptions,
    index: usize,
    supervisor_bin: &Path,
    stack_config: &Path,
    recordings: &Path,
    ipc_config: &iceoryx2::config::Config,
    schedule: &mut Schedule,
    run_start: Instant,
    run_end: Instant,
    faults: &mut Vec<(Fault, u32, bool)>,
    instances: &mut HashMap<(usize, u32), Instance>,
    progress: &mut impl FnMut(&str),
) -> Result<WalkReport, String> {
    let files_before = list_recordings(recordings);
    let log_path = opts.output.join(format!("walk-{index:03}.log"));
    let log =
        std::fs::File::create(&log_path).map_err(|e| format!("{}: {e}", log_path.display()))?;
    let log_err = log.try_clone().map_err(|e| e.to_string())?;
    let walk_start = Instant::now();
    let mut child: Child = Command::new(supervisor_bin)
        .arg("--no-build")
        .arg("--config")
        .arg(stack_config)
        .env(ipc_runtime::IPC_PREFIX_ENV, &opts.prefix)
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(log_err)
        .spawn()
        .map_err(|e| format!("{}: {e}", supervisor_bin.display()))?;
    let supervisor = child.id();
    let mut walk = WalkReport {
        index,
        ..Default::default()
    };
    let mut pids: BTreeMap<String, Vec<u32>> = BTreeMap::new();
    let mut stopped: Vec<Stopped> = Vec::new();
    let mut recorder_stopped: Vec<(u64, u64)> = Vec::new();
    // The observer joins once the simulation runs (after the supervisor's start-up sweep).
    let mut observer: Option<Observer> = None;
    let mut last_sample = Instant::now() - Duration::from_secs(1);
    let mut interrupted_at: Option<Instant> = None;
    let status = loop {
        if let Ok(Some(status)) = child.try_wait() {
            break Some(status);
        }
        let now = Instant::now();
        if observer.is_none()
            && interrupted_at.is_none()
            && procfs::child_named(supervisor, "sim").is_some()
        {
            observer = Observer::new(ipc_config).ok();
        }
        if let Some(o) = observer.as_mut() {
            o.poll(&mut walk);
        }
        if now - last_sample >= Duration::from_secs(1) {
            last_sample = now;
            sample_children(supervisor, index, &mut pids, instances, now);
        }
        // Continue the stopped ones whose time is up, unless the supervisor replaced them.
        stopped.retain(|s| {
            if now < s.until {
                return true;
            }
            if procfs::stat(s.pid).is_some_and(|p| p.ppid == s.supervisor && !p.is_zombie()) {
                signal(s.pid, libc::SIGCONT);
            }
            if s.service == "record" {
                recorder_stopped.push((s.from_ns, ipc_runtime::wall_time_ns() as u64));
            }
            false
        });
        let t_s = (now - run_start).as_secs_f64();
        if interrupted_at.is_none() && now < run_end && t_s >= schedule.next_at_s() {
            let fault = schedule.pop();
            let target = procfs::child_named(supervisor, &fault.service)
                .filter(|p| !p.is_zombie())
                .map(|p| p.pid);
            if let Some(pid) = target {
                match fault.kind {
                    FaultKind::Kill => signal(pid, libc::SIGKILL),
                    FaultKind::Term => signal(pid, libc::SIGTERM),
                    FaultKind::Stop { for_s } => {
                        signal(pid, libc::SIGSTOP);
                        stopped.push(Stopped {
                            pid,
                            supervisor,
                            until: now + Duration::from_secs_f64(for_s),
                            service: fault.service.clone(),
                            from_ns: ipc_runtime::wall_time_ns() as u64,
                        });
                    }
                }
                walk.faults += 1;
            }
            faults.push((fault, target.unwrap_or(0), target.is_some()));
        }
        let timed_out = (now - walk_start).as_secs_f64() > opts.walk_timeout_s;
        let ended = now >= run_end || ipc_runtime::termination_signalled();
        if interrupted_at.is_none() && (ended || timed_out) {
            walk.cut = ended && !timed_out;
            walk.timed_out = timed_out;
            if timed_out {
                progress(&format!(
                    "walk {index}: no end after {:.0} s: interrupting the stack",
                    opts.walk_timeout_s
                ));
            }
            for s in stopped.drain(..) {
                signal(s.pid, libc::SIGCONT);
            }
            // The observer leaves first: a stack that stops with a foreign node still on its
            // prefix rightly keeps the prefix's shared segment for it.
            observer = None;
            signal(supervisor, libc::SIGINT);
            interrupted_at = Some(now);
        }
        if let Some(at) = interrupted_at {
            if now - at > STOP_TIMEOUT {
                walk.hung = true;
                progress(&format!(
                    "walk {index}: the stack did not stop within {} s of SIGINT: killing it",
                    STOP_TIMEOUT.as_secs()
                ));
                let _ = child.kill();
                break child.wait().ok();
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    // A walk that ended on its own: the stack must still stop (it does when the referee
    // exits); the supervisor's exit is the stop.
    drop(observer);
    for s in stopped.drain(..) {
        signal(s.pid, libc::SIGCONT);
    }
    walk.wall_s = walk_start.elapsed().as_secs_f64();
    walk.restarts = pids.values().map(|p| p.len().saturating_sub(1)).sum();
    let log_text = std::fs::read_to_string(&log_path).unwrap_or_default();
    if let Some(fig) = demo::summary_figures(&log_text) {
        walk.reached = fig.get("reached").copied() == Some(1.0) && !walk.cut;
        walk.wrong_turns = fig.get("wrong_turns").copied().unwrap_or(0.0);
        walk.collisions = fig.get("collisions").copied().unwrap_or(0.0);
    }
    let _ = status;
    walk.gave_up = log_text
        .lines()
        .filter(|l| l.contains("CRASH LOOP"))
        .filter_map(|l| l.split("service=").nth(1))
        .map(|n| n.trim().to_string())
        .collect();
    let new_files: Vec<PathBuf> = list_recordings(recordings)
        .into_iter()
        .filter(|f| !files_before.contains(f))
        .collect();
    let mut read = Vec::new();
    for f in &new_files {
        read.push(read_recording(f)?);
    }
    walk.audit = audit_recordings(&read, &recorder_stopped);
    if !opts.keep_recordings {
        for f in &new_files {
            let _ = std::fs::remove_file(f);
        }
    }
    Ok(walk)
}

/// Recording files in `dir`, in the order their recorders started (the name carries the
/// start second and the pid; the modification time breaks no ties, so sort by creation).
fn list_recordings(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<(std::time::SystemTime, PathBuf)> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                .map(|p| {
                    let t = std::fs::metadata(&p)
                        .and_then(|m| m.created().or_else(|_| m.modified()))
                        .unwrap_or(std::time::UNIX_EPOCH);
                    (t, p)
                })
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    files.into_iter().map(|(_, p)| p).collect()
}

fn sample_children(
    supervisor: u32,
    walk: usize,
    pids: &mut BTreeMap<String, Vec<u32>>,
    instances: &mut HashMap<(usize, u32), Instance>,
    now: Instant,
) {
    for child in procfs::children_of(supervisor) {
        if child.is_zombie() {
            continue;
        }
        let seen = pids.entry(child.comm.clone()).or_default();
        if !seen.contains(&child.pid) {
            seen.push(child.pid);
        }
        let rss = child.rss_bytes();
        let inst = instances
            .entry((walk, child.pid))
            .or_insert_with(|| Instance {
                service: child.comm.clone(),
                first_seen: now,
                settled_rss: None,
                last_rss: rss,
                last_seen: now,
            });
        inst.last_rss = rss;
        inst.last_seen = now;
        if inst.settled_rss.is_none() && now - inst.first_seen >= SETTLE {
            inst.settled_rss = Some(rss);
        }
    }
}

/// The harness's own iceoryx2 node on the walk's prefix.
struct Observer {
    truth: ipc_runtime::Subscriber<ipc_types::SimTruth>,
    commands: ipc_runtime::Subscriber<ipc_types::LowCmd>,
    fallen: bool,
    last_cmd: Option<Instant>,
    // Kept last: the ports go before the node.
    _ipc: ipc_runtime::Ipc,
}

impl Observer {
    fn new(config: &iceoryx2::config::Config) -> Result<Self, ipc_runtime::IpcError> {
        let ipc = ipc_runtime::Ipc::with_config("chaos-observer", config)?;
        Ok(Observer {
            truth: ipc.subscriber_with_buffer(&topics::SIM_TRUTH, 256)?,
            commands: ipc.subscriber_with_buffer(&topics::LOW_CMD, 1024)?,
            fallen: false,
            last_cmd: None,
            _ipc: ipc,
        })
    }

    fn poll(&mut self, walk: &mut WalkReport) {
        let now = Instant::now();
        while let Ok(Some(t)) = self.truth.try_recv() {
            let fallen = t.fallen != 0;
            if fallen && !self.fallen {
                walk.falls += 1;
            }
            self.fallen = fallen;
        }
        let mut got = false;
        while let Ok(Some(_)) = self.commands.try_recv() {
            got = true;
        }
        if got {
            if let Some(last) = self.last_cmd {
                let gap_ms = (now - last).as_secs_f64() * 1e3;
                walk.max_cmd_gap_ms = walk.max_cmd_gap_ms.max(gap_ms);
                if gap_ms > HOLD_AFTER_MS {
                    walk.past_hold_s += (gap_ms - HOLD_AFTER_MS) / 1e3;
                }
                if gap_ms > DAMP_AFTER_MS {
                    walk.damped += 1;
                }
            }
            self.last_cmd = Some(now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn messages(publisher_id: u32, seqs: &[u64], t0_s: f64) -> Vec<RecordedMessage> {
        seqs.iter()
            .enumerate()
            .map(|(k, &seq)| RecordedMessage {
                publisher_id,
                seq,
                log_time_ns: ((t0_s + k as f64 * 0.01) * 1e9) as u64,
            })
            .collect()
    }

    fn file(topic: &str, m: Vec<RecordedMessage>) -> BTreeMap<String, Vec<RecordedMessage>> {
        BTreeMap::from([(topic.to_string(), m)])
    }

    #[test]
    fn a_gap_inside_one_recording_is_lost_and_one_across_a_recorder_restart_is_not() {
        let one = file("robot/low_state", messages(7 << 8, &[0, 1, 2, 5, 6], 10.0));
        let a = audit_recordings(&[one.clone()], &[]);
        assert_eq!((a.lost, a.recorder_outage), (2, 0));
        assert_eq!(a.examples.len(), 1);
        assert!(
            a.examples[0].contains("after=2 missing=2"),
            "{:?}",
            a.examples
        );

        // The same publisher's messages split over two recorders: the gap between files is
        // the recorder's.
        let first = file("robot/low_state", messages(7 << 8, &[0, 1, 2], 10.0));
        let second = file("robot/low_state", messages(7 << 8, &[40, 41], 11.0));
        let a = audit_recordings(&[first, second], &[]);
        assert_eq!((a.lost, a.recorder_outage, a.publishers), (0, 37, 1));
    }

    #[test]
    fn a_gap_while_the_recorder_was_stopped_is_its_outage() {
        let f = file("robot/low_state", messages(3 << 8, &[0, 1, 30, 31], 10.0));
        // The gap lies between the 2nd and 3rd message: 10.01 s .. 10.02 s.
        let stopped = [(10_005_000_000, 10_015_000_000)];
        assert_eq!(audit_recordings(&[f.clone()], &stopped).lost, 0);
        let elsewhere = [(20_000_000_000, 21_000_000_000)];
        assert_eq!(audit_recordings(&[f], &elsewhere).lost, 28);
    }

    #[test]
    fn a_stream_starting_late_is_explained_only_at_a_later_recorders_start() {
        // A publisher whose first recorded message is seq 5, in the first recorder: lost.
        let a = audit_recordings(
            &[file("estimate/force", messages(9 << 8, &[5, 6], 10.0))],
            &[],
        );
        assert_eq!(a.lost, 5);
        // In a restarted recorder's first seconds: the recorder's outage.
        let before = file("robot/low_state", messages(1 << 8, &[0, 1], 5.0));
        let mut after = file("robot/low_state", messages(1 << 8, &[90, 91], 8.0));
        after.insert("estimate/force".into(), messages(9 << 8, &[5, 6], 8.5));
        let a = audit_recordings(&[before.clone(), after], &[]);
        assert_eq!((a.lost, a.recorder_outage), (0, 88 + 5));
        // Long after that recorder started: lost.
        let mut late = file("robot/low_state", messages(1 << 8, &[90, 91], 8.0));
        late.insert("estimate/force".into(), messages(9 << 8, &[5, 6], 30.0));
        assert_eq!(audit_recordings(&[before, late], &[]).lost, 5);
    }

    #[test]
    fn repeats_are_counted_and_publishers_kept_apart() {
        let mut f = file("robot/low_cmd", messages(1 << 8, &[0, 1, 1, 2], 1.0));
        f.get_mut("robot/low_cmd")
            .unwrap()
            .extend(messages(2 << 8, &[0, 1], 1.05));
        let a = audit_recordings(&[f], &[]);
        assert_eq!(
            (a.lost, a.duplicates, a.publishers, a.messages),
            (0, 1, 2, 6)
        );
    }

    #[test]
    fn the_schedule_is_seeded_spaced_and_only_hits_its_targets() {
        let targets: Vec<String> = ["locomotion", "planner"].map(String::from).to_vec();
        let plan = |seed| {
            let mut s = Schedule::new(seed, targets.clone(), 4.0);
            (0..200).map(|_| s.pop()).collect::<Vec<_>>()
        };
        let a = plan(1);
        assert_eq!(a, plan(1));
        assert_ne!(a, plan(2));
        let mut last = 0.0;
        for f in &a {
            assert!(targets.contains(&f.service));
            let dt = f.at_s - last;
            assert!((2.0..=6.0).contains(&dt), "interval {dt}");
            last = f.at_s;
            if let FaultKind::Stop { for_s } = f.kind {
                assert!((0.3..5.0).contains(&for_s));
            }
        }
        let kills = a.iter().filter(|f| f.kind == FaultKind::Kill).count();
        let stops = a
            .iter()
            .filter(|f| matches!(f.kind, FaultKind::Stop { .. }))
            .count();
        assert!(
            (70..130).contains(&kills) && (25..75).contains(&stops),
            "{kills} {stops}"
        );
    }

    #[test]
    fn the_stack_config_copy_records_elsewhere_and_keeps_the_rest() {
        let dir = std::env::temp_dir().join(format!("chaos-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("stack.toml");
        std::fs::write(
            &path,
            "[stack]\nname = \"sim\"\n\n[[service]]\nname = \"record\"\nbinary = \"record\"\n\
             args = [\"--output\", \"recordings\", \"--flush-ms\", \"500\"]\n\n\
             [[service]]\nname = \"sim\"\nbinary = \"sim\"\n",
        )
        .unwrap();
        let text = stack_config_recording_into(&path, Path::new("/x/rec")).unwrap();
        let t: toml::Table = toml::from_str(&text).unwrap();
        let services = t["service"].as_array().unwrap();
        let args: Vec<&str> = services[0]["args"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(args, ["--output", "/x/rec", "--flush-ms", "500"]);
        assert_eq!(services[1]["binary"].as_str(), Some("sim"));
        assert_eq!(t["stack"]["name"].as_str(), Some("sim"));
        std::fs::write(&path, "[stack]\nname = \"sim\"\n").unwrap();
        let e = stack_config_recording_into(&path, Path::new("/x")).unwrap_err();
        assert!(e.contains("stack.toml") && e.contains("[[service]]"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
