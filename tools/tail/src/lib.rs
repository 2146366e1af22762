//! Topic discovery and decoding for the command-line tools `tail` and `publish`.
//!
//! Topics are found at run time from iceoryx2's service list; a topic's message type comes
//! from its iceoryx2 type name, looked up in ipc-types, so any topic of ours decodes field by
//! field through its schema without a match per type here.

use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::prelude::*;
use ipc_runtime::Ipc;
use ipc_types::{schema_by_type_name, topics, Message, MessageVisitor, Qos, Schema, Topic};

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
pub fn discover(ipc: &Ipc) -> Result<Vec<TopicSummary>> {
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
    .map_err(|e| anyhow!("cannot list iceoryx2 services: {e:?}"))?;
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
    type Output = Result<(usize, usize)>;
    fn visit<M: Message>(self) -> Self::Output {
        let name = ServiceName::new(self.name).map_err(|e| anyhow!("{e:?}"))?;
        let service = self
            .ipc
            .node()
            .service_builder(&name)
            .publish_subscribe::<M>()
            .open()?;
        let dc = service.dynamic_config();
        Ok((dc.number_of_publishers(), dc.number_of_subscribers()))
    }
}

/// A typed topic for a name found at run time. The stack's own topics keep their QoS and
/// may be opened before anyone publishes; others must exist and be of one of our types.
pub fn resolve(ipc: &Ipc, name: &str) -> Result<(&'static Schema, Qos, &'static str)> {
    if let Some(info) = topics::by_name(name) {
        return Ok((info.schema, info.qos, info.name));
    }
    let details = ipc::Service::details(
        &ServiceName::new(name)
            .map_err(|e| anyhow!("`{name}` is not a valid topic name: {e:?}"))?,
        ipc.config(),
        MessagingPattern::PublishSubscribe,
    )
    .map_err(|e| anyhow!("cannot look up `{name}`: {e:?}"))?;
    let Some(details) = details else {
        let known: Vec<_> = topics::all().iter().map(|t| t.name).collect();
        bail!(
            "no topic `{name}` is running, and it is not one of the stack's ({})",
            known.join(", ")
        );
    };
    let type_name = details
        .static_details
        .publish_subscribe()
        .message_type_details()
        .payload
        .type_name()
        .to_string();
    let schema = schema_by_type_name(&type_name).with_context(|| {
        format!("topic `{name}` carries `{type_name}`, which this build of ipc-types does not know")
    })?;
    // A tool runs once per invocation: leaking the name to get a 'static topic is fine.
    Ok((
        schema,
        Qos::STREAM,
        Box::leak(name.to_string().into_boxed_str()),
    ))
}

/// Calls `visitor` with the Rust type and a typed [`Topic`] for `name`.
pub fn with_topic<V: TopicVisitor>(ipc: &Ipc, name: &str, visitor: V) -> Result<V::Output> {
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
    ipc_types::visit_type_name(schema.type_name, Adapter { visitor, name, qos })
        .ok_or_else(|| anyhow!("no Rust type for {}", schema.type_name))
}

/// Like [`MessageVisitor`], handed a typed topic.
pub trait TopicVisitor {
    type Output;
    fn visit<M: Message>(self, topic: Topic<M>) -> Self::Output;
}

/// Counts messages on every known topic for `window` and fills `rate_hz`.
pub fn sample_rates(ipc: &Ipc, summaries: &mut [TopicSummary], window: Duration) -> Result<()> {
    struct Open<'a>(&'a Ipc);
    impl TopicVisitor for Open<'_> {
        type Output = Result<Box<dyn FnMut() -> Result<usize>>>;
        fn visit<M: Message>(self, topic: Topic<M>) -> Self::Output {
            let mut sub = self.0.subscriber_with_buffer(&topic, usize::MAX)?;
            // History samples arrive when the connection is made, which may be late: count only
            // messages stamped after sampling began.
            let since = ipc_runtime::monotonic_ns();
            Ok(Box::new(move || {
                let mut n = 0;
                while let Some(m) = sub.try_recv()? {
                    n += usize::from(m.header().stamp_ns >= since);
                }
                Ok(n)
            }))
        }
    }
    type Counter = Box<dyn FnMut() -> Result<usize>>;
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

/// Renders a decoded message as indented `field [unit]: value` lines.
pub fn render_text(schema: &Schema, value: &serde_json::Value, indent: usize, out: &mut String) {
    for f in schema.fields {
        let v = &value[f.name];
        let pad = " ".repeat(indent);
        match f.kind {
            ipc_types::schema::FieldKind::Struct(inner) if !f.is_array => {
                out.push_str(&format!("{pad}{}:\n", f.name));
                render_text(inner, v, indent + 2, out);
            }
            _ => {
                let unit = if f.unit.is_empty() {
                    String::new()
                } else {
                    format!(" [{}]", f.unit)
                };
                out.push_str(&format!("{pad}{}{unit}: {}\n", f.name, compact(v)));
            }
        }
    }
}

fn compact(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Number(n) if n.is_f64() => {
            format!("{:.4}", n.as_f64().unwrap_or(f64::NAN))
        }
        serde_json::Value::Array(items) => {
            format!(
                "[{}]",
                items.iter().map(compact).collect::<Vec<_>>().join(", ")
            )
        }
        other => other.to_string(),
    }
}

/// The p-th percentile (0..=100) of sorted values, nearest rank.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// A node name for a tool instance: the supervisor's name for it, else `tool-pid`.
pub fn node_name(tool: &str) -> String {
    std::env::var("SEEING_EYE_NODE_NAME")
        .unwrap_or_else(|_| format!("{tool}-{}", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::Layout;

    #[test]
    fn percentile_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 50.0), 50.0);
        assert_eq!(percentile(&v, 99.0), 99.0);
        assert_eq!(percentile(&v, 100.0), 100.0);
        assert_eq!(percentile(&[3.0], 99.0), 3.0);
        assert!(percentile(&[], 50.0).is_nan());
    }

    #[test]
    fn text_rendering_shows_units_and_nesting() {
        let mut c = ipc_types::VelocityCommand {
            vx_m_s: 0.5,
            ..Default::default()
        };
        c.header.seq = 3;
        let v = ipc_types::VelocityCommand::SCHEMA
            .decode(c.as_bytes())
            .unwrap();
        let mut out = String::new();
        render_text(ipc_types::VelocityCommand::SCHEMA, &v, 0, &mut out);
        assert!(out.contains("header:\n  stamp_ns [ns]: 0\n"), "{out}");
        assert!(out.contains("  seq: 3\n"), "{out}");
        assert!(out.contains("vx_m_s [m/s]: 0.5000\n"), "{out}");
    }
}
