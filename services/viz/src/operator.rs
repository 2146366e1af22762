//! The operator's hand on the leash, in simulation: what a Foxglove client publishes on the
//! view's client channels, turned into `operator/command`. Only served when the config
//! allows client publishing (`operator_leash`); the server refuses every client channel
//! otherwise, and `config/hardware.toml` never allows it.

use std::collections::VecDeque;
use std::sync::Mutex;

use ipc_types::{operator, OperatorCommand};
use serde_json::Value;

/// The client channels the view accepts.
pub mod topics {
    /// `{"side": "left"}` or `{"side": "right"}` (also `{"data": "left"}`, the shape of a
    /// Publish panel's std_msgs/String): the simulated person tugs now.
    pub const TUG: &str = "/operator/tug";
    /// A `geometry_msgs/Twist` as JSON (`{"linear": {"x": .., "y": ..}, "angular": {"z": ..}}`,
    /// what the Teleop panel sends): the planner follows it while it keeps coming.
    pub const CMD_VEL: &str = "/operator/cmd_vel";
}

/// The tug the operator's hand gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TugSettings {
    pub force_n: f64,
    pub duration_s: f64,
}

/// Why a client's message was refused (the view counts it on `system/health`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refused {
    #[error("{topic}: not a channel the view accepts ({})", accepted())]
    UnknownTopic { topic: String },
    #[error("{topic}: encoding `{encoding}`, only json is accepted")]
    Encoding { topic: String, encoding: String },
    #[error("{topic}: {why}")]
    Payload { topic: String, why: String },
}

fn accepted() -> String {
    format!("{}, {}", topics::TUG, topics::CMD_VEL)
}

/// One client message as the command it asks for.
pub fn command_from_client(
    topic: &str,
    encoding: &str,
    payload: &[u8],
    tug: TugSettings,
) -> Result<OperatorCommand, Refused> {
    if topic != topics::TUG && topic != topics::CMD_VEL {
        return Err(Refused::UnknownTopic {
            topic: topic.into(),
        });
    }
    if encoding != "json" {
        return Err(Refused::Encoding {
            topic: topic.into(),
            encoding: encoding.into(),
        });
    }
    let bad = |why: String| Refused::Payload {
        topic: topic.into(),
        why,
    };
    let v: Value = serde_json::from_slice(payload).map_err(|e| bad(format!("not JSON: {e}")))?;
    if topic == topics::TUG {
        let side = v
            .get("side")
            .or_else(|| v.get("data"))
            .and_then(Value::as_str)
            .ok_or_else(|| bad("no `side` (\"left\" or \"right\")".into()))?;
        let kind = match side.to_ascii_lowercase().as_str() {
            "left" => operator::TUG_LEFT,
            "right" => operator::TUG_RIGHT,
            other => return Err(bad(format!("`side` is `{other}`, not left or right"))),
        };
        return Ok(OperatorCommand {
            kind,
            tug_force_n: tug.force_n as f32,
            tug_duration_s: tug.duration_s as f32,
            ..Default::default()
        });
    }
    let number = |group: &str, axis: &str| -> Result<f32, Refused> {
        match v.get(group).and_then(|g| g.get(axis)) {
            None | Some(Value::Null) => Ok(0.0),
            Some(x) => x
                .as_f64()
                .filter(|x| x.is_finite() && x.abs() < 1e3)
                .map(|x| x as f32)
                .ok_or_else(|| bad(format!("`{group}.{axis}` is not a finite number"))),
        }
    };
    if v.get("linear").is_none() && v.get("angular").is_none() {
        return Err(bad(
            "no `linear` or `angular` (a geometry_msgs/Twist)".into()
        ));
    }
    Ok(OperatorCommand {
        kind: operator::VELOCITY,
        vx_m_s: number("linear", "x")?,
        vy_m_s: number("linear", "y")?,
        wz_rad_s: number("angular", "z")?,
        ..Default::default()
    })
}

/// Commands from the server's threads to the process's loop, which owns the publisher.
/// Bounded: a client that floods it loses its oldest commands, counted.
#[derive(Debug, Default)]
pub struct Inbox {
    queue: Mutex<(VecDeque<Result<OperatorCommand, Refused>>, usize)>,
}

/// What the inbox holds at most.
pub const INBOX_CAPACITY: usize = 64;

impl Inbox {
    pub fn push(&self, item: Result<OperatorCommand, Refused>) {
        let mut guard = self.queue.lock().unwrap_or_else(|e| e.into_inner());
        let (q, dropped) = &mut *guard;
        if q.len() >= INBOX_CAPACITY {
            q.pop_front();
            *dropped += 1;
        }
        q.push_back(item);
    }

    /// Everything waiting, oldest first; a flood's losses first of all, as one refusal.
    pub fn drain(&self) -> Vec<Result<OperatorCommand, Refused>> {
        let mut guard = self.queue.lock().unwrap_or_else(|e| e.into_inner());
        let (q, dropped) = &mut *guard;
        let mut out = Vec::with_capacity(q.len() + 1);
        if *dropped > 0 {
            out.push(Err(Refused::Payload {
                topic: "operator".into(),
                why: format!("{dropped} commands dropped: more than {INBOX_CAPACITY} were waiting"),
            }));
            *dropped = 0;
        }
        out.extend(q.drain(..));
        out
    }
}
