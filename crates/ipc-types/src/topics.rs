//! Topic names, their message types and their quality of service.
//!
//! iceoryx2 fixes a service's QoS when the first process creates it, and every later process
//! must ask for something compatible; so the QoS of each topic is decided here, once.

use core::marker::PhantomData;

use crate::{
    BaseVelocity, CueEvent, ForceEstimate, Health, LidarScan, LowCmd, LowState, Message, NavGoal,
    OperatorCommand, ParticleCloud, Path2D, Pose2D, Schema, SimTruth, TugEvent, VelocityCommand,
};

/// Quality of service of one topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Samples a late subscriber receives on connecting (0: none).
    pub history_size: usize,
    /// Largest receive buffer a subscriber may ask for. The recorder asks for all of it, so this
    /// is what bounds its polling interval: at 500 Hz, 256 samples are half a second.
    pub subscriber_max_buffer_size: usize,
    /// Room for a crashed publisher whose resources are not yet cleaned up beside its restart.
    pub max_publishers: usize,
    pub max_subscribers: usize,
    pub max_nodes: usize,
}

/// How a subscriber waits for data (not an iceoryx2 setting: each subscriber picks its own;
/// `ipc_runtime::Ipc::control_subscriber` gives the control loop's the paced one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WakeUp {
    /// On the topic's iceoryx2 event: the kernel wakes the process when a publisher
    /// signals (10-25 us after the send on the machines measured).
    Event,
    /// A fixed-rate topic: sleep on a timer until just before the next sample is due, poll
    /// the shared memory for it, fall back to the event when the stream is irregular
    /// (`ipc_runtime::wake`; `ipc-bench` measures both).
    Paced,
}

impl Qos {
    /// A stream of state: the newest value matters, a late joiner gets the last one.
    pub const STREAM: Qos = Qos {
        history_size: 1,
        subscriber_max_buffer_size: 256,
        max_publishers: 4,
        max_subscribers: 12,
        max_nodes: 24,
    };
    /// Rare, important events (goals, tugs): a late joiner gets the recent few.
    pub const EVENTS: Qos = Qos {
        history_size: 8,
        ..Qos::STREAM
    };
    /// Many publishers, one message each every half second. A late joiner (the recorder,
    /// which starts beside the first services, or `tail`) gets each publisher's last report:
    /// without it a process's first health went out before the recorder had subscribed.
    pub const HEALTH: Qos = Qos {
        history_size: 1,
        max_publishers: 32,
        max_nodes: 48,
        ..Qos::STREAM
    };
}

/// A typed topic: the name and the message type travel together, so a process cannot open
/// `robot/low_state` as anything but [`LowState`].
#[derive(Debug)]
pub struct Topic<M> {
    pub name: &'static str,
    pub qos: Qos,
    _message: PhantomData<fn() -> M>,
}

impl<M> Clone for Topic<M> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M> Copy for Topic<M> {}

impl<M: Message> Topic<M> {
    pub const fn new(name: &'static str, qos: Qos) -> Self {
        Self {
            name,
            qos,
            _message: PhantomData,
        }
    }

    pub fn info(&self) -> TopicInfo {
        TopicInfo {
            name: self.name,
            schema: M::SCHEMA,
            qos: self.qos,
        }
    }
}

/// A topic without its type, for tools.
#[derive(Debug, Clone, Copy)]
pub struct TopicInfo {
    pub name: &'static str,
    pub schema: &'static Schema,
    pub qos: Qos,
}

pub const LOW_STATE: Topic<LowState> = Topic::new("robot/low_state", Qos::STREAM);
pub const LOW_CMD: Topic<LowCmd> = Topic::new("robot/low_cmd", Qos::STREAM);
pub const LIDAR_SCAN: Topic<LidarScan> = Topic::new("robot/lidar_scan", Qos::STREAM);
pub const SIM_TRUTH: Topic<SimTruth> = Topic::new("sim/truth", Qos::STREAM);
pub const BASE_VELOCITY: Topic<BaseVelocity> = Topic::new("estimate/base_velocity", Qos::STREAM);
pub const FORCE_ESTIMATE: Topic<ForceEstimate> = Topic::new("estimate/force", Qos::STREAM);
pub const POSE: Topic<Pose2D> = Topic::new("localisation/pose", Qos::STREAM);
/// A request to (re)initialise localisation: at the pose given, or globally when `status`
/// is `pose_status::LOST`.
pub const INITIAL_POSE: Topic<Pose2D> = Topic::new("localisation/initial_pose", Qos::EVENTS);
pub const CMD_VEL: Topic<VelocityCommand> = Topic::new("planner/cmd_vel", Qos::STREAM);
pub const TUG: Topic<TugEvent> = Topic::new("intent/tug", Qos::EVENTS);
/// The handler's speed cues (slow, stop, resume) and the speed the guide keeps.
pub const CUE: Topic<CueEvent> = Topic::new("intent/cue", Qos::EVENTS);
pub const GOAL: Topic<NavGoal> = Topic::new("intent/goal", Qos::EVENTS);
pub const HEALTH: Topic<Health> = Topic::new("system/health", Qos::HEALTH);
/// A sample of AMCL's particles, at most 5 Hz (for watching).
pub const PARTICLES: Topic<ParticleCloud> = Topic::new("localisation/particles", Qos::STREAM);
/// The planner's route to its goal, on each replan (for watching).
pub const ROUTE: Topic<Path2D> = Topic::new("planner/route", Qos::STREAM);
/// The trajectory the planner chose this cycle (for watching).
pub const TRAJECTORY: Topic<Path2D> = Topic::new("planner/trajectory", Qos::STREAM);
/// The operator's tugs and manual velocity, from the live view, in simulation only.
pub const OPERATOR: Topic<OperatorCommand> = Topic::new("operator/command", Qos::EVENTS);

/// Every topic of the stack.
pub fn all() -> [TopicInfo; 17] {
    [
        LOW_STATE.info(),
        LOW_CMD.info(),
        LIDAR_SCAN.info(),
        SIM_TRUTH.info(),
        BASE_VELOCITY.info(),
        FORCE_ESTIMATE.info(),
        POSE.info(),
        INITIAL_POSE.info(),
        CMD_VEL.info(),
        TUG.info(),
        CUE.info(),
        GOAL.info(),
        HEALTH.info(),
        PARTICLES.info(),
        ROUTE.info(),
        TRAJECTORY.info(),
        OPERATOR.info(),
    ]
}

/// The stack's topic of that name.
pub fn by_name(name: &str) -> Option<TopicInfo> {
    all().into_iter().find(|t| t.name == name)
}
