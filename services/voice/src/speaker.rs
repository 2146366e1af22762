//! Speaking: espeak-ng one phrase at a time (a new phrase waits for the one being said,
//! warnings ahead of the rest), every phrase also in the log.

use std::collections::VecDeque;
use std::path::Path;
use std::process::{Child, Command, Stdio};

use tracing::{info, warn};

use crate::node::Utterance;

/// How phrases come out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    EspeakNg,
    /// The log only (espeak-ng absent, or asked for).
    Log,
}

/// Whether `espeak-ng` runs here.
pub fn espeak_available() -> bool {
    Command::new("espeak-ng")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Renders `text` to a WAV file through espeak-ng (what the tests listen to).
pub fn render_wav(
    text: &str,
    path: &Path,
    voice: &str,
    words_per_minute: u32,
) -> std::io::Result<()> {
    let status = Command::new("espeak-ng")
        .args(["-v", voice, "-s", &words_per_minute.to_string(), "-w"])
        .arg(path)
        .arg("--")
        .arg(text)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()?;
    if status.success() {
        Ok(())
    } else {
        Err(std::io::Error::other(format!(
            "espeak-ng exited with {status}"
        )))
    }
}

pub struct Speaker {
    pub engine: Engine,
    voice: String,
    words_per_minute: u32,
    queue_max: usize,
    queue: VecDeque<Utterance>,
    speaking: Option<Child>,
    /// Phrases dropped because the queue was full.
    pub dropped: u64,
}

impl Speaker {
    pub fn new(engine: Engine, voice: &str, words_per_minute: u32, queue_max: usize) -> Self {
        Self {
            engine,
            voice: voice.into(),
            words_per_minute,
            queue_max: queue_max.max(1),
            queue: VecDeque::new(),
            speaking: None,
            dropped: 0,
        }
    }

    /// Queues a phrase (a warning ahead of ordinary ones); a full queue loses its oldest
    /// ordinary phrase, or the new one if all are warnings.
    pub fn say(&mut self, u: Utterance) {
        info!(cue = ?u.cue, "says: {}", u.text);
        if self.queue.len() >= self.queue_max {
            match self.queue.iter().position(|q| !q.cue.is_warning()) {
                Some(i) => {
                    self.queue.remove(i);
                }
                None => {
                    self.dropped += 1;
                    return;
                }
            }
            self.dropped += 1;
        }
        if u.cue.is_warning() {
            let at = self.queue.iter().take_while(|q| q.cue.is_warning()).count();
            self.queue.insert(at, u);
        } else {
            self.queue.push_back(u);
        }
    }

    /// Phrases waiting.
    pub fn waiting(&self) -> impl Iterator<Item = &Utterance> {
        self.queue.iter()
    }

    /// Starts the next phrase once the last one is done. Call it every cycle.
    pub fn poll(&mut self) {
        if let Some(child) = self.speaking.as_mut() {
            match child.try_wait() {
                Ok(None) => return,
                Ok(Some(_)) | Err(_) => self.speaking = None,
            }
        }
        let Some(next) = self.queue.pop_front() else {
            return;
        };
        if self.engine == Engine::Log {
            return;
        }
        let spawned = Command::new("espeak-ng")
            .args([
                "-v",
                &self.voice,
                "-s",
                &self.words_per_minute.to_string(),
                "--",
            ])
            .arg(&next.text)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            // No sound card (a robot's computer often has none until it is set up) is
            // espeak-ng's own complaint, not ours.
            .stderr(Stdio::null())
            .spawn();
        match spawned {
            Ok(child) => self.speaking = Some(child),
            Err(e) => {
                warn!("espeak-ng could not start ({e}): phrases go to the log only");
                self.engine = Engine::Log;
            }
        }
    }

    /// Waits for the phrase being spoken (at exit, so the last word is not cut off).
    pub fn finish(&mut self) {
        if let Some(mut c) = self.speaking.take() {
            let _ = c.wait();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::Cue;

    fn u(cue: Cue) -> Utterance {
        Utterance {
            text: format!("{cue:?}"),
            cue,
        }
    }

    #[test]
    fn warnings_go_first_and_a_full_queue_drops_the_oldest_ordinary_phrase() {
        let mut s = Speaker::new(Engine::Log, "en", 165, 3);
        s.say(u(Cue::TurningLeft));
        s.say(u(Cue::Blocked));
        s.say(u(Cue::LocalisationLost));
        let order: Vec<&Cue> = s.waiting().map(|u| &u.cue).collect();
        assert_eq!(
            order,
            [&Cue::LocalisationLost, &Cue::TurningLeft, &Cue::Blocked]
        );
        s.say(u(Cue::Arrived));
        let order: Vec<&Cue> = s.waiting().map(|u| &u.cue).collect();
        assert_eq!(
            order,
            [&Cue::LocalisationLost, &Cue::Blocked, &Cue::Arrived]
        );
        assert_eq!(s.dropped, 1);
        // The log engine takes one a cycle.
        s.poll();
        assert_eq!(s.waiting().count(), 2);
    }
}
