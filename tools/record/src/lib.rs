//! The recorder's core, over any `Write + Seek`: every topic into MCAP, as raw bytes for
//! exact replay and as a decoded JSON twin that Foxglove (or any MCAP reader) understands.
//!
//! - Raw channel: topic name as is, message encoding `seeing_eye.raw`, schema named by the
//!   iceoryx2 type name with encoding `seeing_eye.layout` whose data is the layout (fields,
//!   types, offsets, units) from ipc-types: the file describes itself.
//! - JSON twin: topic `<topic>/json`, message encoding `json`, schema encoding `jsonschema`,
//!   named `foxglove.LaserScan` for the lidar, `foxglove.PoseInFrame` for poses and
//!   `foxglove.Log` for health state changes, and a generated JSON schema otherwise.
//!   Timestamps are `{sec, nsec}` of the publisher's clock (CLOCK_MONOTONIC).
//! - The MCAP `sequence` of each message is its header sequence; gaps are counted per
//!   publisher and written into the file's metadata (`seeing_eye.drops`) at close.
//! - [`Recorder::flush`] ends the current chunk; the binary calls it every second, so a
//!   killed recorder loses at most that much.

use std::collections::{BTreeMap, HashMap};
use std::io::{Seek, Write};

use ipc_runtime::SeqTracker;
use ipc_types::schema::{FieldKind, Schema};
use ipc_types::Header;
use serde_json::{json, Value};

pub use ipc_types::schema::{LAYOUT_ENCODING, RAW_ENCODING};

struct Channels {
    raw: u16,
    json: u16,
    /// `foxglove.FrameTransform` twin for poses.
    tf: Option<u16>,
    schema: &'static Schema,
    tracker: SeqTracker,
    count: u64,
    last_health_state: HashMap<u32, u8>,
}

/// Per-topic counts for the summary.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TopicSummary {
    pub type_name: String,
    pub messages: u64,
    pub lost: u64,
    pub publishers: usize,
}

pub struct Recorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    topics: BTreeMap<String, Channels>,
}

/// The layout description stored as the raw channel's schema.
pub fn layout_json(schema: &Schema) -> Value {
    let fields: Vec<Value> = schema
        .fields
        .iter()
        .map(|f| {
            let kind = match f.kind {
                FieldKind::Struct(inner) => json!({"struct": layout_json(inner)}),
                k => json!(k.type_label()),
            };
            json!({"name": f.name, "type": kind, "offset": f.offset, "count": f.count, "array": f.is_array, "unit": f.unit})
        })
        .collect();
    json!({"name": schema.name, "type_name": schema.type_name, "size": schema.size, "align": schema.align, "little_endian": true, "fields": fields})
}

fn stamp(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn twin_schema(schema: &Schema) -> (&'static str, Value) {
    let time = json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}});
    let vec3 = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}});
    let quat = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}});
    let pose = json!({"type": "object", "properties": {"position": vec3, "orientation": quat}});
    match schema.name {
        "LidarScan" => (
            "foxglove.LaserScan",
            json!({"type": "object", "properties": {
            "timestamp": time, "frame_id": {"type": "string"}, "pose": pose,
            "start_angle": {"type": "number"}, "end_angle": {"type": "number"},
            "ranges": {"type": "array", "items": {"type": "number"}},
            "intensities": {"type": "array", "items": {"type": "number"}}}}),
        ),
        "Pose2D" | "SimTruth" => (
            "foxglove.PoseInFrame",
            json!({"type": "object", "properties": {
            "timestamp": time, "frame_id": {"type": "string"}, "pose": pose}}),
        ),
        "Health" => (
            "foxglove.Log",
            json!({"type": "object", "properties": {
            "timestamp": time, "level": {"type": "integer"}, "message": {"type": "string"},
            "name": {"type": "string"}, "file": {"type": "string"}, "line": {"type": "integer"}}}),
        ),
        other => (
            Box::leak(format!("seeing_eye.{other}").into_boxed_str()),
            json!({"type": "object", "title": other}),
        ),
    }
}

/// A message's time for readers: its wall-clock stamp, else its monotonic one.
pub fn header_time_ns(header: &Header) -> u64 {
    match u64::try_from(header.wall_time_ns) {
        Ok(t) if t > 0 => t,
        _ => header.stamp_ns,
    }
}

/// The JSON twin of one message, or None when the twin skips it (health without a change).
fn twin(
    schema: &Schema,
    bytes: &[u8],
    decoded: &Value,
    last_state: &mut HashMap<u32, u8>,
    publisher: u32,
) -> Option<Value> {
    let ts = stamp(match decoded["header"]["wall_time_ns"].as_u64() {
        Some(t) if t > 0 => t,
        _ => decoded["header"]["stamp_ns"].as_u64().unwrap_or(0),
    });
    let yaw_quat =
        |yaw: f64| json!({"x": 0.0, "y": 0.0, "z": (yaw / 2.0).sin(), "w": (yaw / 2.0).cos()});
    Some(match schema.name {
        "LidarScan" => {
            let n = decoded["count"].as_u64().unwrap_or(0) as usize;
            let ranges: Vec<Value> = decoded["ranges_m"]
                .as_array()
                .map(|r| {
                    r.iter()
                        .take(n)
                        .map(|v| {
                            if v.is_null() {
                                json!(f64::MAX)
                            } else {
                                v.clone()
                            }
                        })
                        .collect()
                })
                .unwrap_or_default();
            let start = decoded["angle_min_rad"].as_f64().unwrap_or(0.0);
            let inc = decoded["angle_increment_rad"].as_f64().unwrap_or(0.0);
            json!({"timestamp": ts, "frame_id": "base", "pose": {"position": {"x": 0.1, "y": 0.0, "z": 0.1}, "orientation": yaw_quat(0.0)},
                   "start_angle": start, "end_angle": start + inc * n.saturating_sub(1) as f64, "ranges": ranges, "intensities": []})
        }
        "Pose2D" => json!({"timestamp": ts, "frame_id": "map", "pose": {
            "position": {"x": decoded["x_m"], "y": decoded["y_m"], "z": 0.0}, "orientation": yaw_quat(decoded["yaw_rad"].as_f64().unwrap_or(0.0))}}),
        "SimTruth" => {
            let p = &decoded["position_m"];
            let q = &decoded["orientation_wxyz"];
            json!({"timestamp": ts, "frame_id": "world", "pose": {"position": {"x": p[0], "y": p[1], "z": p[2]}, "orientation": {"w": q[0], "x": q[1], "y": q[2], "z": q[3]}}})
        }
        "Health" => {
            let state = bytes
                .get(core::mem::offset_of!(ipc_types::Health, state))
                .copied()
                .unwrap_or(0);
            if last_state.insert(publisher, state) == Some(state) {
                return None;
            }
            let name = ipc_types::HealthState::from_u8(state)
                .map(|s| s.name())
                .unwrap_or("unknown");
            // foxglove.Log levels: 2 info, 3 warning, 4 error.
            let level = match state {
                1 => 2,
                2 | 4 => 3,
                3 => 4,
                _ => 2,
            };
            json!({"timestamp": ts, "level": level, "name": decoded["node"], "file": "", "line": 0,
                   "message": format!("{name}{}", decoded["last_error"].as_str().filter(|e| !e.is_empty()).map(|e| format!(": {e}")).unwrap_or_default())})
        }
        _ => decoded.clone(),
    })
}

impl<W: Write + Seek> Recorder<W> {
    pub fn new(w: W) -> mcap::McapResult<Self> {
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("seeing_eye")
            .library(concat!("seeing-eye record ", env!("CARGO_PKG_VERSION")))
            .create(w)?;
        Ok(Self {
            writer,
            topics: BTreeMap::new(),
        })
    }

    pub fn has_topic(&self, topic: &str) -> bool {
        self.topics.contains_key(topic)
    }

    /// Declares a topic: its raw channel and its JSON twin (and a transform for poses).
    pub fn add_topic(&mut self, topic: &str, schema: &'static Schema) -> mcap::McapResult<()> {
        if self.topics.contains_key(topic) {
            return Ok(());
        }
        let layout = serde_json::to_vec(&layout_json(schema)).expect("serialisable");
        let raw_schema = self
            .writer
            .add_schema(schema.type_name, LAYOUT_ENCODING, &layout)?;
        let mut meta = BTreeMap::new();
        meta.insert("type_name".to_string(), schema.type_name.to_string());
        let raw = self
            .writer
            .add_channel(raw_schema, topic, RAW_ENCODING, &meta)?;
        let (name, js) = twin_schema(schema);
        let js = serde_json::to_vec(&js).expect("serialisable");
        let json_schema = self.writer.add_schema(name, "jsonschema", &js)?;
        let json = self
            .writer
            .add_channel(json_schema, &format!("{topic}/json"), "json", &meta)?;
        let tf = if matches!(schema.name, "Pose2D" | "SimTruth") {
            let js = json!({"type": "object", "properties": {"timestamp": {"type": "object"},
                "parent_frame_id": {"type": "string"}, "child_frame_id": {"type": "string"},
                "translation": {"type": "object"}, "rotation": {"type": "object"}}});
            let js = serde_json::to_vec(&js).expect("serialisable");
            let id = self
                .writer
                .add_schema("foxglove.FrameTransform", "jsonschema", &js)?;
            Some(
                self.writer
                    .add_channel(id, &format!("{topic}/tf"), "json", &meta)?,
            )
        } else {
            None
        };
        let channels = Channels {
            raw,
            json,
            tf,
            schema,
            tracker: SeqTracker::default(),
            count: 0,
            last_health_state: HashMap::new(),
        };
        self.topics.insert(topic.to_string(), channels);
        Ok(())
    }

    /// Writes one message, received at `log_time_ns` (the recorder's wall clock; its publish
    /// time is the header's wall-clock stamp, or its monotonic one for a message published
    /// without a wall clock). Returns how
    /// many messages of its publisher went missing just before it (sequence gap).
    pub fn record(&mut self, topic: &str, bytes: &[u8], log_time_ns: u64) -> mcap::McapResult<u64> {
        let Some(ch) = self.topics.get_mut(topic) else {
            return Ok(0);
        };
        if bytes.len() != ch.schema.size {
            return Ok(0);
        }
        let header: Header =
            ipc_types::Layout::from_bytes(&bytes[..core::mem::size_of::<Header>()])
                .unwrap_or_default();
        let gap = ch.tracker.observe(&header);
        ch.count += 1;
        let mh = mcap::records::MessageHeader {
            channel_id: ch.raw,
            sequence: header.seq as u32,
            log_time: log_time_ns,
            publish_time: header_time_ns(&header),
        };
        self.writer.write_to_known_channel(&mh, bytes)?;
        let Ok(decoded) = ch.schema.decode(bytes) else {
            return Ok(gap);
        };
        let Some(j) = twin(
            ch.schema,
            bytes,
            &decoded,
            &mut ch.last_health_state,
            header.publisher_id,
        ) else {
            return Ok(gap);
        };
        if let Some(tf) = ch.tf {
            let (parent, child) = if ch.schema.name == "Pose2D" {
                ("map", "base")
            } else {
                ("world", "base_truth")
            };
            let t = json!({"timestamp": j["timestamp"], "parent_frame_id": parent, "child_frame_id": child,
                "translation": j["pose"]["position"], "rotation": j["pose"]["orientation"]});
            let th = mcap::records::MessageHeader {
                channel_id: tf,
                ..mh
            };
            self.writer
                .write_to_known_channel(&th, &serde_json::to_vec(&t).expect("serialisable"))?;
        }
        let jh = mcap::records::MessageHeader {
            channel_id: ch.json,
            ..mh
        };
        self.writer
            .write_to_known_channel(&jh, &serde_json::to_vec(&j).expect("serialisable"))?;
        Ok(gap)
    }

    /// Ends the current chunk: everything so far survives a crash.
    pub fn flush(&mut self) -> mcap::McapResult<()> {
        self.writer.flush()
    }

    pub fn summary(&self) -> BTreeMap<String, TopicSummary> {
        self.topics
            .iter()
            .map(|(t, c)| {
                (
                    t.clone(),
                    TopicSummary {
                        type_name: c.schema.type_name.into(),
                        messages: c.count,
                        lost: c.tracker.lost,
                        publishers: c.tracker.publishers(),
                    },
                )
            })
            .collect()
    }

    /// Writes the drop counts into the file's metadata and closes it (summary, indexes).
    pub fn finish(mut self) -> mcap::McapResult<BTreeMap<String, TopicSummary>> {
        let summary = self.summary();
        let mut drops = BTreeMap::new();
        let mut counts = BTreeMap::new();
        for (t, s) in &summary {
            drops.insert(t.clone(), s.lost.to_string());
            counts.insert(t.clone(), s.messages.to_string());
        }
        self.writer.write_metadata(&mcap::records::Metadata {
            name: "seeing_eye.drops".into(),
            metadata: drops,
        })?;
        self.writer.write_metadata(&mcap::records::Metadata {
            name: "seeing_eye.counts".into(),
            metadata: counts,
        })?;
        self.writer.finish()?;
        Ok(summary)
    }
}

/// What a file holds, also when its writer was killed (read until the data stops).
#[derive(Debug, Clone, Default)]
pub struct FileInfo {
    pub topics: BTreeMap<String, (String, u64, u64, u64)>, // type, messages, first ns, last ns
    pub drops: BTreeMap<String, String>,
    pub complete: bool,
    pub error: Option<String>,
}

/// The longest record `read_info` accepts, inside chunks too: far beyond any message the
/// stack records (a 720-beam scan is 3 KB), and small enough to allocate.
pub const MAX_RECORD_BYTES: usize = 64 << 20;

pub fn read_info(bytes: &[u8]) -> FileInfo {
    let mut info = FileInfo::default();
    // The mcap crate's MessageStream sets no record length limit inside chunks: a corrupted
    // length there (found by stack-tests/tests/fuzz_inputs.rs) asked for 2^58 bytes and aborted the
    // process. The sans-io reader with a limit unpacks chunks the same way and says
    // RecordTooLarge instead.
    let mut reader = mcap::sans_io::LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_record_length_limit(MAX_RECORD_BYTES.max(bytes.len())),
    );
    let mut rest = bytes;
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (String, String, u16)> = BTreeMap::new();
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
            Err(e) => Err(e),
        };
        match record {
            Ok(mcap::records::Record::Schema { header, .. }) => {
                schemas.insert(header.id, header.name);
            }
            Ok(mcap::records::Record::Channel(c)) => {
                channels.insert(c.id, (c.topic, c.message_encoding, c.schema_id));
            }
            Ok(mcap::records::Record::Message { header, .. }) => {
                let Some((topic, encoding, schema_id)) = channels.get(&header.channel_id) else {
                    info.error = Some(format!(
                        "a message on channel {} before the channel's record",
                        header.channel_id
                    ));
                    break;
                };
                if encoding != RAW_ENCODING {
                    continue;
                }
                let type_name = schemas.get(schema_id).cloned().unwrap_or_default();
                let e = info
                    .topics
                    .entry(topic.clone())
                    .or_insert((type_name, 0, u64::MAX, 0));
                e.1 += 1;
                e.2 = e.2.min(header.log_time);
                e.3 = e.3.max(header.log_time);
            }
            Ok(mcap::records::Record::DataEnd(_)) => break,
            Ok(_) => {}
            Err(e) => {
                info.error = Some(e.to_string());
                break;
            }
        }
    }
    if let Ok(Some(summary)) = mcap::Summary::read(bytes) {
        info.complete = true;
        for idx in &summary.metadata_indexes {
            if idx.name == "seeing_eye.drops" {
                if let Ok(md) = mcap::read::metadata(bytes, idx) {
                    info.drops = md.metadata;
                }
            }
        }
    }
    info
}
