//! The runtime every process of the stack is built on.
//!
//! - [`Ipc`]: one iceoryx2 node per process, typed [`Publisher`]s and [`Subscriber`]s for the
//!   topics of `ipc_types::topics`, each paired with an event service so that a subscriber can
//!   sleep until data arrives instead of polling.
//! - [`RateLoop`]: a fixed-rate loop that counts overruns and measures its achieved rate, and
//!   ends cleanly on SIGINT/SIGTERM.
//! - [`HealthReporter`]: the process's `Health` on `system/health`.
//! - [`logging`]: tracing setup (`RUST_LOG`, plain or JSON).
//! - [`config`]: TOML loading whose errors name the file and the key.
//! - [`StateFile`]: a process's working state on disk, for the process that replaces it.
//! - [`procfs`]: a process's state, parent, CPU time and memory from /proc.
//! - [`discovery`]: the topics running in this domain, typed at run time (tools that serve any topic).
//! - [`sched`]: real-time scheduling for the control path's processes.
//! - [`wake`]: the paced wake-up of the control topics' subscribers (timer, then polling).
//!
//! Isolation: every process reads its iceoryx2 resource prefix from `SEEING_EYE_IPC_PREFIX`
//! (see [`IPC_PREFIX_ENV`]), which the supervisor sets for its children and tests set to a
//! unique value, so that two stacks on one machine never see each other.

pub mod clock;
/// Config loading lives in its own crate (`stack-config`, no iceoryx2) for tools that only
/// read configs; re-exported so a process has one runtime to name.
pub use stack_config as config;
pub mod discovery;
mod health;
mod ipc;
pub mod logging;
pub mod procfs;
mod rate;
pub mod sched;
mod stale;
pub mod state_file;
pub mod wake;

pub use clock::{monotonic_ns, wall_time_ns};
pub use health::{health_period, HealthReporter, Rejected, HEALTH_PERIOD_ENV};
pub use ipc::{
    catch_termination_signals, clean_dead_nodes, ipc_config, node_name, termination_signalled, Ipc,
    IpcError, Publisher, SeqTracker, Subscriber, CONTROL_WAKE_ENV, DEFAULT_PREFIX, IPC_PREFIX_ENV,
    NODE_NAME_ENV,
};
pub use rate::{LoopStats, RateLoop};
pub use stale::{alive_nodes, clean_domain, prefix_files, DomainCleanup};
pub use state_file::StateFile;
