//! The live view in a running stack, seen by a client that is not Foxglove's SDK: a plain
//! WebSocket (tungstenite) speaking the Foxglove WebSocket protocol (JSON control messages,
//! binary message frames) and a protobuf reader written here, so that what is checked is the
//! wire, not the crate that wrote it.

use std::collections::HashMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use stack_tests::*;
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// A free port on loopback for this test's server.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

type Socket = WebSocket<MaybeTlsStream<TcpStream>>;

/// A stack of `sim` and `viz` on `port`, the view with `viz_args` besides its config.
fn sim_and_viz(dir: &TempDir, name: &str, port: u16, viz_args: &[&str]) -> std::path::PathBuf {
    let extra: String = viz_args.iter().map(|a| format!(", \"{a}\"")).collect();
    dir.write(
        "stack.toml",
        &format!(
            r#"[stack]
name = "{name}"
[[service]]
name = "sim"
binary = "sim"
args = ["--config", "config/sim/sim.toml"]
[[service]]
name = "viz"
binary = "viz"
args = ["--config", "config/viz.toml", "--port", "{port}"{extra}]
"#
        ),
    )
}

fn connect(port: u16, deadline: Duration) -> Option<Socket> {
    let end = Instant::now() + deadline;
    while Instant::now() < end {
        let mut request = format!("ws://127.0.0.1:{port}")
            .into_client_request()
            .unwrap();
        request
            .headers_mut()
            .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        if let Ok((mut socket, _)) = tungstenite::connect(request) {
            if let MaybeTlsStream::Plain(s) = socket.get_mut() {
                s.set_read_timeout(Some(Duration::from_millis(500)))
                    .unwrap();
            }
            return Some(socket);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    None
}

/// One protobuf field: its number and its value (varint, 64-bit, bytes or 32-bit).
#[derive(Debug)]
enum Field<'a> {
    Varint(u64),
    Fixed64(u64),
    Bytes(&'a [u8]),
    Fixed32(u32),
}

fn varint(buf: &[u8], at: &mut usize) -> Option<u64> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let b = *buf.get(*at)?;
        *at += 1;
        v |= u64::from(b & 0x7f) << shift;
        if b & 0x80 == 0 {
            return Some(v);
        }
    }
    None
}

fn fields(buf: &[u8]) -> Vec<(u32, Field<'_>)> {
    let mut out = Vec::new();
    let mut at = 0;
    while at < buf.len() {
        let key = varint(buf, &mut at).expect("field key");
        let (number, wire) = ((key >> 3) as u32, key & 7);
        let value = match wire {
            0 => Field::Varint(varint(buf, &mut at).expect("varint")),
            1 => {
                let v = u64::from_le_bytes(buf[at..at + 8].try_into().unwrap());
                at += 8;
                Field::Fixed64(v)
            }
            2 => {
                let n = varint(buf, &mut at).expect("length") as usize;
                let v = &buf[at..at + n];
                at += n;
                Field::Bytes(v)
            }
            5 => {
                let v = u32::from_le_bytes(buf[at..at + 4].try_into().unwrap());
                at += 4;
                Field::Fixed32(v)
            }
            w => panic!("wire type {w} in a foxglove schema"),
        };
        out.push((number, value));
    }
    out
}

fn double(f: &[(u32, Field)], number: u32) -> Option<f64> {
    f.iter().find_map(|(n, v)| match v {
        Field::Fixed64(x) if *n == number => Some(f64::from_bits(*x)),
        _ => None,
    })
}

fn string(f: &[(u32, Field)], number: u32) -> Option<String> {
    f.iter().find_map(|(n, v)| match v {
        Field::Bytes(b) if *n == number => Some(String::from_utf8_lossy(b).into_owned()),
        _ => None,
    })
}

fn packed_doubles(f: &[(u32, Field)], number: u32) -> Vec<f64> {
    f.iter()
        .filter(|(n, _)| *n == number)
        .flat_map(|(_, v)| match v {
            Field::Bytes(b) => b
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect::<Vec<_>>(),
            Field::Fixed64(x) => vec![f64::from_bits(*x)],
            _ => Vec::new(),
        })
        .collect()
}

/// A timestamp message (seconds, nanoseconds) in field `number`, as Unix seconds.
fn stamp_s(f: &[(u32, Field)], number: u32) -> Option<f64> {
    f.iter().find_map(|(n, v)| match v {
        Field::Bytes(b) if *n == number => {
            let t = fields(b);
            let get = |k| {
                t.iter().find_map(|(n, v)| match v {
                    Field::Varint(x) if *n == k => Some(*x as f64),
                    _ => None,
                })
            };
            Some(get(1).unwrap_or(0.0) + get(2).unwrap_or(0.0) * 1e-9)
        }
        _ => None,
    })
}

#[derive(Debug, Clone)]
struct Advertised {
    id: u64,
    encoding: String,
    schema_name: String,
    schema_encoding: String,
    schema: String,
}

#[test]
fn a_client_sees_the_map_the_frames_and_the_scan_of_a_running_stack() {
    let dir = TempDir::new("viz");
    let prefix = unique_prefix("viz");
    let port = free_port();
    let cfg = sim_and_viz(&dir, "viz-test", port, &[]);
    let mut stack = Stack::start(&cfg, &prefix, &dir.0);
    let mut socket = connect(port, Duration::from_secs(30))
        .unwrap_or_else(|| panic!("no server on port {port}:\n{}", stack.log_text()));

    // serverInfo, then the channels as they are advertised.
    let mut channels: HashMap<String, Advertised> = HashMap::new();
    let mut server_name = None;
    let end = Instant::now() + Duration::from_secs(10);
    let mut capabilities = Vec::new();
    while Instant::now() < end && (channels.len() < 15 || server_name.is_none()) {
        let Ok(Message::Text(text)) = socket.read() else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(&text).expect("a JSON control message");
        match v["op"].as_str() {
            Some("serverInfo") => {
                server_name = v["name"].as_str().map(str::to_string);
                capabilities = v["capabilities"].as_array().cloned().unwrap_or_default();
            }
            Some("advertise") => {
                for c in v["channels"].as_array().expect("channels") {
                    channels.insert(
                        c["topic"].as_str().unwrap().into(),
                        Advertised {
                            id: c["id"].as_u64().unwrap(),
                            encoding: c["encoding"].as_str().unwrap_or("").into(),
                            schema_name: c["schemaName"].as_str().unwrap_or("").into(),
                            schema_encoding: c["schemaEncoding"].as_str().unwrap_or("").into(),
                            schema: c["schema"].as_str().unwrap_or("").into(),
                        },
                    );
                }
            }
            _ => {}
        }
    }
    assert_eq!(server_name.as_deref(), Some("seeing-eye"));
    for (topic, schema) in [
        ("/map", "foxglove.Grid"),
        ("/tf", "foxglove.FrameTransforms"),
        ("/scan", "foxglove.LaserScan"),
        ("/pose", "foxglove.PoseInFrame"),
        ("/robot", "foxglove.SceneUpdate"),
        ("/route_marks", "foxglove.SceneUpdate"),
        ("/route", "foxglove.SceneUpdate"),
        ("/trajectory", "foxglove.SceneUpdate"),
        ("/particles", "foxglove.PosesInFrame"),
        ("/log", "foxglove.Log"),
    ] {
        let c = channels
            .get(topic)
            .unwrap_or_else(|| panic!("{topic} not advertised: {:?}", channels.keys()));
        assert_eq!(c.schema_name, schema, "{topic}");
        assert_eq!(c.encoding, "protobuf", "{topic}");
        assert_eq!(c.schema_encoding, "protobuf", "{topic}");
        assert!(!c.schema.is_empty(), "{topic} carries its schema");
    }
    let force = &channels["/force"];
    assert_eq!(
        (force.encoding.as_str(), force.schema_encoding.as_str()),
        ("json", "jsonschema")
    );
    assert!(force.schema.contains("tug_min_peak"), "{}", force.schema);

    // Subscribe to the map, the frames and the scan.
    let subs = [(1u32, "/map"), (2, "/tf"), (3, "/scan")];
    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": subs.iter().map(|(id, t)| serde_json::json!({"id": id, "channelId": channels[*t].id})).collect::<Vec<_>>(),
    });
    socket
        .send(Message::Text(subscribe.to_string().into()))
        .unwrap();

    // The scan's beam count, from the bus itself.
    let ipc =
        ipc_runtime::Ipc::with_config("viz-test", &ipc_runtime::ipc_config(Some(&prefix)).unwrap())
            .unwrap();
    let mut bus_scans = ipc.subscriber(&ipc_types::topics::LIDAR_SCAN).unwrap();

    let wall_now_s = || {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_secs_f64()
    };
    let mut map_width = None;
    let mut frames: Vec<(String, String)> = Vec::new();
    let mut scans: Vec<(usize, f64, String, f64)> = Vec::new();
    let mut bus_count = None;
    let end = Instant::now() + Duration::from_secs(30);
    while Instant::now() < end && (map_width.is_none() || frames.is_empty() || scans.len() < 12) {
        if let Ok(Some(s)) = bus_scans.try_recv() {
            bus_count = Some(s.count as usize);
        }
        let Ok(Message::Binary(frame)) = socket.read() else {
            continue;
        };
        // Message data: opcode 1, subscription id (u32), log time (u64 ns), payload.
        if frame.first() != Some(&1) {
            continue;
        }
        let sub = u32::from_le_bytes(frame[1..5].try_into().unwrap());
        let log_time_s = u64::from_le_bytes(frame[5..13].try_into().unwrap()) as f64 * 1e-9;
        assert!(
            (log_time_s - wall_now_s()).abs() < 60.0,
            "log time {log_time_s} is not wall-clock time"
        );
        let f = fields(&frame[13..]);
        match sub {
            // column_count: fixed32, field 4.
            1 => {
                map_width = f.iter().find_map(|(n, v)| match v {
                    Field::Fixed32(w) if *n == 4 => Some(u64::from(*w)),
                    _ => None,
                })
            }
            2 => {
                for (_, t) in f.iter().filter(|(n, _)| *n == 1) {
                    let Field::Bytes(b) = t else { continue };
                    let t = fields(b);
                    frames.push((
                        string(&t, 2).unwrap_or_default(),
                        string(&t, 3).unwrap_or_default(),
                    ));
                }
            }
            3 => scans.push((
                packed_doubles(&f, 6).len(),
                double(&f, 5).unwrap_or(0.0) - double(&f, 4).unwrap_or(0.0),
                string(&f, 2).unwrap_or_default(),
                stamp_s(&f, 1).unwrap_or(0.0),
            )),
            _ => {}
        }
    }
    let log = stack.log_text();
    let map =
        occupancy_map::OccupancyMap::load(&workspace_root().join("maps/hallway.yaml")).unwrap();
    assert_eq!(map_width, Some(map.width as u64), "the map's grid\n{log}");
    for (parent, child) in [
        ("map", "odom"),
        ("odom", "base"),
        ("base", "FR_calf"),
        ("base", "RL_thigh"),
    ] {
        assert!(
            frames.iter().any(|(p, c)| p == parent && c == child),
            "no {parent} -> {child} in {frames:?}"
        );
    }
    assert!(scans.len() >= 12, "{} scans in 30 s\n{log}", scans.len());
    // At the lidar's rate (config/sim/sim.toml's [lidar] rate_hz), by the scans' own stamps.
    let sim: toml::Value = toml::from_str(
        &std::fs::read_to_string(workspace_root().join("config/sim/sim.toml")).unwrap(),
    )
    .unwrap();
    let lidar_hz = sim["lidar"]["rate_hz"].as_float().unwrap();
    let stamps: Vec<f64> = scans.iter().map(|s| s.3).collect();
    let span_s = stamps.last().unwrap() - stamps[1];
    let client_hz = (stamps.len() - 2) as f64 / span_s;
    assert!(
        (client_hz / lidar_hz - 1.0).abs() < 0.15,
        "scans reach the client at {client_hz:.2} Hz, the lidar runs at {lidar_hz} Hz"
    );
    let (beams, span, frame, stamp) = scans.last().unwrap().clone();
    assert_eq!(frame, "base");
    if let Some(n) = bus_count {
        assert_eq!(beams, n, "the scan's beams against robot/lidar_scan's");
    }
    assert!(beams > 100, "{beams} beams");
    assert!(span > 6.0 && span < 6.3, "the scan spans {span} rad");
    assert!(
        (stamp - wall_now_s()).abs() < 60.0,
        "the scan's stamp {stamp} is not wall-clock time"
    );

    // Without --operator-leash the server takes nothing from clients: no clientPublish in
    // its capabilities, the tug channel refused, and the person gives no tug.
    assert!(
        !capabilities.iter().any(|c| c == "clientPublish"),
        "{capabilities:?}"
    );
    advertise_tug(&mut socket);
    let refusal = read_control(&mut socket, Duration::from_secs(10), |v| {
        v["op"] == "status" && v["level"] == 2
    })
    .unwrap_or_else(|| {
        panic!(
            "no error status for the refused channel\n{}",
            stack.log_text()
        )
    });
    assert!(
        refusal["message"]
            .as_str()
            .unwrap_or("")
            .contains("clientPublish"),
        "{refusal}"
    );
    send_on_client_channel(&mut socket, 7, br#"{"side": "left"}"#);
    let mut truth = ipc.subscriber(&ipc_types::topics::SIM_TRUTH).unwrap();
    let mut operator = ipc.subscriber(&ipc_types::topics::OPERATOR).unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let mut last_truth = None;
    while let Ok(Some(t)) = truth.try_recv() {
        last_truth = Some(t);
    }
    assert_eq!(last_truth.expect("sim/truth").tugs_given, 0);
    assert!(
        operator.try_recv().unwrap().is_none(),
        "operator/command published"
    );
    drop(socket);
    stack.interrupt();
}

/// Advertises the operator's tug channel as client channel 7 (JSON).
fn advertise_tug(socket: &mut Socket) {
    let advertise = serde_json::json!({"op": "advertise", "channels": [{
        "id": 7, "topic": "/operator/tug", "encoding": "json",
        "schemaName": "seeing_eye.OperatorTug"}]});
    socket
        .send(Message::Text(advertise.to_string().into()))
        .unwrap();
}

/// A client message: opcode 1, the client channel id, the payload.
fn send_on_client_channel(socket: &mut Socket, channel: u32, payload: &[u8]) {
    let mut frame = vec![1u8];
    frame.extend_from_slice(&channel.to_le_bytes());
    frame.extend_from_slice(payload);
    socket.send(Message::Binary(frame.into())).unwrap();
}

/// The first JSON control message that `wanted` accepts, within `deadline`.
fn read_control(
    socket: &mut Socket,
    deadline: Duration,
    wanted: impl Fn(&serde_json::Value) -> bool,
) -> Option<serde_json::Value> {
    let end = Instant::now() + deadline;
    while Instant::now() < end {
        if let Ok(Message::Text(text)) = socket.read() {
            let v: serde_json::Value = serde_json::from_str(&text).ok()?;
            if wanted(&v) {
                return Some(v);
            }
        }
    }
    None
}

/// With the operator's leash on (config/sim.toml's `--operator-leash`), a client's tug makes
/// the simulated person tug, and a client's Twist goes out as a manual velocity.
#[test]
fn the_operator_tugs_the_simulated_leash_from_a_client() {
    let dir = TempDir::new("viz-operator");
    let prefix = unique_prefix("vizop");
    let port = free_port();
    let cfg = sim_and_viz(&dir, "viz-operator-test", port, &["--operator-leash"]);
    let mut stack = Stack::start(&cfg, &prefix, &dir.0);
    let mut socket = connect(port, Duration::from_secs(30))
        .unwrap_or_else(|| panic!("no server on port {port}:\n{}", stack.log_text()));
    let info = read_control(&mut socket, Duration::from_secs(10), |v| {
        v["op"] == "serverInfo"
    })
    .expect("serverInfo");
    assert!(
        info["capabilities"]
            .as_array()
            .is_some_and(|c| c.iter().any(|c| c == "clientPublish")),
        "{info}"
    );
    let ipc = ipc_runtime::Ipc::with_config(
        "viz-operator-test",
        &ipc_runtime::ipc_config(Some(&prefix)).unwrap(),
    )
    .unwrap();
    let mut truth = ipc.subscriber(&ipc_types::topics::SIM_TRUTH).unwrap();
    let mut operator = ipc.subscriber(&ipc_types::topics::OPERATOR).unwrap();

    advertise_tug(&mut socket);
    let twist = serde_json::json!({"op": "advertise", "channels": [{
        "id": 8, "topic": "/operator/cmd_vel", "encoding": "json",
        "schemaName": "geometry_msgs/Twist"}]});
    socket
        .send(Message::Text(twist.to_string().into()))
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    send_on_client_channel(&mut socket, 7, br#"{"side": "right"}"#);
    send_on_client_channel(
        &mut socket,
        8,
        br#"{"linear": {"x": 0.3, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": -0.2}}"#,
    );
    // Not a side: refused and counted, nothing sent.
    send_on_client_channel(&mut socket, 7, br#"{"side": "back"}"#);

    let mut commands = Vec::new();
    let mut tugs_given = 0;
    let mut lateral_n: f64 = 0.0;
    let end = Instant::now() + Duration::from_secs(15);
    while Instant::now() < end && (commands.len() < 2 || tugs_given == 0) {
        while let Ok(Some(c)) = operator.try_recv() {
            commands.push(c);
        }
        while let Ok(Some(t)) = truth.try_recv() {
            tugs_given = tugs_given.max(t.tugs_given);
            // The robot faces east at the start: a RIGHT tug pulls south (-y).
            lateral_n = lateral_n.min(t.external_force_world_n[1]);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let log = stack.log_text();
    let kinds: Vec<u8> = commands.iter().map(|c| c.kind).collect();
    assert_eq!(
        kinds,
        [
            ipc_types::operator::TUG_RIGHT,
            ipc_types::operator::VELOCITY
        ],
        "operator/command\n{log}"
    );
    let v = commands[1];
    assert_eq!((v.vx_m_s, v.vy_m_s, v.wz_rad_s), (0.3, 0.0, -0.2));
    assert_eq!(commands[0].tug_force_n, 45.0, "the config's tug force");
    assert_eq!(tugs_given, 1, "the person's tugs\n{log}");
    assert!(
        lateral_n < -30.0,
        "the leash pulled {lateral_n:.1} N sideways\n{log}"
    );
    assert!(log.contains("the operator tugs"), "{log}");
    drop(socket);
    stack.interrupt();
}

/// The operator's leash steers the robot from any client that connects: the robot's stack
/// must never turn it on, by flag or by config.
#[test]
fn the_robots_stack_never_lets_a_client_on_the_leash() {
    let root = workspace_root();
    let stack: toml::Value =
        toml::from_str(&std::fs::read_to_string(root.join("config/hardware.toml")).unwrap())
            .unwrap();
    let viz = stack["service"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["binary"].as_str() == Some("viz"))
        .expect("config/hardware.toml runs the live view");
    let args: Vec<&str> = viz["args"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|a| a.as_str())
        .collect();
    assert!(!args.contains(&"--operator-leash"), "{args:?}");
    let config = args
        .iter()
        .position(|a| *a == "--config")
        .map(|i| args[i + 1])
        .expect("viz --config");
    let viz_config: viz::config::VizConfig = ipc_runtime::config::load(&root.join(config)).unwrap();
    assert!(
        !viz_config.operator_leash,
        "{config} turns the operator's leash on"
    );
}

/// A recording of 3 s of scans, 10 Hz, stamped from `start_ns` (wall clock).
fn write_scan_recording(path: &std::path::Path, start_ns: u64) {
    use ipc_types::Layout;
    let file = std::fs::File::create(path).unwrap();
    let mut rec = record::Recorder::new(std::io::BufWriter::new(file)).unwrap();
    let topic = ipc_types::topics::LIDAR_SCAN;
    rec.add_topic(topic.name, <ipc_types::LidarScan as Layout>::SCHEMA)
        .unwrap();
    for k in 0..30u64 {
        let t = start_ns + k * 100_000_000;
        let mut s = ipc_types::LidarScan {
            angle_min_rad: -std::f32::consts::PI,
            angle_increment_rad: std::f32::consts::TAU / 360.0,
            range_max_m: 10.0,
            count: 360,
            ..Default::default()
        };
        s.ranges_m[..360].fill(2.0);
        s.header.seq = k;
        s.header.stamp_ns = 1_000 + k * 100_000_000;
        s.header.wall_time_ns = t as i64;
        rec.record(topic.name, s.as_bytes(), t).unwrap();
    }
    rec.finish().unwrap();
}

/// A playback control request: opcode 3, command, speed, seek, request id.
fn playback_request(socket: &mut Socket, play: bool, seek_ns: Option<u64>, id: &str) {
    let mut frame = vec![3u8, if play { 0 } else { 1 }];
    frame.extend_from_slice(&1.0f32.to_le_bytes());
    frame.push(u8::from(seek_ns.is_some()));
    frame.extend_from_slice(&seek_ns.unwrap_or(0).to_le_bytes());
    frame.extend_from_slice(&(id.len() as u32).to_le_bytes());
    frame.extend_from_slice(id.as_bytes());
    socket.send(Message::Binary(frame.into())).unwrap();
}

/// The next playback state (opcode 5): status, current time, did-seek, request id.
fn read_playback_state(socket: &mut Socket) -> Option<(u8, u64, bool, String)> {
    let end = Instant::now() + Duration::from_secs(10);
    while Instant::now() < end {
        let Ok(Message::Binary(f)) = socket.read() else {
            continue;
        };
        if f.first() == Some(&5) {
            let time = u64::from_le_bytes(f[2..10].try_into().unwrap());
            let n = u32::from_le_bytes(f[15..19].try_into().unwrap()) as usize;
            let id = String::from_utf8_lossy(&f[19..19 + n]).into_owned();
            return Some((f[1], time, f[14] != 0, id));
        }
    }
    None
}

#[test]
fn a_recording_replays_to_foxglove_with_play_pause_and_seek() {
    let dir = TempDir::new("viz-replay");
    let file = dir.0.join("walk.mcap");
    let start_ns = 1_700_000_000 * 1_000_000_000u64;
    write_scan_recording(&file, start_ns);
    let port = free_port();
    let mut replay = std::process::Command::new(bin("replay"))
        .arg(&file)
        .args(["--foxglove", "--port", &port.to_string()])
        .current_dir(workspace_root())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let Some(mut socket) = connect(port, Duration::from_secs(30)) else {
        let _ = replay.kill();
        let out = replay.wait_with_output().unwrap();
        panic!(
            "no replay server:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let info = read_control(&mut socket, Duration::from_secs(10), |v| {
        v["op"] == "serverInfo"
    })
    .expect("serverInfo");
    let caps = info["capabilities"].as_array().cloned().unwrap_or_default();
    assert!(caps.iter().any(|c| c == "playbackControl"), "{info}");
    assert_eq!(info["dataStartTime"]["sec"], 1_700_000_000, "{info}");
    assert_eq!(info["dataEndTime"]["sec"], 1_700_000_002, "{info}");
    assert_eq!(info["dataEndTime"]["nsec"], 900_000_000, "{info}");
    let scan_channel = read_control(&mut socket, Duration::from_secs(10), |v| {
        v["op"] == "advertise"
            && v["channels"]
                .as_array()
                .is_some_and(|c| c.iter().any(|c| c["topic"] == "/scan"))
    })
    .and_then(|v| {
        v["channels"]
            .as_array()?
            .iter()
            .find(|c| c["topic"] == "/scan")?["id"]
            .as_u64()
    })
    .expect("/scan advertised");

    // Paused at once, then a seek to 2 s in and play: the scans that follow are from there.
    playback_request(&mut socket, false, None, "pause");
    let (status, _, _, id) = read_playback_state(&mut socket).expect("a state for the pause");
    assert_eq!((status, id.as_str()), (1, "pause"));
    let subscribe = serde_json::json!({"op": "subscribe",
        "subscriptions": [{"id": 1, "channelId": scan_channel}]});
    socket
        .send(Message::Text(subscribe.to_string().into()))
        .unwrap();
    let seek_ns = start_ns + 2_000_000_000;
    playback_request(&mut socket, true, Some(seek_ns), "seek");
    let (status, time, did_seek, id) = read_playback_state(&mut socket).expect("seek state");
    assert_eq!(
        (status, time, did_seek, id.as_str()),
        (0, seek_ns, true, "seek")
    );
    let mut stamps = Vec::new();
    let end = Instant::now() + Duration::from_secs(10);
    let mut ended = None;
    while Instant::now() < end && ended.is_none() {
        let Ok(Message::Binary(frame)) = socket.read() else {
            continue;
        };
        match frame.first() {
            Some(1) => {
                let f = fields(&frame[13..]);
                stamps.push(stamp_s(&f, 1).unwrap_or(0.0));
                assert_eq!(packed_doubles(&f, 6).len(), 360);
            }
            Some(5) => ended = Some(frame[1]),
            _ => {}
        }
    }
    let _ = replay.kill();
    let _ = replay.wait();
    assert_eq!(ended, Some(3), "the end of the recording is announced");
    let start_s = start_ns as f64 * 1e-9;
    assert!(!stamps.is_empty(), "no scans after the seek");
    assert!(
        stamps.iter().all(|&t| t >= start_s + 1.99),
        "scans from before the seek: {:?}",
        stamps.iter().map(|t| t - start_s).collect::<Vec<_>>()
    );
    assert!(stamps.len() >= 8, "{} of the last 10 scans", stamps.len());
}
