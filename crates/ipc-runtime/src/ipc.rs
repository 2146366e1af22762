//! Typed, event-paired iceoryx2 ports for the stack's topics.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use ipc_types::{Header, Message, Topic, WakeUp};

use crate::stale::DomainCleanup;
use crate::wake::{PacedConfig, PacedWaiter, WakeStats};

/// Environment variable holding the iceoryx2 resource prefix of this stack instance.
pub const IPC_PREFIX_ENV: &str = "SEEING_EYE_IPC_PREFIX";
/// The prefix when none is set: shared by every stack started without one.
pub const DEFAULT_PREFIX: &str = "seeing_eye_";

/// Why an IPC operation failed. `topic` names the service concerned.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    #[error("invalid iceoryx2 prefix `{prefix}` (from {IPC_PREFIX_ENV}): {reason}")]
    Prefix { prefix: String, reason: String },
    #[error("cannot create iceoryx2 node `{node}`: {reason}")]
    Node { node: String, reason: String },
    #[error("topic `{topic}`: cannot open or create the service: {reason}")]
    Service { topic: String, reason: String },
    #[error("topic `{topic}`: cannot create a port: {reason}")]
    Port { topic: String, reason: String },
    #[error("topic `{topic}`: send failed: {reason}")]
    Send { topic: String, reason: String },
    #[error("topic `{topic}`: receive failed: {reason}")]
    Receive { topic: String, reason: String },
}

/// Environment variable that sets the wake-up of [`Ipc::control_subscriber`]s in every
/// process that inherits it: `event` (iceoryx2's event, as every other subscriber waits) or
/// `paced` (the default). For measuring one against the other (`ipc-bench --control-loop
/// --control-wake`); an unknown value is ignored with a warning.
pub const CONTROL_WAKE_ENV: &str = "SEEING_EYE_CONTROL_WAKE";

fn control_wake_from_env() -> Option<WakeUp> {
    match std::env::var(CONTROL_WAKE_ENV).ok()?.as_str() {
        "event" => Some(WakeUp::Event),
        "paced" => Some(WakeUp::Paced),
        other => {
            tracing::warn!(
                value = other,
                "{CONTROL_WAKE_ENV}: not event or paced; ignored"
            );
            None
        }
    }
}

/// Environment variable in which the supervisor tells a child its service name.
pub const NODE_NAME_ENV: &str = "SEEING_EYE_NODE_NAME";

/// This process's node name: the supervisor's name for it, else `default`.
pub fn node_name(default: &str) -> String {
    std::env::var(NODE_NAME_ENV).unwrap_or_else(|_| default.to_string())
}

/// The iceoryx2 configuration of this stack instance: defaults with the prefix from the
/// environment (or `prefix` where given).
pub fn ipc_config(prefix: Option<&str>) -> Result<Config, IpcError> {
    let prefix = match prefix {
        Some(p) => p.to_string(),
        // An empty variable means "not set", as shells make it easy to produce.
        None => std::env::var(IPC_PREFIX_ENV)
            .ok()
            .filter(|p| !p.is_empty())
            .unwrap_or_else(|| DEFAULT_PREFIX.to_string()),
    };
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| IpcError::Prefix {
        prefix: prefix.clone(),
        reason: format!("{e:?}"),
    })?;
    Ok(config)
}

type PubSubFactory<M> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, M, ()>;
type EventFactory = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

static NEXT_PUBLISHER_INDEX: AtomicU32 = AtomicU32::new(0);

/// One process's connection to the stack: an iceoryx2 node and the ports made from it.
pub struct Ipc {
    node: Node<ipc::Service>,
    name: String,
}

impl Ipc {
    /// Creates the node `name` under the prefix from the environment. The node installs the
    /// SIGINT/SIGTERM handling that [`Ipc::keep_running`] and [`RateLoop`](crate::RateLoop) observe.
    pub fn new(name: &str) -> Result<Self, IpcError> {
        Self::with_config(name, &ipc_config(None)?)
    }

    pub fn with_config(name: &str, config: &Config) -> Result<Self, IpcError> {
        let node_err = |reason: String| IpcError::Node {
            node: name.to_string(),
            reason,
        };
        let node_name = NodeName::new(name).map_err(|e| node_err(format!("{e:?}")))?;
        catch_termination_signals();
        let created = NodeBuilder::new()
            .name(&node_name)
            .config(config)
            .create::<ipc::Service>();
        let node = created.map_err(|e| match permission_problem(config) {
            // iceoryx2 says InternalError when another user owns its folders: say so.
            Some(why) => node_err(format!("{e}: {why}")),
            None => node_err(e.to_string()),
        })?;
        owner_only_global_segment(config);
        Ok(Self {
            node,
            name: name.to_string(),
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    pub fn config(&self) -> &Config {
        self.node.config()
    }

    /// False once SIGINT or SIGTERM arrived.
    pub fn keep_running(&self) -> bool {
        self.node.wait(Duration::ZERO).is_ok()
    }

    /// Whether a termination signal arrived since the last look (which this is: the next
    /// [`keep_running`](Self::keep_running) will not see the same signal).
    pub fn termination_requested(&self) -> bool {
        !self.keep_running()
    }

    /// Sleeps up to `d`; false if a termination signal arrived.
    pub fn sleep(&self, d: Duration) -> bool {
        self.node.wait(d).is_ok()
    }

    fn services<M: Message>(
        &self,
        topic: &Topic<M>,
    ) -> Result<(PubSubFactory<M>, EventFactory), IpcError> {
        let err = |reason: String| IpcError::Service {
            topic: topic.name.to_string(),
            reason,
        };
        let name = ServiceName::new(topic.name).map_err(|e| err(format!("{e:?}")))?;
        let q = topic.qos;
        let pubsub = self
            .node
            .service_builder(&name)
            .publish_subscribe::<M>()
            .history_size(q.history_size)
            .subscriber_max_buffer_size(q.subscriber_max_buffer_size)
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| err(format!("{e}: {}", pubsub_hint(&e, M::SCHEMA.type_name))))?;
        let event = self
            .node
            .service_builder(&name)
            .event()
            .max_notifiers(q.max_publishers)
            .max_listeners(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .open_or_create()
            .map_err(|e| err(format!("event service: {e}: {}", event_hint(&e))))?;
        Ok((pubsub, event))
    }

    /// A publisher on `topic` that stamps each message's header and wakes subscribers.
    pub fn publisher<M: Message>(&self, topic: &Topic<M>) -> Result<Publisher<M>, IpcError> {
        let (pubsub, event) = self.services(topic)?;
        let err = |reason: String| IpcError::Port {
            topic: topic.name.to_string(),
            reason,
        };
        let publisher = pubsub
            .publisher_builder()
            .create()
            .map_err(|e| err(e.to_string()))?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| err(e.to_string()))?;
        let index = NEXT_PUBLISHER_INDEX.fetch_add(1, Ordering::Relaxed) & 0xff;
        Ok(Publisher {
            topic: topic.name,
            publisher,
            notifier,
            seq: 0,
            publisher_id: std::process::id() << 8 | index,
        })
    }

    /// A subscriber that keeps the newest few samples (for "take the newest" consumers).
    pub fn subscriber<M: Message>(&self, topic: &Topic<M>) -> Result<Subscriber<M>, IpcError> {
        self.subscriber_with_buffer(topic, 8)
    }

    /// The subscriber of the process that closes the control loop on `topic` (locomotion on
    /// robot/low_state: one command per state, within the cycle): on the paced wake-up
    /// ([`crate::wake`]), which sees a fixed-rate publisher's sample within microseconds
    /// instead of after the kernel's wake-up. One per topic: every other subscriber waits on
    /// the event, since several processes polling at the same slot on two cores made the
    /// control path slower, not faster (`ipc-bench --control-loop`, docs/benchmarks.md).
    /// [`CONTROL_WAKE_ENV`] overrides the choice.
    pub fn control_subscriber<M: Message>(
        &self,
        topic: &Topic<M>,
    ) -> Result<Subscriber<M>, IpcError> {
        let mut s = self.subscriber(topic)?;
        s.set_wake(control_wake_from_env().unwrap_or(WakeUp::Paced));
        Ok(s)
    }

    /// A subscriber with a receive buffer of `buffer` samples (clamped to the topic's
    /// maximum), for consumers that must not miss any (recorder, `tail --hz`).
    pub fn subscriber_with_buffer<M: Message>(
        &self,
        topic: &Topic<M>,
        buffer: usize,
    ) -> Result<Subscriber<M>, IpcError> {
        let (pubsub, event) = self.services(topic)?;
        let err = |reason: String| IpcError::Port {
            topic: topic.name.to_string(),
            reason,
        };
        let buffer = buffer.clamp(1, topic.qos.subscriber_max_buffer_size);
        let subscriber = pubsub
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| err(e.to_string()))?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| err(e.to_string()))?;
        Ok(Subscriber {
            topic: topic.name,
            subscriber,
            listener,
            tracker: SeqTracker::default(),
            paced: None,
            polled: None,
        })
    }
}

const CLEAN_HINT: &str = "`supervisor --clean` removes what a killed stack left under the \
     prefix (the supervisor does so at start when no process of the prefix is alive)";

/// What is most likely wrong when a topic's publish-subscribe service cannot be opened, and
/// what clears it: said in words, since iceoryx2's variant names alone send people looking
/// in the wrong place.
fn pubsub_hint(e: &PublishSubscribeOpenOrCreateError, type_name: &str) -> String {
    use PublishSubscribeOpenError as O;
    match e {
        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(o) => match o {
            O::IncompatibleTypes => format!(
                "the service carries another payload than {type_name}: a process built from \
                 other sources (rebuild every binary, `cargo build --workspace --bins`)"
            ),
            O::HangsInCreation | O::ServiceInCorruptedState | O::IsMarkedForDestruction => {
                format!("the service's files are only half there (a process killed while creating or removing it); {CLEAN_HINT}")
            }
            O::InsufficientPermissions => "the service's files belong to another user: run \
                 as that user, or give this stack its own prefix (SEEING_EYE_IPC_PREFIX)"
                .into(),
            O::VersionMismatch => "the service was made by a process built with another \
                 iceoryx2 version: rebuild every binary"
                .into(),
            O::ExceedsMaxNumberOfNodes
            | O::DoesNotSupportRequestedAmountOfPublishers
            | O::DoesNotSupportRequestedAmountOfSubscribers
            | O::DoesNotSupportRequestedAmountOfNodes => format!(
                "the topic has no room for another port: too many processes on it, or dead \
                 ones holding slots; {CLEAN_HINT}"
            ),
            _ => format!(
                "its settings differ from this build's QoS for {type_name} (a process built \
                 from other sources?)"
            ),
        },
        PublishSubscribeOpenOrCreateError::PublishSubscribeCreateError(c) => match c {
            PublishSubscribeCreateError::InsufficientPermissions => {
                "cannot write iceoryx2's files (/tmp/iceoryx2, /dev/shm): check their owner".into()
            }
            _ => format!("the service could not be created; {CLEAN_HINT}"),
        },
        PublishSubscribeOpenOrCreateError::SystemInFlux => {
            "another process creates and removes it over and over".into()
        }
    }
}

fn event_hint(e: &EventOpenOrCreateError) -> String {
    match e {
        EventOpenOrCreateError::EventOpenError(
            EventOpenError::HangsInCreation | EventOpenError::ServiceInCorruptedState,
        ) => format!("the service's files are only half there; {CLEAN_HINT}"),
        EventOpenOrCreateError::EventOpenError(EventOpenError::InsufficientPermissions) => {
            "the service's files belong to another user".into()
        }
        _ => CLEAN_HINT.to_string(),
    }
}

/// Publishes `M` on one topic. Not `Send`: a port stays on the thread that made it.
pub struct Publisher<M: Message> {
    topic: &'static str,
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, M, ()>,
    notifier: Notifier<ipc::Service>,
    seq: u64,
    publisher_id: u32,
}

impl<M: Message> Publisher<M> {
    /// Stamps the header (both clocks, sequence, publisher id; sim time is the caller's) and
    /// sends.
    pub fn send(&mut self, mut msg: M) -> Result<(), IpcError> {
        let h = msg.header_mut();
        h.stamp_ns = crate::monotonic_ns();
        h.wall_time_ns = crate::wall_time_ns();
        h.seq = self.seq;
        h.publisher_id = self.publisher_id;
        if h.sim_time_ns == 0 {
            h.sim_time_ns = -1;
        }
        self.send_raw(msg)?;
        self.seq += 1;
        Ok(())
    }

    /// Sends `msg` exactly as given, header included: for replaying recorded messages
    /// byte for byte. Live publishers use [`Publisher::send`].
    pub fn send_raw(&mut self, msg: M) -> Result<(), IpcError> {
        let err = |reason: String| IpcError::Send {
            topic: self.topic.to_string(),
            reason,
        };
        self.publisher
            .send_copy(msg)
            .map_err(|e| err(e.to_string()))?;
        self.notifier
            .notify()
            .map_err(|e| err(format!("notify: {e}")))?;
        Ok(())
    }

    /// Sequence number the next message will carry.
    pub fn next_seq(&self) -> u64 {
        self.seq
    }

    pub fn publisher_id(&self) -> u32 {
        self.publisher_id
    }

    pub fn topic(&self) -> &'static str {
        self.topic
    }
}

/// Receives `M` from one topic and counts sequence gaps per publisher.
pub struct Subscriber<M: Message> {
    topic: &'static str,
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, M, ()>,
    listener: Listener<ipc::Service>,
    tracker: SeqTracker,
    /// The paced wake-up's state, when this subscriber uses it.
    paced: Option<PacedWaiter>,
    /// A sample the paced wake-up took while polling, for the next try_recv.
    polled: Option<M>,
}

impl<M: Message> Subscriber<M> {
    /// Chooses how [`wait`](Self::wait) sleeps; the topic's QoS gives the default.
    pub fn set_wake(&mut self, wake: WakeUp) {
        self.paced = match wake {
            WakeUp::Event => None,
            WakeUp::Paced => Some(PacedWaiter::new(PacedConfig::default())),
        };
    }

    /// The slot the paced wake-up last expected a sample in (0: none).
    pub fn wake_due_ns(&self) -> u64 {
        self.paced.as_ref().map(|p| p.last_due_ns).unwrap_or(0)
    }

    /// The paced wake-up's current mode (None: this subscriber only waits on the event).
    pub fn wake_mode(&self) -> Option<crate::wake::Mode> {
        self.paced.as_ref().map(|p| p.mode())
    }

    /// The paced wake-up's state in one line (None on the event wake-up).
    pub fn wake_state(&self) -> Option<String> {
        self.paced.as_ref().map(|p| p.describe())
    }

    /// What the paced wake-up did so far (None on the event wake-up).
    pub fn wake_stats(&self) -> Option<WakeStats> {
        self.paced.as_ref().map(|p| p.stats)
    }

    /// The next buffered message, oldest first.
    pub fn try_recv(&mut self) -> Result<Option<M>, IpcError> {
        let taken = match self.polled.take() {
            Some(m) => Ok(Some(m)),
            None => self.subscriber.receive().map(|s| s.map(|s| *s.payload())),
        };
        match taken {
            Ok(Some(m)) => {
                self.tracker.observe(m.header());
                if let Some(p) = &mut self.paced {
                    p.observe(m.header().stamp_ns);
                }
                Ok(Some(m))
            }
            Ok(None) => Ok(None),
            Err(e) => Err(IpcError::Receive {
                topic: self.topic.to_string(),
                reason: e.to_string(),
            }),
        }
    }

    /// Drains the buffer and returns the newest message, if any arrived.
    pub fn latest(&mut self) -> Result<Option<M>, IpcError> {
        let mut newest = None;
        while let Some(m) = self.try_recv()? {
            newest = Some(m);
        }
        Ok(newest)
    }

    /// Sleeps until a publisher signals new data or `timeout` passes (no busy waiting). True
    /// when data is waiting. A termination signal ends the wait early.
    /// On the paced wake-up (the control topics) it sleeps on a timer until just before the
    /// next sample is due and polls for it ([`crate::wake`]).
    pub fn wait(&mut self, timeout: Duration) -> Result<bool, IpcError> {
        if self.polled.is_some() || self.subscriber.has_samples().unwrap_or(false) {
            // Consume stale wake-ups so the next wait sleeps.
            let _ = self.listener.try_wait(|_| {});
            return Ok(true);
        }
        if let Some(paced) = &mut self.paced {
            // The notifications of samples found by polling are still queued: take them
            // now, off the path of the next sample, so that the event wait below sleeps and
            // the listener's queue never fills.
            let _ = self.listener.try_wait(|_| {});
            let (subscriber, listener, polled) =
                (&self.subscriber, &self.listener, &mut self.polled);
            // Polling takes the sample itself (kept for try_recv): has_samples() saw each
            // one about 10 us later than receive() did (ipc-bench, iceoryx2 0.10).
            let mut look = || {
                polled.is_some()
                    || match subscriber.receive() {
                        Ok(Some(sample)) => {
                            *polled = Some(*sample.payload());
                            true
                        }
                        _ => false,
                    }
            };
            return Ok(paced.wait(timeout, &mut look, |d| {
                let _ = listener.timed_wait(|_| {}, d);
            }));
        }
        let _ = self.listener.timed_wait(|_| {}, timeout);
        self.subscriber
            .has_samples()
            .map_err(|e| IpcError::Receive {
                topic: self.topic.to_string(),
                reason: format!("{e:?}"),
            })
    }

    /// Messages lost to sequence gaps so far (all publishers).
    pub fn lost(&self) -> u64 {
        self.tracker.lost
    }

    pub fn tracker(&self) -> &SeqTracker {
        &self.tracker
    }

    pub fn topic(&self) -> &'static str {
        self.topic
    }
}

/// Counts gaps in header sequence numbers, per publisher.
#[derive(Debug, Default, Clone)]
pub struct SeqTracker {
    last: HashMap<u32, u64>,
    /// Messages seen.
    pub received: u64,
    /// Messages missing between consecutive ones of the same publisher.
    pub lost: u64,
}

impl SeqTracker {
    /// Records one header; returns how many messages of its publisher were skipped before it.
    pub fn observe(&mut self, h: &Header) -> u64 {
        self.received += 1;
        let gap = match self.last.insert(h.publisher_id, h.seq) {
            Some(prev) if h.seq > prev => h.seq - prev - 1,
            // A restarted publisher (new pid) gets a new id; a repeat or a step back from the
            // same id is a restart within the same pid range or a replay: not a loss.
            _ => 0,
        };
        self.lost += gap;
        gap
    }

    /// Publishers seen so far.
    pub fn publishers(&self) -> usize {
        self.last.len()
    }
}

pub(crate) fn node_label(view: &impl iceoryx2::node::NodeView) -> String {
    let name = view
        .details()
        .as_ref()
        .map(|d| d.name().as_str().to_string())
        .unwrap_or_else(|| "(unnamed)".into());
    match view.id().pid::<ipc::Service>() {
        Ok(pid) => format!("{name} (pid {})", pid.value()),
        Err(_) => name,
    }
}

/// Removes the stale resources of every dead node under `config`'s prefix. Call it when a
/// child died; dead nodes would otherwise hold publisher slots and files until the next
/// node creation stumbles over them.
pub fn clean_dead_nodes(config: &Config) -> Result<DomainCleanup, IpcError> {
    let mut out = DomainCleanup::default();
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(config, |state| {
        match state {
            NodeState::Alive(view) => out.alive_nodes.push(node_label(&view)),
            NodeState::Dead(view) => dead.push(view),
            // Missing or inconsistent files (a kill mid-creation, or mid-cleanup): iceoryx2
            // cannot clean it; with nothing alive, clean_domain's sweep removes its files.
            NodeState::Undefined(id) => out.dead_nodes_failed.push(format!(
                "node {} (pid {}): state undefined",
                id.value(),
                id.pid::<ipc::Service>()
                    .map(|p| p.value().to_string())
                    .unwrap_or_else(|_| "?".into())
            )),
            NodeState::Inaccessible(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::Node {
        node: "(listing)".into(),
        reason: format!("{e:?}"),
    })?;
    for view in dead {
        let label = node_label(&view);
        match view.blocking_remove_stale_resources(Duration::from_millis(500)) {
            Ok(()) => out.dead_nodes_removed.push(label),
            Err(e) => {
                tracing::warn!(node = %label, error = ?e, "iceoryx2 cannot remove a dead node's resources");
                out.dead_nodes_failed.push(format!("{label}: {e:?}"));
            }
        }
    }
    Ok(out)
}

/// Why this user may not use the iceoryx2 folders of `config`, if that is the problem: the
/// first folder on the way it cannot read, write and enter, with its owner and mode. A run's
/// resources belong to the user who started it (iceoryx2 makes its folders 0750 and its
/// segments 0600), so nobody else can command its motors; this names the refusal.
pub fn permission_problem(config: &Config) -> Option<String> {
    use std::os::unix::ffi::OsStrExt;
    use std::os::unix::fs::MetadataExt;
    let root = crate::stale::root_dir(config);
    for dir in [root.clone(), root.join("nodes"), root.join("services")] {
        let Ok(meta) = std::fs::metadata(&dir) else {
            continue;
        };
        let Ok(c) = std::ffi::CString::new(dir.as_os_str().as_bytes()) else {
            continue;
        };
        // SAFETY: access(2) reads a NUL-terminated path and nothing else.
        let ok = unsafe { libc::access(c.as_ptr(), libc::R_OK | libc::W_OK | libc::X_OK) } == 0;
        if !ok {
            // SAFETY: geteuid cannot fail.
            let me = unsafe { libc::geteuid() };
            return Some(format!(
                "permission denied on {} (owner uid {}, mode {:04o}; this process runs as uid {me}): the stack's shared memory belongs to another user. Run as that user, or give this user its own iceoryx2 root",
                dir.display(),
                meta.uid(),
                meta.mode() & 0o7777
            ));
        }
    }
    None
}

/// iceoryx2 0.10 creates each prefix's node-counter segment (`/dev/shm/<prefix>...
/// .global_mgmt`, 16 bytes) with global access, 0666, on purpose for domains shared between
/// users. Ours are not: any user could write the counter the run's node ids come from. Made
/// owner-only as soon as the node exists (the file outlives nodes, so this usually finds it
/// done).
fn owner_only_global_segment(config: &Config) {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let prefix = crate::stale::prefix_of(config);
    let Ok(entries) = std::fs::read_dir(crate::stale::SHM_DIR) else {
        return;
    };
    // SAFETY: geteuid cannot fail.
    let me = unsafe { libc::geteuid() };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !(name.starts_with(&prefix) && name.ends_with(".global_mgmt")) {
            continue;
        }
        if let Ok(meta) = e.metadata() {
            if meta.uid() == me && meta.mode() & 0o077 != 0 {
                let _ = std::fs::set_permissions(e.path(), std::fs::Permissions::from_mode(0o600));
            }
        }
    }
}

/// Whether SIGINT or SIGTERM has arrived, once and for all (the first yes stays yes), for a
/// program without a node loop of its own to ask (a tool that drives stacks: `eval chaos`).
/// Call [`catch_termination_signals`] first.
pub fn termination_signalled() -> bool {
    static SEEN: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    if SEEN.load(std::sync::atomic::Ordering::Relaxed) {
        return true;
    }
    let now = iceoryx2_bb_posix::signal::SignalHandler::termination_requested();
    if now {
        SEEN.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    now
}

/// Installs iceoryx2's SIGINT/SIGTERM handler now. iceoryx2 installs it lazily, at the first
/// [`Ipc::keep_running`] or sleep: a Ctrl-C between a node's creation and its loop's first
/// tick took the default action and killed the process mid-start, with its node and services
/// half made (a supervisor killed so left its children's files behind:
/// stack-tests/tests/shutdown.rs). Once installed, such a signal waits for the loop, which stops.
pub fn catch_termination_signals() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The first query registers the handler. It also reads (and clears) the last signal;
        // none can be pending before the handler exists, but should one be, raise it again so
        // that the loop still sees it.
        if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
            // SAFETY: raise(3) on our own process; the handler now catches it.
            unsafe { libc::raise(libc::SIGTERM) };
        }
    });
}
