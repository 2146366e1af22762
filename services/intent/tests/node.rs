//! The intent process's node without a map: tugs logged as the detector reports them,
//! non-finite estimates refused before they reach the detector.

use intent::node::{IntentNode, TugMonitor};
use intent::TugDetectorConfig;
use ipc_types::{tug, ForceEstimate};

fn estimate(k: u64, lateral: f32) -> ForceEstimate {
    let mut f = ForceEstimate {
        value: [0.0, lateral, 0.0],
        valid: 1,
        ..Default::default()
    };
    f.header.seq = k;
    f.header.stamp_ns = k * 20_000_000;
    f
}

#[test]
fn without_a_map_a_tug_is_reported_as_the_detector_saw_it() {
    let mut node = IntentNode::new(TugMonitor::new(TugDetectorConfig::default()), None);
    let mut reports = Vec::new();
    // 6 s at 50 Hz: quiet, a leftward bump of a second at 3 s, quiet again.
    for k in 0..300u64 {
        let t = k as f64 * 0.02;
        let v = if (3.0..3.6).contains(&t) { 0.6 } else { 0.0 };
        if let Some(r) = node.on_force(&estimate(k, v)).unwrap() {
            reports.push(r);
        }
    }
    assert_eq!(reports.len(), 1, "{reports:?}");
    assert_eq!(reports[0].event.side, tug::LEFT);
    assert!(reports[0].refusal.is_none());
    assert!(node.take_goals().is_empty() && node.take_late_refusals().is_empty());
}

#[test]
fn a_non_finite_estimate_is_refused() {
    let mut node = IntentNode::new(TugMonitor::new(TugDetectorConfig::default()), None);
    assert!(node.on_force(&estimate(0, f32::NAN)).is_err());
    assert!(node.on_force(&estimate(1, 0.0)).is_ok());
}
