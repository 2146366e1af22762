//! Topics found at run time, for the tools that serve whatever is running (`tail`, `publish`,
//! `record`, `replay`).
//!
//! Topics come from iceoryx2's service list; a topic's message type comes from its iceoryx2
//! type name, looked up in ipc-types, so any topic of ours decodes field by field through its
//! schema without a match per type in the tool.

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use ipc_types::{schema_by_type_name, topics, Message, MessageVisitor, Qos, Schema, Topic};

use crate::{monotonic_ns, Ipc, IpcError};

/// Why a topic could not be found or opened.
#[derive(Debug, thiserror::Error)]
pub enum DiscoveryError {
    #[error("cannot list iceoryx2 services: {0}")]
    List(String),
    #[error("`{name}` is not a valid topic name: {why}")]
    BadName { name: String, why: String },
    #[error("cannot look up `{name}`: {why}")]
    Lookup { name: String, why: String },
    #[error("no topic `{name}` is running, and it is not one of the stack's ({known})")]
    NotRunning { name: String, known: String },
    #[error("topic `{name}` carries `{type_name}`, which this build of ipc-types does not know")]
    UnknownType { name: String, type_name: String },
    #[error("topic `{name}`: cannot open the running service: {why}")]
    Open { name: String, why: String },
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

/// A publish-subscribe service found in this stack's domain.
#[derive(Debug, Clone)]
pub struct TopicSummary {
    pub name: String,
    pub type_name: String,
    pub payload_size: usize,
    pub publishers: usize,
    pub subscribers: usize,
    /// Messages per second over the sampling window (None: not sampled, foreign type).
    pub rate_hz: Option<f64>,
}

/// Every publish-subscribe service under the domain of `ipc`, sorted by name.
pub fn discover(ipc: &Ipc) -> Result<Vec<TopicSummary>, DiscoveryError> {
    let mut found = Vec::new();
    ipc::Service::list(ipc.config(), |s| {
        let st = &s.static_details;
        if let iceoryx2::service::static_config::messaging_pattern::MessagingPattern::PublishSubscribe(_) =
            st.messaging_pattern()
        {
            let details = st.publish_subscribe().message_type_details();
            found.push(TopicSummary {
                name: st.name().as_str().to_string(),
                type_name: details.payload.type_name().to_string(),
                payload_size: details.payload.size(),
                publishers: 0,
                subscribers: 0,
                rate_hz: None,
            });
        }
        CallbackProgression::Continue
    })
    .map_err(|e| DiscoveryError::List(format!("{e:?}")))?;
    found.sort_by(|a, b| a.name.cmp(&b.name));
    for t in &mut found {
        if let Some(Ok((p, s))) =
            ipc_types::visit_type_name(&t.type_name, Counts { ipc, name: &t.name })
        {
            t.publishers = p;
            t.subscribers = s;
        }
    }
    Ok(found)
}

struct Counts<'a> {
    ipc: &'a Ipc,
    name: &'a str,
}

impl MessageVisitor for Counts<'_> {
    type Output = Result<(usize, usize), DiscoveryError>;
    fn visit<M: Message>(self) -> Self::Output {
        let open_error = |why: String| DiscoveryError::Open {
            name: self.name.to_string(),
            why,
        };
        let name = ServiceName::new(self.name).map_err(|e| open_error(format!("{e:?}")))?;
        let service = self
            .ipc
            .node()
            .service_builder(&name)
            .publish_subscribe::<M>()
            .open()
            .map_err(|e| open_error(format!("{e:?}")))?;
        let dc = service.dynamic_config();
        Ok((dc.number_of_publishers(), dc.number_of_subscribers()))
    }
}

/// A typed topic for a name found at run time. The stack's own topics keep their QoS and
/// may be opened before anyone publishes; others must exist and be of one of our types.
pub fn resolve(
    ipc: &Ipc,
    name: &str,
) -> Result<(&'static Schema, Qos, &'static str), DiscoveryError> {
    if let Some(info) = topics::by_name(name) {
        return Ok((info.schema, info.qos, info.name));
    }
    let service_name = ServiceName::new(name).map_err(|e| DiscoveryError::BadName {
        name: name.to_string(),
        why: format!("{e:?}"),
    })?;
    let details = ipc::Service::details(
        &service_name,
        ipc.config(),
        MessagingPattern::PublishSubscribe,
    )
    .map_err(|e| DiscoveryError::Lookup {
        name: name.to_string(),
        why: format!("{e:?}"),
    })?;
    let Some(details) = details else {
        let known: Vec<_> = topics::all().iter().map(|t| t.name).collect();
        return Err(DiscoveryError::NotRunning {
            name: name.to_string(),
            known: known.join(", "),
        });
    };
    let type_name = details
        .static_details
        .publish_subscribe()
        .message_type_details()
        .payload
        .type_name()
        .to_string();
    let schema = schema_by_type_name(&type_name).ok_or_else(|| DiscoveryError::UnknownType {
        name: name.to_string(),
        type_name: type_name.clone(),
    })?;
    // A tool resolves a handful of names per invocation: leaking each to get a 'static topic
    // is fine.
    Ok((
        schema,
        Qos::STREAM,
        Box::leak(name.to_string().into_boxed_str()),
    ))
}

/// Calls `visitor` with the Rust type and a typed [`Topic`] for `name`.
pub fn with_topic<V: TopicVisitor>(
    ipc: &Ipc,
    name: &str,
    visitor: V,
) -> Result<V::Output, DiscoveryError> {
    let (schema, qos, name) = resolve(ipc, name)?;
    struct Adapter<V> {
        visitor: V,
        name: &'static str,
        qos: Qos,
    }
    impl<V: TopicVisitor> MessageVisitor for Adapter<V> {
        type Output = V::Output;
        fn visit<M: Message>(self) -> V::Output {
            self.visitor.visit(Topic::<M>::new(self.name, self.qos))
        }
    }
    // resolve() only returns schemas of ipc-types' own list, each with its Rust type.
    ipc_types::visit_type_name(schema.type_name, Adapter { visitor, name, qos }).ok_or_else(|| {
        DiscoveryError::UnknownType {
            name: name.to_string(),
            type_name: schema.type_name.to_string(),
        }
    })
}

/// Like [`MessageVisitor`], handed a typed topic.
pub trait TopicVisitor {
    type Output;
    fn visit<M: Message>(self, topic: Topic<M>) -> Self::Output;
}

/// Counts messages on every known topic for `window` and fills `rate_hz`.
pub fn sample_rates(
    ipc: &Ipc,
    summaries: &mut [TopicSummary],
    window: Duration,
) -> Result<(), DiscoveryError> {
    type Counter = Box<dyn FnMut() -> Result<usize, IpcError>>;
    struct Open<'a>(&'a Ipc);
    impl TopicVisitor for Open<'_> {
        type Output = Result<Counter, IpcError>;
        fn visit<M: Message>(self, topic: Topic<M>) -> Self::Output {
            let mut sub = self.0.subscriber_with_buffer(&topic, usize::MAX)?;
            // History samples arrive when the connection is made, which may be late: count only
            // messages stamped after sampling began.
            let since = monotonic_ns();
            Ok(Box::new(move || {
                let mut n = 0;
                while let Some(m) = sub.try_recv()? {
                    n += usize::from(m.header().stamp_ns >= since);
                }
                Ok(n)
            }))
        }
    }
    let mut counters: Vec<(usize, Counter, usize)> = Vec::new();
    for (i, t) in summaries.iter().enumerate() {
        if schema_by_type_name(&t.type_name).is_some() {
            counters.push((i, with_topic(ipc, &t.name, Open(ipc))??, 0));
        }
    }
    let start = Instant::now();
    while start.elapsed() < window && ipc.keep_running() {
        ipc.sleep(Duration::from_millis(20));
        for (_, count, total) in counters.iter_mut() {
            *total += count()?;
        }
    }
    let secs = start.elapsed().as_secs_f64();
    for (i, _, total) in counters {
        summaries[i].rate_hz = Some(total as f64 / secs);
    }
    Ok(())
}
