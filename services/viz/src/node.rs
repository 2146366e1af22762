//! The live view's node: the stack's messages in, Foxglove channels out. `main.rs` only
//! wires the topics to it and starts the server on its context.

use std::sync::Arc;

use foxglove::messages::{log, FrameTransforms, Grid, LaserScan, Log, PoseInFrame, SceneUpdate};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Channel, Context, RawChannel, Schema};
use ipc_types::{
    tug, BaseVelocity, ForceEstimate, Health, HealthState, LidarScan, LowState, NavGoal, Pose2D,
    SimTruth, TugEvent, VelocityCommand,
};
use occupancy_map::decisions::DecisionMap;
use occupancy_map::OccupancyMap;
use robot_model::RobotModel;

use crate::config::VizConfig;
use crate::scene::{self, Odometry, WallClock};

/// The Foxglove topics the view serves, one place for the server, the layout and the tests.
pub mod channels {
    pub const MAP: &str = "/map";
    pub const TF: &str = "/tf";
    pub const ROBOT: &str = "/robot";
    pub const SCAN: &str = "/scan";
    pub const POSE: &str = "/pose";
    pub const POSE_COVARIANCE: &str = "/pose_covariance";
    pub const ROUTE_MARKS: &str = "/route_marks";
    pub const PERSON: &str = "/person";
    pub const FORCE: &str = "/force";
    pub const CMD_VEL: &str = "/cmd_vel";
    pub const LOG: &str = "/log";
    pub const HEALTH: &str = "/health";
}

const FORCE_SCHEMA: &str = r#"{"type":"object","title":"seeing_eye.Force","properties":{
"fx":{"type":"number","description":"estimate, x (model units)"},
"fy":{"type":"number","description":"estimate, y: the tug detector's signal (model units)"},
"fz":{"type":"number"},
"valid":{"type":"boolean"},
"tug_min_peak":{"type":"number","description":"the detector's least peak, LEFT above it"},
"tug_min_peak_neg":{"type":"number","description":"its negative, RIGHT below it"}}}"#;

const CMD_VEL_SCHEMA: &str = r#"{"type":"object","title":"seeing_eye.VelocityCommand","properties":{
"vx_m_s":{"type":"number"},"vy_m_s":{"type":"number"},"wz_rad_s":{"type":"number"}}}"#;

const HEALTH_SCHEMA: &str = r#"{"type":"object","title":"seeing_eye.Health","properties":{
"node":{"type":"string"},"pid":{"type":"integer"},"state":{"type":"string"},
"loop_rate_hz":{"type":"number"},"target_rate_hz":{"type":"number"},
"overruns":{"type":"integer"},"errors":{"type":"integer"},"rejected_inputs":{"type":"integer"},
"last_error":{"type":"string"}}}"#;

fn json_channel(ctx: &Arc<Context>, topic: &str, schema: &'static str) -> Arc<RawChannel> {
    let name = serde_json::from_str::<serde_json::Value>(schema)
        .ok()
        .and_then(|v| v["title"].as_str().map(str::to_string))
        .unwrap_or_else(|| topic.into());
    ctx.channel_builder(topic)
        .message_encoding("json")
        .schema(Schema::new(name, "jsonschema", schema.as_bytes()))
        .build_raw()
        .expect("a JSON channel on a fresh context")
}

/// The map goes to every client that subscribes to it, once: it does not change.
struct MapOnSubscribe {
    channel: Channel<Grid>,
    grid: Grid,
}

impl ServerListener for MapOnSubscribe {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if channel.topic() == channels::MAP {
            self.channel.log_to_sink(&self.grid, client.sink_id());
        }
    }
}

/// A listener that hands the map to new subscribers (for the server builder).
pub struct Listener {
    map: Arc<MapOnSubscribe>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        self.map.on_subscribe(client, channel);
    }
}

pub struct VizNode {
    pub ctx: Arc<Context>,
    clock: WallClock,
    model: RobotModel,
    decisions: Option<DecisionMap>,
    laser_pose: [f64; 3],
    tug_min_peak: f64,
    frames_period_ns: u64,
    trunk_height_m: f64,
    odom: Odometry,
    map_odom: [f64; 3],
    q: [f64; 12],
    last_frames_ns: Option<u64>,
    last_person_ns: Option<u64>,
    goal: Option<NavGoal>,
    health_states: std::collections::BTreeMap<String, u8>,
    map: Arc<MapOnSubscribe>,
    tf: Channel<FrameTransforms>,
    robot: Channel<SceneUpdate>,
    scan: Channel<LaserScan>,
    pose: Channel<PoseInFrame>,
    pose_covariance: Channel<SceneUpdate>,
    route_marks: Channel<SceneUpdate>,
    person: Channel<SceneUpdate>,
    log: Channel<Log>,
    force: Arc<RawChannel>,
    cmd_vel: Arc<RawChannel>,
    health: Arc<RawChannel>,
    /// Messages the node refused (non-finite values), for the process's health.
    pub rejected: u64,
}

impl VizNode {
    pub fn new(
        config: &VizConfig,
        map: &OccupancyMap,
        decisions: Option<DecisionMap>,
        model: RobotModel,
        clock: WallClock,
    ) -> Self {
        let ctx = Context::new();
        let trunk_height_m = (0..4)
            .map(|leg| {
                let q = model.default_pose;
                -model
                    .foot_position(leg, [q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]])
                    .z
                    + model.feet[leg].radius_m
            })
            .fold(0.0, f64::max);
        let grid = scene::occupancy_grid(map, clock.unix_ns(ipc_runtime::monotonic_ns()));
        let map_channel = ctx.channel_builder(channels::MAP).build();
        let mut node = Self {
            clock,
            decisions,
            laser_pose: config.laser_pose,
            tug_min_peak: config.tug_min_peak,
            frames_period_ns: (1e9 / config.frames_rate_hz) as u64,
            trunk_height_m,
            odom: Odometry::new(),
            map_odom: [0.0; 3],
            q: model.default_pose,
            model,
            last_frames_ns: None,
            last_person_ns: None,
            goal: None,
            health_states: Default::default(),
            map: Arc::new(MapOnSubscribe {
                channel: map_channel,
                grid,
            }),
            tf: ctx.channel_builder(channels::TF).build(),
            robot: ctx.channel_builder(channels::ROBOT).build(),
            scan: ctx.channel_builder(channels::SCAN).build(),
            pose: ctx.channel_builder(channels::POSE).build(),
            pose_covariance: ctx.channel_builder(channels::POSE_COVARIANCE).build(),
            route_marks: ctx.channel_builder(channels::ROUTE_MARKS).build(),
            person: ctx.channel_builder(channels::PERSON).build(),
            log: ctx.channel_builder(channels::LOG).build(),
            force: json_channel(&ctx, channels::FORCE, FORCE_SCHEMA),
            cmd_vel: json_channel(&ctx, channels::CMD_VEL, CMD_VEL_SCHEMA),
            health: json_channel(&ctx, channels::HEALTH, HEALTH_SCHEMA),
            ctx,
            rejected: 0,
        };
        node.publish_route_marks(ipc_runtime::monotonic_ns());
        node
    }

    /// The server's listener: the map for each new subscriber.
    pub fn listener(&self) -> Arc<Listener> {
        Arc::new(Listener {
            map: self.map.clone(),
        })
    }

    fn unix(&self, stamp_ns: u64) -> u64 {
        self.clock.unix_ns(stamp_ns)
    }

    /// Joint angles and the IMU: the frames and the body, at `frames_rate_hz`.
    pub fn on_low_state(&mut self, s: &LowState) {
        if !s.q_rad.iter().all(|v| v.is_finite()) {
            self.rejected += 1;
            return;
        }
        self.q = s.q_rad.map(f64::from);
        self.odom.on_orientation(s.imu_quat_wxyz);
        let now = s.header.stamp_ns;
        if self
            .last_frames_ns
            .is_some_and(|t| now.saturating_sub(t) < self.frames_period_ns)
        {
            return;
        }
        self.last_frames_ns = Some(now);
        if !(self.tf.has_sinks() || self.robot.has_sinks()) {
            return;
        }
        let t = self.unix(now);
        let frames = scene::frames(
            &self.model,
            self.map_odom,
            &self.odom,
            self.trunk_height_m,
            &self.q,
            t,
        );
        self.tf.log_with_time(&frames, t);
        self.robot
            .log_with_time(&scene::robot_body(&self.model, &self.q, t), t);
    }

    pub fn on_velocity(&mut self, v: &BaseVelocity) {
        let [vx, vy, _] = v.velocity_body_m_s;
        self.odom
            .on_velocity(vx as f64, vy as f64, v.header.stamp_ns);
    }

    /// The localisation's pose: `map` -> `odom` follows it, the pose and its ellipse go out.
    pub fn on_pose(&mut self, p: &Pose2D) {
        let Some(pose) = occupancy_map::Pose::from_msg(p) else {
            self.rejected += 1;
            return;
        };
        let pose = [pose.x_m, pose.y_m, pose.yaw_rad];
        self.map_odom = scene::map_to_odom(pose, &self.odom);
        let t = self.unix(p.header.stamp_ns);
        self.pose.log_with_time(&scene::pose_in_map(pose, t), t);
        if p.covariance.iter().all(|c| c.is_finite()) {
            self.pose_covariance
                .log_with_time(&scene::covariance_ellipse(pose, &p.covariance, t), t);
        }
    }

    pub fn on_scan(&mut self, s: &LidarScan) {
        if !self.scan.has_sinks() {
            return;
        }
        let t = self.unix(s.header.stamp_ns);
        self.scan
            .log_with_time(&scene::laser_scan(s, self.laser_pose, t), t);
    }

    pub fn on_goal(&mut self, g: &NavGoal) {
        if !(g.x_m.is_finite() && g.y_m.is_finite() && g.yaw_rad.is_finite()) {
            self.rejected += 1;
            return;
        }
        let new = self.goal.is_none_or(|old| old.goal_id != g.goal_id);
        self.goal = Some(*g);
        if new {
            let what = if g.kind == 1 { "stop" } else { "goal" };
            let point = self.point_name("towards", g.decision_point_id);
            self.log_line(
                g.header.stamp_ns,
                log::Level::Info,
                "intent",
                format!(
                    "{what} {} at ({:.2}, {:.2}){point}",
                    g.goal_id, g.x_m, g.y_m
                ),
            );
            self.publish_route_marks(g.header.stamp_ns);
        }
    }

    fn publish_route_marks(&mut self, stamp_ns: u64) {
        if let Some(d) = &self.decisions {
            let t = self.unix(stamp_ns);
            self.route_marks
                .log_with_time(&scene::route_marks(d, self.goal.as_ref(), t), t);
        }
    }

    /// The simulation's truth: the person and the leash, at 10 Hz.
    pub fn on_truth(&mut self, truth: &SimTruth) {
        let now = truth.header.stamp_ns;
        if self
            .last_person_ns
            .is_some_and(|t| now.saturating_sub(t) < 100_000_000)
        {
            return;
        }
        self.last_person_ns = Some(now);
        let t = self.unix(now);
        self.person
            .log_with_time(&scene::person_and_leash(truth, t), t);
    }

    pub fn on_force(&mut self, f: &ForceEstimate) {
        let [fx, fy, fz] = f.value;
        let min_peak = self.tug_min_peak;
        log_json(&self.force, self.unix(f.header.stamp_ns), || {
            serde_json::json!({
                "fx": finite_or_null(fx), "fy": finite_or_null(fy), "fz": finite_or_null(fz),
                "valid": f.valid == 1,
                "tug_min_peak": min_peak, "tug_min_peak_neg": -min_peak,
            })
        });
    }

    pub fn on_cmd_vel(&mut self, c: &VelocityCommand) {
        log_json(&self.cmd_vel, self.unix(c.header.stamp_ns), || {
            serde_json::json!({
                "vx_m_s": finite_or_null(c.vx_m_s), "vy_m_s": finite_or_null(c.vy_m_s),
                "wz_rad_s": finite_or_null(c.wz_rad_s),
            })
        });
    }

    /// Each tug as a log line: the side, what the guide did with it, where.
    pub fn on_tug(&mut self, e: &TugEvent) {
        let side = if e.side == tug::LEFT { "LEFT" } else { "RIGHT" };
        let (level, what) = match e.disposition {
            tug::ACTED => (log::Level::Info, "acted on"),
            tug::REFUSED => (log::Level::Warning, "refused"),
            _ => (log::Level::Info, "logged (no decision point near)"),
        };
        let point = self.point_name("at", e.decision_point_id);
        self.log_line(
            e.header.stamp_ns,
            level,
            "intent",
            format!("tug {side} {what}{point}, peak {:.2}", e.peak_value),
        );
    }

    /// Each process's health as a row, and a log line when its state changes.
    pub fn on_health(&mut self, h: &Health) {
        let node = h.node.as_str().to_string();
        let state = HealthState::from_u8(h.state)
            .map(HealthState::name)
            .unwrap_or("unknown");
        log_json(&self.health, self.unix(h.header.stamp_ns), || {
            serde_json::json!({
                "node": node, "pid": h.pid, "state": state,
                "loop_rate_hz": finite_or_null(h.loop_rate_hz),
                "target_rate_hz": finite_or_null(h.target_rate_hz),
                "overruns": h.overruns, "errors": h.errors, "rejected_inputs": h.rejected_inputs,
                "last_error": h.last_error.as_str(),
            })
        });
        let before = self.health_states.insert(node.clone(), h.state);
        if before.is_some_and(|b| b != h.state) {
            let level = match HealthState::from_u8(h.state) {
                Some(HealthState::Running) => log::Level::Info,
                Some(HealthState::Failing) => log::Level::Error,
                _ => log::Level::Warning,
            };
            let why = match h.last_error.as_str() {
                "" => String::new(),
                e => format!(": {e}"),
            };
            self.log_line(
                h.header.stamp_ns,
                level,
                &node,
                format!("{node} is {state}{why}"),
            );
        }
    }

    /// ` PREFIX decision point ID (NAME)` for a point of the map, else nothing.
    fn point_name(&self, prefix: &str, id: u32) -> String {
        match self.decisions.as_ref().and_then(|d| d.point(id)) {
            Some(p) => format!(" {prefix} decision point {} ({})", p.id, p.name),
            None => String::new(),
        }
    }

    fn log_line(&mut self, stamp_ns: u64, level: log::Level, name: &str, message: String) {
        let t = self.unix(stamp_ns);
        self.log.log_with_time(
            &Log {
                timestamp: Some(scene::timestamp(t)),
                level: level as i32,
                message,
                name: name.into(),
                file: String::new(),
                line: 0,
            },
            t,
        );
    }
}

/// A JSON row on `channel` at the message's wall-clock time, built only when a client listens.
fn log_json(channel: &RawChannel, unix_ns: u64, row: impl FnOnce() -> serde_json::Value) {
    if channel.has_sinks() {
        channel.log_with_meta(
            row().to_string().as_bytes(),
            foxglove::PartialMetadata::with_log_time(unix_ns),
        );
    }
}

fn finite_or_null(v: f32) -> serde_json::Value {
    if v.is_finite() {
        serde_json::json!(v)
    } else {
        serde_json::Value::Null
    }
}
