//! The intent process's node without a map: tugs logged as the detector reports them,
//! non-finite estimates refused before they reach the detector.

use intent::node::{IntentNode, TugMonitor};
use intent::TugDetectorConfig;
use ipc_types::{tug, ForceEstimate};

fn estimate(k: u64, lateral: f32) -> ForceEstimate {
    let mut f = ForceEstimate {
        value: [0.0, lateral, 0.0],
        valid: 1,
        command_steady: 1,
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

fn estimate_xy(k: u64, forward: f32, lateral: f32) -> ForceEstimate {
    let mut f = estimate(k, lateral);
    f.value[0] = forward;
    f
}

/// A handler who pulls back while the robot turns swings the lateral estimate too, enough
/// for the tug detector: the pull is a stop, and the swing is not taken for a turn.
#[test]
fn a_pull_back_while_turning_is_a_stop_not_a_turn() {
    let config = intent::CueDetectorConfig {
        lateral_ratio: 0.7,
        stop_below: 0.25,
        ..Default::default()
    };
    let run = |lateral: f32| {
        let mut node =
            IntentNode::new(TugMonitor::new(TugDetectorConfig::default()), None).with_cues(config);
        let (mut turns, mut vetoed, mut cues) = (0, 0, Vec::new());
        for k in 0..400u64 {
            let t = k as f64 * 0.02;
            let (fx, fy) = if (5.0..5.5).contains(&t) {
                (-0.5, lateral)
            } else {
                (-0.1, 0.0)
            };
            if let Some(r) = node.on_force(&estimate_xy(k, fx, fy)).unwrap() {
                if r.vetoed_by_cue {
                    vetoed += 1;
                } else {
                    turns += 1;
                }
            }
            cues.extend(node.take_cues().into_iter().map(|c| c.cue));
        }
        (turns, vetoed, cues)
    };
    // Back 0.4 from the walk's level, sideways 0.27: a stop; the lateral swing past the tug
    // detector's delta is vetoed.
    let (turns, vetoed, cues) = run(0.27);
    assert_eq!(cues, [ipc_types::cue::STOP]);
    assert_eq!((turns, vetoed), (0, 1));
    // More sideways than back: a turn, and no cue.
    let (turns, vetoed, cues) = run(0.6);
    assert!(cues.is_empty(), "{cues:?}");
    assert_eq!((turns, vetoed), (1, 0));
}

/// A turn's tug swings the forward estimate back as far as a gentle pull: a slow waits a
/// second and gives way to a tug found in it, which is taken for the turn.
#[test]
fn a_slow_gives_way_to_a_tug_found_near_it() {
    let run = |tug: bool| {
        let mut node = IntentNode::new(TugMonitor::new(TugDetectorConfig::default()), None);
        let (mut turns, mut cues) = (0, Vec::new());
        for k in 0..500u64 {
            let t = k as f64 * 0.02;
            // Back 0.25 from the walk's level for half a second: past slow_below (0.15), short
            // of stop_below (0.35).
            let fx = if (5.0..5.5).contains(&t) { -0.35 } else { -0.1 };
            let fy = if tug && (5.6..6.2).contains(&t) {
                0.6
            } else {
                0.0
            };
            if let Some(r) = node.on_force(&estimate_xy(k, fx, fy)).unwrap() {
                assert!(!r.vetoed_by_cue, "a slow must not veto a turn");
                turns += 1;
            }
            cues.extend(node.take_cues().into_iter().map(|c| (k, c.cue)));
        }
        (turns, cues, node.slows_dropped_for_tugs)
    };
    let (turns, cues, dropped) = run(false);
    assert_eq!(turns, 0);
    assert_eq!(cues.len(), 1, "{cues:?}");
    assert_eq!(cues[0].1, ipc_types::cue::SLOW);
    // Acted on a second after the pull ended (sample 275), not before.
    assert!((325..=335).contains(&cues[0].0), "{cues:?}");
    assert_eq!(dropped, 0);
    let (turns, cues, dropped) = run(true);
    assert_eq!(turns, 1);
    assert!(cues.is_empty(), "{cues:?}");
    assert_eq!(dropped, 1);
}

/// While the velocity command changes, the trunk's own acceleration swings the forward
/// estimate as a pull would: no cue is taken then.
#[test]
fn no_cue_is_taken_while_the_command_changes() {
    let run = |steady: u8| {
        let mut node = IntentNode::new(TugMonitor::new(TugDetectorConfig::default()), None);
        let mut cues = Vec::new();
        for k in 0..400u64 {
            let t = k as f64 * 0.02;
            let fx = if (5.0..5.3).contains(&t) { -0.6 } else { -0.1 };
            let mut f = estimate_xy(k, fx, 0.0);
            if (4.9..5.5).contains(&t) {
                f.command_steady = steady;
            }
            node.on_force(&f).unwrap();
            cues.extend(node.take_cues().into_iter().map(|c| c.cue));
        }
        cues
    };
    assert_eq!(run(1), [ipc_types::cue::STOP]);
    assert!(run(0).is_empty());
}
