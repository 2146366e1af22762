//! A recording watched the same way as a live stack (`viz --replay FILE`, which `replay
//! --foxglove` runs): the recorder's raw channels fed to the same [`VizNode`] at the recorded
//! timing, with Foxglove's playback controls (play, pause, speed, seek).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use foxglove::websocket::{PlaybackCommand, PlaybackControlRequest, PlaybackState, PlaybackStatus};
use ipc_types::schema::RAW_ENCODING;
use ipc_types::{topics, Message, Topic};

use crate::node::VizNode;
use crate::scene::PathStyle;

#[derive(Debug, thiserror::Error)]
pub enum PlaybackError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not an MCAP file: {why}")]
    NotMcap { path: PathBuf, why: String },
    #[error("{path}: no message this view can show ({skipped})")]
    Empty { path: PathBuf, skipped: String },
}

/// One recorded message, its bytes as they lay in shared memory.
#[derive(Debug, Clone)]
pub struct Recorded {
    pub log_time_ns: u64,
    pub topic: &'static str,
    pub bytes: Vec<u8>,
}

/// The messages of a recording the view can show, in log-time order.
#[derive(Debug, Clone)]
pub struct Recording {
    pub messages: Vec<Recorded>,
    /// Topics left out, and why (another layout version, a topic the view does not draw).
    pub skipped: BTreeMap<String, String>,
}

impl Recording {
    pub fn read(path: &Path) -> Result<Self, PlaybackError> {
        let bytes = std::fs::read(path).map_err(|source| PlaybackError::Read {
            path: path.into(),
            source,
        })?;
        let stream = mcap::MessageStream::new_with_options(
            &bytes,
            mcap::read::Options::IgnoreEndMagic.into(),
        )
        .map_err(|e| PlaybackError::NotMcap {
            path: path.into(),
            why: e.to_string(),
        })?;
        let mut messages = Vec::new();
        let mut skipped = BTreeMap::new();
        for m in stream {
            // A killed recorder's file ends mid-chunk: what came before stands.
            let Ok(m) = m else { break };
            if m.channel.message_encoding != RAW_ENCODING {
                continue;
            }
            let recorded_as = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
            match shown_topic(&m.channel.topic) {
                Some(info) if info.schema.type_name == recorded_as => {
                    if m.data.len() == info.schema.size {
                        messages.push(Recorded {
                            log_time_ns: m.log_time,
                            topic: info.name,
                            bytes: m.data.into_owned(),
                        });
                    }
                }
                Some(info) => {
                    skipped.entry(m.channel.topic.clone()).or_insert_with(|| {
                        format!(
                            "recorded as {recorded_as}, this build reads {}",
                            info.schema.type_name
                        )
                    });
                }
                None => {
                    skipped
                        .entry(m.channel.topic.clone())
                        .or_insert_with(|| "not drawn by the view".into());
                }
            }
        }
        if messages.is_empty() {
            let skipped = skipped
                .iter()
                .map(|(t, why)| format!("{t}: {why}"))
                .collect::<Vec<_>>()
                .join("; ");
            return Err(PlaybackError::Empty {
                path: path.into(),
                skipped,
            });
        }
        messages.sort_by_key(|m| m.log_time_ns);
        Ok(Self { messages, skipped })
    }

    pub fn start_ns(&self) -> u64 {
        self.messages.first().map_or(0, |m| m.log_time_ns)
    }

    pub fn end_ns(&self) -> u64 {
        self.messages.last().map_or(0, |m| m.log_time_ns)
    }

    /// The index of the first message at or after `t_ns`.
    pub fn index_at(&self, t_ns: u64) -> usize {
        self.messages.partition_point(|m| m.log_time_ns < t_ns)
    }
}

/// The topics the view draws, as the live process subscribes to them.
const SHOWN: [&str; 14] = [
    topics::LOW_STATE.name,
    topics::BASE_VELOCITY.name,
    topics::POSE.name,
    topics::LIDAR_SCAN.name,
    topics::GOAL.name,
    topics::SIM_TRUTH.name,
    topics::FORCE_ESTIMATE.name,
    topics::CMD_VEL.name,
    topics::TUG.name,
    topics::HEALTH.name,
    topics::PARTICLES.name,
    topics::ROUTE.name,
    topics::TRAJECTORY.name,
    topics::OPERATOR.name,
];

fn shown_topic(name: &str) -> Option<ipc_types::TopicInfo> {
    SHOWN
        .contains(&name)
        .then(|| topics::by_name(name))
        .flatten()
}

fn decode<M: Message>(_topic: Topic<M>, bytes: &[u8]) -> Option<M> {
    M::from_bytes(bytes).ok()
}

/// Hands one recorded message to the node, as the live loop would; false when its bytes do
/// not decode.
pub fn feed(node: &mut VizNode, m: &Recorded) -> bool {
    let b = m.bytes.as_slice();
    macro_rules! to {
        ($topic:expr, $call:expr) => {
            match decode($topic, b) {
                Some(x) => {
                    #[allow(clippy::redundant_closure_call)]
                    ($call)(node, &x);
                    true
                }
                None => false,
            }
        };
    }
    match m.topic {
        t if t == topics::LOW_STATE.name => to!(topics::LOW_STATE, VizNode::on_low_state),
        t if t == topics::BASE_VELOCITY.name => to!(topics::BASE_VELOCITY, VizNode::on_velocity),
        t if t == topics::POSE.name => to!(topics::POSE, VizNode::on_pose),
        t if t == topics::LIDAR_SCAN.name => to!(topics::LIDAR_SCAN, VizNode::on_scan),
        t if t == topics::GOAL.name => to!(topics::GOAL, VizNode::on_goal),
        t if t == topics::SIM_TRUTH.name => to!(topics::SIM_TRUTH, VizNode::on_truth),
        t if t == topics::FORCE_ESTIMATE.name => to!(topics::FORCE_ESTIMATE, VizNode::on_force),
        t if t == topics::CMD_VEL.name => to!(topics::CMD_VEL, VizNode::on_cmd_vel),
        t if t == topics::TUG.name => to!(topics::TUG, VizNode::on_tug),
        t if t == topics::HEALTH.name => to!(topics::HEALTH, VizNode::on_health),
        t if t == topics::PARTICLES.name => to!(topics::PARTICLES, VizNode::on_particles),
        t if t == topics::ROUTE.name => to!(topics::ROUTE, |n: &mut VizNode, p| n
            .on_path(p, PathStyle::Route)),
        t if t == topics::TRAJECTORY.name => to!(topics::TRAJECTORY, |n: &mut VizNode, p| n
            .on_path(p, PathStyle::Trajectory)),
        t if t == topics::OPERATOR.name => {
            to!(topics::OPERATOR, VizNode::on_operator_command)
        }
        _ => false,
    }
}

/// Where playback stands: the recording's time runs at `speed` from an anchor while playing.
#[derive(Debug, Clone)]
pub struct Player {
    pub status: PlaybackStatus,
    pub speed: f32,
    start_ns: u64,
    end_ns: u64,
    anchor_media_ns: u64,
    anchor: Instant,
    /// A seek not yet acted on by the loop.
    seek_to: Option<u64>,
}

impl Player {
    /// Playing from the start at `speed`.
    pub fn new(start_ns: u64, end_ns: u64, speed: f32, now: Instant) -> Self {
        Self {
            status: PlaybackStatus::Playing,
            speed: sane_speed(speed),
            start_ns,
            end_ns,
            anchor_media_ns: start_ns,
            anchor: now,
            seek_to: None,
        }
    }

    /// The recording's time now.
    pub fn media_ns(&self, now: Instant) -> u64 {
        let t = match self.status {
            PlaybackStatus::Playing => {
                let dt = now.saturating_duration_since(self.anchor).as_secs_f64();
                self.anchor_media_ns + (dt * self.speed as f64 * 1e9) as u64
            }
            _ => self.anchor_media_ns,
        };
        t.clamp(self.start_ns, self.end_ns)
    }

    /// A client's play, pause, speed or seek; the state to answer with.
    pub fn apply(&mut self, request: &PlaybackControlRequest, now: Instant) -> PlaybackState {
        let media = self.media_ns(now);
        let ended = self.status == PlaybackStatus::Ended;
        self.anchor_media_ns = media;
        self.anchor = now;
        self.speed = sane_speed(request.playback_speed);
        if let Some(t) = request.seek_time {
            let t = t.clamp(self.start_ns, self.end_ns);
            self.anchor_media_ns = t;
            self.seek_to = Some(t);
        }
        self.status = match request.playback_command {
            // Play once it has ended starts over.
            PlaybackCommand::Play if ended && request.seek_time.is_none() => {
                self.anchor_media_ns = self.start_ns;
                self.seek_to = Some(self.start_ns);
                PlaybackStatus::Playing
            }
            PlaybackCommand::Play => PlaybackStatus::Playing,
            PlaybackCommand::Pause => PlaybackStatus::Paused,
        };
        PlaybackState {
            status: self.status,
            current_time: self.anchor_media_ns,
            playback_speed: self.speed,
            did_seek: self.seek_to.is_some(),
            request_id: Some(request.request_id.clone()),
        }
    }

    /// The seek the loop must act on, once.
    pub fn take_seek(&mut self) -> Option<u64> {
        self.seek_to.take()
    }

    /// The end is reached: stop there.
    pub fn end(&mut self, now: Instant) -> PlaybackState {
        self.anchor_media_ns = self.end_ns;
        self.anchor = now;
        self.status = PlaybackStatus::Ended;
        self.state(false)
    }

    pub fn state(&self, did_seek: bool) -> PlaybackState {
        PlaybackState {
            status: self.status,
            current_time: self.anchor_media_ns,
            playback_speed: self.speed,
            did_seek,
            request_id: None,
        }
    }
}

fn sane_speed(speed: f32) -> f32 {
    if speed.is_finite() && speed > 0.0 {
        speed.clamp(0.01, 100.0)
    } else {
        1.0
    }
}

/// The player as the server's listener shares it with the playback loop.
pub type SharedPlayer = Arc<Mutex<Player>>;
