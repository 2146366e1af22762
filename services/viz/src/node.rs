//! The live view's node: the stack's messages in, Foxglove channels out. `main.rs` only
//! wires the topics to it and starts the server on its context.

use std::sync::Arc;

use foxglove::messages::{
    log, FrameTransforms, Grid, LaserScan, Log, PoseInFrame, PosesInFrame, SceneUpdate,
};
use foxglove::websocket::{ChannelView, Client, ClientChannel, ServerListener};
use foxglove::{Channel, Context, RawChannel, Schema};
use ipc_types::{
    operator, tug, BaseVelocity, ForceEstimate, Header, Health, HealthState, LidarScan, LowState,
    NavGoal, OperatorCommand, ParticleCloud, Path2D, Pose2D, SimTruth, TugEvent, VelocityCommand,
};
use occupancy_map::decisions::DecisionMap;
use occupancy_map::OccupancyMap;
use robot_model::RobotModel;

use crate::config::VizConfig;
use crate::operator::{command_from_client, Inbox, TugSettings};
use crate::picture::Picture;
use crate::scene::{self, Odometry, PathStyle, WallClock};

/// The Foxglove topics the view serves, one place for the server, the layout and the tests.
pub mod channels {
    pub const MAP: &str = "/map";
    pub const TF: &str = "/tf";
    pub const ROBOT: &str = "/robot";
    pub const SCAN: &str = "/scan";
    pub const POSE: &str = "/pose";
    pub const POSE_COVARIANCE: &str = "/pose_covariance";
    pub const PARTICLES: &str = "/particles";
    pub const ROUTE: &str = "/route";
    pub const TRAJECTORY: &str = "/trajectory";
    pub const ROUTE_MARKS: &str = "/route_marks";
    pub const PERSON: &str = "/person";
    pub const FORCE: &str = "/force";
    pub const CMD_VEL: &str = "/cmd_vel";
    pub const LOG: &str = "/log";
    pub const HEALTH: &str = "/health";

    /// Every channel the server advertises.
    pub const ALL: [&str; 15] = [
        MAP,
        TF,
        ROBOT,
        SCAN,
        POSE,
        POSE_COVARIANCE,
        PARTICLES,
        ROUTE,
        TRAJECTORY,
        ROUTE_MARKS,
        PERSON,
        FORCE,
        CMD_VEL,
        LOG,
        HEALTH,
    ];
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

/// The server's listener: the map for each new subscriber, and (with the operator's leash
/// on) the client's commands into the inbox the process drains.
pub struct Listener {
    map: Arc<MapOnSubscribe>,
    operator: Option<(Arc<Inbox>, TugSettings)>,
    playback: Option<crate::playback::SharedPlayer>,
}

impl Listener {
    /// Whether clients may publish (the server's ClientPublish capability).
    pub fn accepts_clients(&self) -> bool {
        self.operator.is_some()
    }

    /// The same listener answering Foxglove's playback controls (a replay).
    pub fn with_playback(self: Arc<Self>, player: crate::playback::SharedPlayer) -> Arc<Self> {
        Arc::new(Listener {
            map: self.map.clone(),
            operator: self.operator.clone(),
            playback: Some(player),
        })
    }
}

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        self.map.on_subscribe(client, channel);
    }

    fn on_playback_control_request(
        &self,
        request: foxglove::websocket::PlaybackControlRequest,
    ) -> Option<foxglove::websocket::PlaybackState> {
        let player = self.playback.as_ref()?;
        let mut player = player.lock().unwrap_or_else(|e| e.into_inner());
        Some(player.apply(&request, std::time::Instant::now()))
    }

    fn on_message_data(&self, _client: Client, channel: &ClientChannel, payload: &[u8]) {
        if let Some((inbox, tug)) = &self.operator {
            inbox.push(command_from_client(
                &channel.topic,
                &channel.encoding,
                payload,
                *tug,
            ));
        }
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
    manual_since_ns: Option<u64>,
    health_states: std::collections::BTreeMap<String, u8>,
    operator: Option<(Arc<Inbox>, TugSettings)>,
    picture: Option<Box<Picture>>,
    map: Arc<MapOnSubscribe>,
    tf: Channel<FrameTransforms>,
    robot: Channel<SceneUpdate>,
    scan: Channel<LaserScan>,
    pose: Channel<PoseInFrame>,
    pose_covariance: Channel<SceneUpdate>,
    particles: Channel<PosesInFrame>,
    route: Channel<SceneUpdate>,
    trajectory: Channel<SceneUpdate>,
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
            manual_since_ns: None,
            picture: None,
            health_states: Default::default(),
            operator: config.operator_leash.then(|| {
                (
                    Arc::new(Inbox::default()),
                    TugSettings {
                        force_n: config.operator_tug_force_n,
                        duration_s: config.operator_tug_duration_s,
                    },
                )
            }),
            map: Arc::new(MapOnSubscribe {
                channel: map_channel,
                grid,
            }),
            tf: ctx.channel_builder(channels::TF).build(),
            robot: ctx.channel_builder(channels::ROBOT).build(),
            scan: ctx.channel_builder(channels::SCAN).build(),
            pose: ctx.channel_builder(channels::POSE).build(),
            pose_covariance: ctx.channel_builder(channels::POSE_COVARIANCE).build(),
            particles: ctx.channel_builder(channels::PARTICLES).build(),
            route: ctx.channel_builder(channels::ROUTE).build(),
            trajectory: ctx.channel_builder(channels::TRAJECTORY).build(),
            route_marks: ctx.channel_builder(channels::ROUTE_MARKS).build(),
            person: ctx.channel_builder(channels::PERSON).build(),
            log: ctx.channel_builder(channels::LOG).build(),
            force: json_channel(&ctx, channels::FORCE, FORCE_SCHEMA),
            cmd_vel: json_channel(&ctx, channels::CMD_VEL, CMD_VEL_SCHEMA),
            health: json_channel(&ctx, channels::HEALTH, HEALTH_SCHEMA),
            ctx,
            rejected: 0,
        };
        let now = Header {
            stamp_ns: ipc_runtime::monotonic_ns(),
            wall_time_ns: ipc_runtime::wall_time_ns(),
            ..Default::default()
        };
        node.publish_route_marks(&now);
        node
    }

    /// The server's listener: the map for each new subscriber, the operator's commands.
    pub fn listener(&self) -> Arc<Listener> {
        Arc::new(Listener {
            map: self.map.clone(),
            operator: self.operator.clone(),
            playback: None,
        })
    }

    /// Keep a picture of what is drawn (`viz --snapshot`), built whether or not a client
    /// listens.
    pub fn keep_picture(&mut self) {
        let mut p = Picture::default();
        p.on_grid(&self.map.grid);
        if let Some(d) = &self.decisions {
            let t = self.clock.unix_ns(ipc_runtime::monotonic_ns());
            p.on_scene(&scene::route_marks(d, self.goal.as_ref(), t));
        }
        self.picture = Some(Box::new(p));
    }

    pub fn picture(&self) -> Option<&Picture> {
        self.picture.as_deref()
    }

    /// The operator's commands that arrived from clients since the last call (refusals
    /// included, for the process to count); empty with the operator's leash off.
    pub fn operator_commands(&self) -> Vec<Result<OperatorCommand, crate::operator::Refused>> {
        self.operator
            .as_ref()
            .map(|(inbox, _)| inbox.drain())
            .unwrap_or_default()
    }

    /// A message's wall-clock time: its publisher's stamp, or (a message stamped without a
    /// wall clock, from an older recording) its monotonic stamp moved by this machine's
    /// offset between the clocks.
    fn unix(&self, header: &Header) -> u64 {
        match u64::try_from(header.wall_time_ns) {
            Ok(t) if t > 0 => t,
            _ => self.clock.unix_ns(header.stamp_ns),
        }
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
        if !(self.tf.has_sinks() || self.robot.has_sinks() || self.picture.is_some()) {
            return;
        }
        let t = self.unix(&s.header);
        let frames = scene::frames(
            &self.model,
            self.map_odom,
            &self.odom,
            self.trunk_height_m,
            &self.q,
            t,
        );
        self.tf.log_with_time(&frames, t);
        let body = scene::robot_body(&self.model, &self.q, t);
        self.robot.log_with_time(&body, t);
        if let Some(p) = self.picture.as_mut() {
            let [mx, my, myaw] = self.map_odom;
            let (sn, c) = myaw.sin_cos();
            let (ox, oy) = (self.odom.x_m, self.odom.y_m);
            p.on_base([
                mx + c * ox - sn * oy,
                my + sn * ox + c * oy,
                myaw + self.odom.yaw_rad,
            ]);
            p.on_scene(&body);
        }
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
        let t = self.unix(&p.header);
        self.pose.log_with_time(&scene::pose_in_map(pose, t), t);
        if p.covariance.iter().all(|c| c.is_finite()) {
            let ellipse = scene::covariance_ellipse(pose, &p.covariance, t);
            self.pose_covariance.log_with_time(&ellipse, t);
            if let Some(pic) = self.picture.as_mut() {
                pic.on_scene(&ellipse);
            }
        }
    }

    pub fn on_scan(&mut self, s: &LidarScan) {
        if !(self.scan.has_sinks() || self.picture.is_some()) {
            return;
        }
        let t = self.unix(&s.header);
        let scan = scene::laser_scan(s, self.laser_pose, t);
        self.scan.log_with_time(&scan, t);
        if let Some(p) = self.picture.as_mut() {
            p.on_scan(&scan);
        }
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
                &g.header,
                log::Level::Info,
                "intent",
                format!(
                    "{what} {} at ({:.2}, {:.2}){point}",
                    g.goal_id, g.x_m, g.y_m
                ),
            );
            self.publish_route_marks(&g.header);
        }
    }

    fn publish_route_marks(&mut self, header: &Header) {
        if let Some(d) = &self.decisions {
            let t = self.unix(header);
            let marks = scene::route_marks(d, self.goal.as_ref(), t);
            self.route_marks.log_with_time(&marks, t);
            if let Some(p) = self.picture.as_mut() {
                p.on_scene(&marks);
            }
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
        let t = self.unix(&truth.header);
        let person = scene::person_and_leash(truth, t);
        self.person.log_with_time(&person, t);
        if let Some(p) = self.picture.as_mut() {
            p.on_scene(&person);
        }
    }

    /// A sample of AMCL's particles.
    pub fn on_particles(&mut self, c: &ParticleCloud) {
        if self.particles.has_sinks() || self.picture.is_some() {
            let t = self.unix(&c.header);
            let cloud = scene::particle_cloud(c, t);
            self.particles.log_with_time(&cloud, t);
            if let Some(p) = self.picture.as_mut() {
                p.on_particles(&cloud);
            }
        }
    }

    /// The planner's route (on each replan) or its chosen trajectory (each cycle).
    pub fn on_path(&mut self, p: &Path2D, style: PathStyle) {
        let channel = match style {
            PathStyle::Route => &self.route,
            PathStyle::Trajectory => &self.trajectory,
        };
        if channel.has_sinks() || self.picture.is_some() {
            let t = self.unix(&p.header);
            let line = scene::path_line(p, style, t);
            channel.log_with_time(&line, t);
            if let Some(pic) = self.picture.as_mut() {
                pic.on_scene(&line);
            }
        }
    }

    /// The operator's command as it goes out on `operator/command`: each tug, and the start
    /// of manual driving, as a log line.
    pub fn on_operator_command(&mut self, c: &OperatorCommand) {
        let now = c.header.stamp_ns;
        match c.kind {
            operator::TUG_LEFT | operator::TUG_RIGHT => {
                let side = if c.kind == operator::TUG_LEFT {
                    "LEFT"
                } else {
                    "RIGHT"
                };
                self.log_line(
                    &c.header,
                    log::Level::Info,
                    "operator",
                    format!("the operator tugs {side} ({:.0} N)", c.tug_force_n),
                );
            }
            operator::VELOCITY => {
                let resumed = self
                    .manual_since_ns
                    .is_none_or(|t| now.saturating_sub(t) > 500_000_000);
                if resumed {
                    self.log_line(
                        &c.header,
                        log::Level::Info,
                        "operator",
                        "the operator drives (manual velocity)".into(),
                    );
                }
                self.manual_since_ns = Some(now);
            }
            _ => {}
        }
    }

    pub fn on_force(&mut self, f: &ForceEstimate) {
        let [fx, fy, fz] = f.value;
        let min_peak = self.tug_min_peak;
        log_json(&self.force, self.unix(&f.header), || {
            serde_json::json!({
                "fx": finite_or_null(fx), "fy": finite_or_null(fy), "fz": finite_or_null(fz),
                "valid": f.valid == 1,
                "tug_min_peak": min_peak, "tug_min_peak_neg": -min_peak,
            })
        });
    }

    pub fn on_cmd_vel(&mut self, c: &VelocityCommand) {
        log_json(&self.cmd_vel, self.unix(&c.header), || {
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
            &e.header,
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
        log_json(&self.health, self.unix(&h.header), || {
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
            self.log_line(&h.header, level, &node, format!("{node} is {state}{why}"));
        }
    }

    /// ` PREFIX decision point ID (NAME)` for a point of the map, else nothing.
    fn point_name(&self, prefix: &str, id: u32) -> String {
        match self.decisions.as_ref().and_then(|d| d.point(id)) {
            Some(p) => format!(" {prefix} decision point {} ({})", p.id, p.name),
            None => String::new(),
        }
    }

    fn log_line(&mut self, header: &Header, level: log::Level, name: &str, message: String) {
        let t = self.unix(header);
        if let Some(p) = self.picture.as_mut() {
            p.on_log(message.clone());
        }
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
