//! `voice`: the handler's voice in the stack.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use ipc_runtime::{config, logging, HealthReporter, Ipc, RateLoop};
use ipc_types::{topics, HealthState};
use tracing::{info, warn};
use voice::speaker::espeak_available;
use voice::{Engine, Phrases, Speaker, VoiceConfig, VoiceNode};

/// Speaks what a blind handler needs to hear, briefly and when it happens: a junction where
/// the robot waits for their choice, the turn it takes on a tug, a tug it refuses, a way
/// blocked, arrival, and warnings (localisation lost, a service failing). Through espeak-ng
/// where it is installed (`apt-get install espeak-ng`), else the phrases go to the log. The
/// phrases are config/voice/phrases.toml.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    #[arg(long, default_value = "config/voice.toml")]
    config: PathBuf,
    /// Log the phrases only, even where espeak-ng is installed.
    #[arg(long)]
    quiet: bool,
}

fn main() -> ExitCode {
    logging::init(None);
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("voice: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let cfg: VoiceConfig = config::load(&cli.config)?;
    let phrases = Phrases::load(&cfg.phrases)
        .with_context(|| format!("{}: `phrases`", cli.config.display()))?;
    let engine = match (cfg.engine.as_str(), cli.quiet) {
        ("espeak-ng", false) if espeak_available() => Engine::EspeakNg,
        ("espeak-ng", false) => {
            warn!("espeak-ng is not installed (apt-get install espeak-ng): phrases go to the log");
            Engine::Log
        }
        _ => Engine::Log,
    };
    info!(engine = ?engine, voice = %cfg.voice, phrases = %cfg.phrases.display(), "voice");
    let mut node = VoiceNode::new(phrases, &cfg);
    let mut speaker = Speaker::new(engine, &cfg.voice, cfg.words_per_minute, cfg.queue_max);
    let ipc = Ipc::new(&ipc_runtime::node_name("voice"))?;
    let mut tugs = ipc.subscriber(&topics::TUG).context("intent/tug")?;
    let mut goals = ipc.subscriber(&topics::GOAL).context("intent/goal")?;
    let mut cues = ipc.subscriber(&topics::CUE).context("intent/cue")?;
    let mut poses = ipc.subscriber(&topics::POSE).context("localisation/pose")?;
    let mut healths = ipc.subscriber(&topics::HEALTH).context("system/health")?;
    let mut health = HealthReporter::new(&ipc)?;
    health.set_state(if engine == Engine::EspeakNg {
        HealthState::Running
    } else {
        HealthState::Degraded
    });
    if engine == Engine::Log {
        health.error("speaking to the log only (no espeak-ng)");
    }
    let mut rate = RateLoop::new(20.0);
    let start = Instant::now();
    let mut dropped = 0;
    while rate.tick(&ipc) {
        let now = start.elapsed().as_secs_f64();
        let mut said = Vec::new();
        while let Some(t) = tugs.try_recv()? {
            said.extend(node.on_tug(&t, now));
        }
        while let Some(g) = goals.try_recv()? {
            said.extend(node.on_goal(&g, now));
        }
        while let Some(c) = cues.try_recv()? {
            said.extend(node.on_cue(&c, now));
        }
        while let Some(p) = poses.try_recv()? {
            said.extend(node.on_pose(&p, now));
        }
        while let Some(h) = healths.try_recv()? {
            said.extend(node.on_health(&h, now));
        }
        for u in said {
            speaker.say(u);
        }
        speaker.poll();
        if speaker.dropped != dropped {
            dropped = speaker.dropped;
            health.error(format!("{dropped} phrases dropped (too many at once)"));
        }
        health.maybe_report(&mut rate)?;
    }
    // The last phrase ("arrived") is not cut off by the stack stopping.
    let deadline = Instant::now() + Duration::from_secs(3);
    while speaker.waiting().next().is_some() && Instant::now() < deadline {
        speaker.poll();
        std::thread::sleep(Duration::from_millis(50));
    }
    speaker.finish();
    Ok(())
}
