//! The shipped phrases load, and espeak-ng (where it is installed) turns each into sound,
//! not silence.

use std::path::{Path, PathBuf};

use voice::speaker::{espeak_available, render_wav};
use voice::{Phrases, VoiceConfig};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn shipped() -> (VoiceConfig, Phrases) {
    let cfg: VoiceConfig = ipc_runtime::config::load(&root().join("config/voice.toml")).unwrap();
    let phrases = Phrases::load(&root().join(&cfg.phrases)).unwrap();
    (cfg, phrases)
}

#[test]
fn a_broken_phrase_file_is_named_with_its_key() {
    let dir = std::env::temp_dir().join(format!("se-voice-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root().join("config/voice/phrases.toml")).unwrap();
    let file = dir.join("phrases.toml");
    std::fs::write(
        &file,
        text.replace("arrived = \"Arrived.\"", "arrived = \"\""),
    )
    .unwrap();
    let e = Phrases::load(&file).unwrap_err().to_string();
    assert!(e.contains("phrases.toml") && e.contains("arrived"), "{e}");
    std::fs::write(&file, format!("{text}\nsing = \"la\"\n")).unwrap();
    let e = Phrases::load(&file).unwrap_err().to_string();
    assert!(e.contains("sing"), "{e}");
    let _ = std::fs::remove_dir_all(dir);
}

/// RMS of a 16-bit PCM WAV's samples (espeak-ng writes mono 16-bit).
fn rms(wav: &[u8]) -> f64 {
    let data = wav
        .windows(4)
        .position(|w| w == b"data")
        .expect("a data chunk")
        + 8;
    let samples: Vec<f64> = wav[data..]
        .chunks_exact(2)
        .map(|b| f64::from(i16::from_le_bytes([b[0], b[1]])))
        .collect();
    if samples.is_empty() {
        return 0.0;
    }
    (samples.iter().map(|s| s * s).sum::<f64>() / samples.len() as f64).sqrt()
}

#[test]
fn every_shipped_phrase_is_spoken_aloud() {
    let (cfg, p) = shipped();
    if !espeak_available() {
        eprintln!("skipped: espeak-ng is not installed (apt-get install espeak-ng)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("se-voice-wav-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let silence = dir.join("silence.wav");
    render_wav(" ", &silence, &cfg.voice, cfg.words_per_minute).unwrap();
    let quiet = rms(&std::fs::read(&silence).unwrap());
    for (key, text) in [
        ("junction", p.junction.as_str()),
        ("turning_left", &p.turning_left),
        ("turning_right", &p.turning_right),
        ("refused", &p.refused),
        ("blocked", &p.blocked),
        ("stopping", &p.stopping),
        ("arrived", &p.arrived),
        ("localisation_lost", &p.localisation_lost),
        (
            "service_failing",
            &p.service_failing.replace("{service}", "locomotion"),
        ),
    ] {
        let wav = dir.join(format!("{key}.wav"));
        render_wav(text, &wav, &cfg.voice, cfg.words_per_minute).unwrap();
        let bytes = std::fs::read(&wav).unwrap();
        let level = rms(&bytes);
        // Speech is loud next to nothing: 16-bit speech runs in the thousands.
        assert!(
            level > 300.0 && level > 10.0 * quiet,
            "{key}: \"{text}\" rms {level:.0} (silence {quiet:.0})"
        );
        // And about as long as the words take: at least 0.3 s of audio at 22 kHz.
        assert!(
            bytes.len() > 2 * 22050 * 3 / 10,
            "{key}: {} bytes",
            bytes.len()
        );
    }
    let _ = std::fs::remove_dir_all(dir);
}
