//! Decoding and printing for the command-line tools `tail` and `publish`. Finding the
//! running topics is `ipc_runtime::discovery`'s (the recorder uses it too).

use ipc_types::Schema;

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
