//! The detector on constructed signals whose answer is known by construction.

use intent::peakdet::peakdet;
use intent::tug::{detect_all, Side, TugDetectorConfig};

/// A smooth bump of `height` centred on sample `at`, about 0.3 s wide at 50 Hz.
fn bump(n: usize, at: usize, height: f32) -> Vec<f32> {
    (0..n)
        .map(|i| {
            let d = (i as f32 - at as f32) / 5.0;
            height * (-d * d).exp()
        })
        .collect()
}

/// Deterministic noise uniform in +-amplitude.
fn noise(n: usize, amplitude: f32, seed: u64) -> Vec<f32> {
    let mut s = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 11) as f32 / (1u64 << 53) as f32 * 2.0 - 1.0) * amplitude
        })
        .collect()
}

fn add(a: &[f32], b: &[f32]) -> Vec<f32> {
    a.iter().zip(b).map(|(x, y)| x + y).collect()
}

#[test]
fn a_clean_positive_peak_is_one_left_tug_at_its_sample() {
    let s = bump(400, 230, 0.6);
    let tugs = detect_all(&s, TugDetectorConfig::default());
    assert_eq!(tugs.len(), 1, "{tugs:?}");
    assert_eq!(tugs[0].side, Side::Left);
    assert_eq!(tugs[0].sample, 230);
    assert!((tugs[0].peak - 0.6).abs() < 1e-6);
}

#[test]
fn a_clean_negative_peak_is_a_right_tug() {
    let s = bump(400, 180, -0.4);
    let tugs = detect_all(&s, TugDetectorConfig::default());
    assert_eq!(tugs.len(), 1, "{tugs:?}");
    assert_eq!(tugs[0].side, Side::Right);
    assert_eq!(tugs[0].sample, 180);
}

#[test]
fn noise_below_delta_gives_no_tug() {
    // Peak to peak 0.2 < delta 0.25: no swing can confirm an extremum.
    for seed in 1..20 {
        let s = noise(2000, 0.1, seed);
        assert!(detect_all(&s, TugDetectorConfig::default()).is_empty());
    }
}

#[test]
fn a_peak_rising_out_of_noise_is_still_found() {
    let s = add(&bump(600, 300, -0.5), &noise(600, 0.08, 3));
    let tugs = detect_all(&s, TugDetectorConfig::default());
    assert_eq!(tugs.len(), 1, "{tugs:?}");
    assert_eq!(tugs[0].side, Side::Right);
    assert!(tugs[0].sample.abs_diff(300) <= 3, "{tugs:?}");
}

#[test]
fn the_first_extremum_is_discarded() {
    // The window starts on a maximum that decays: peakdet confirms it first and drops it.
    let s: Vec<f32> = (0..100).map(|i| 0.8 * (-(i as f32) / 10.0).exp()).collect();
    let p = peakdet(&s, 0.25, 1);
    assert!(p.maxima.is_empty() && p.minima.is_empty(), "{p:?}");
    // With a real peak later, only that one stays.
    let mut s2 = s.clone();
    s2.extend(bump(100, 50, 0.5));
    let p = peakdet(&s2, 0.25, 1);
    assert_eq!(p.maxima.len(), 1, "{p:?}");
    assert_eq!(p.maxima[0].index, 150);
}

#[test]
fn both_signs_in_order() {
    let s = add(&bump(700, 150, 0.5), &bump(700, 450, -0.5));
    let tugs = detect_all(&s, TugDetectorConfig::default());
    let sides: Vec<Side> = tugs.iter().map(|t| t.side).collect();
    assert_eq!(sides, vec![Side::Left, Side::Right], "{tugs:?}");
    assert_eq!((tugs[0].sample, tugs[1].sample), (150, 450));
}

#[test]
fn peakdet_alternates_on_a_sine() {
    // Period 40 samples, amplitude 1: maxima at 10 + 40k, minima at 30 + 40k; the first
    // extremum found (the minimum the rise from 0 confirms at index 0) is dropped.
    let s: Vec<f32> = (0..300)
        .map(|i| (i as f32 * std::f32::consts::TAU / 40.0).sin())
        .collect();
    let p = peakdet(&s, 0.5, 1);
    let max_at: Vec<usize> = p.maxima.iter().map(|m| m.index).collect();
    let min_at: Vec<usize> = p.minima.iter().map(|m| m.index).collect();
    assert_eq!(max_at, (0..8).map(|k| 10 + 40 * k).collect::<Vec<_>>());
    assert_eq!(min_at, (0..7).map(|k| 30 + 40 * k).collect::<Vec<_>>());
}

#[test]
fn a_peak_outside_the_recent_samples_is_not_a_tug() {
    // Queries only every 100 samples with recent = 10: a peak confirmed between queries is
    // older than the recent part by the next one.
    let cfg = TugDetectorConfig {
        every: 100,
        recent: 10,
        ..TugDetectorConfig::default()
    };
    let s = bump(400, 130, 0.6);
    assert!(detect_all(&s, cfg).is_empty());
    // The same peak with the paper's numbers is found.
    assert_eq!(detect_all(&s, TugDetectorConfig::default()).len(), 1);
}

#[test]
fn bad_configs_are_refused() {
    use ipc_runtime::config::check;
    assert!(check(&TugDetectorConfig::default()).is_ok());
    let e = check(&TugDetectorConfig::with_delta(0.0)).unwrap_err();
    assert!(e.starts_with("delta:"), "{e}");
    let cfg = TugDetectorConfig {
        recent: 300,
        ..TugDetectorConfig::default()
    };
    assert!(check(&cfg).unwrap_err().contains("recent"));
}

#[test]
fn the_refractory_period_drops_the_rebound_after_a_tug() {
    // A LEFT tug and the opposite swing 0.5 s later (the robot recovering), then a real RIGHT
    // tug 3 s later.
    let s = add(
        &add(&bump(700, 150, 0.6), &bump(700, 175, -0.4)),
        &bump(700, 330, -0.5),
    );
    let paper = detect_all(&s, TugDetectorConfig::default());
    let sides: Vec<Side> = paper.iter().map(|t| t.side).collect();
    assert_eq!(
        sides,
        vec![Side::Left, Side::Right, Side::Right],
        "{paper:?}"
    );
    let cfg = TugDetectorConfig {
        refractory: 50,
        ..TugDetectorConfig::default()
    };
    let ours = detect_all(&s, cfg);
    let got: Vec<(Side, u64)> = ours.iter().map(|t| (t.side, t.sample)).collect();
    assert_eq!(got, vec![(Side::Left, 150), (Side::Right, 330)], "{ours:?}");
}

#[test]
fn a_swing_with_a_small_peak_is_not_a_tug_with_min_peak() {
    // A swing from +0.3 down to -0.25 and back up to +0.2 (0.45: more than delta 0.4), as the
    // leash's pull gives when the robot turns, then a tug peaking at 0.6 two seconds later.
    let s = add(
        &add(
            &add(&bump(500, 50, 0.3), &bump(500, 100, -0.25)),
            &bump(500, 125, 0.2),
        ),
        &bump(500, 250, 0.6),
    );
    let swing_only = TugDetectorConfig::with_delta(0.4);
    let sides: Vec<(Side, f32)> = detect_all(&s, swing_only)
        .iter()
        .map(|t| (t.side, t.peak))
        .collect();
    assert!(
        sides
            .iter()
            .any(|(side, p)| *side == Side::Right && p.abs() < 0.3),
        "the swing is a tug by delta alone: {sides:?}"
    );
    let gated = TugDetectorConfig {
        min_peak: 0.35,
        ..swing_only
    };
    let tugs = detect_all(&s, gated);
    assert_eq!(tugs.len(), 1, "{tugs:?}");
    assert_eq!(tugs[0].side, Side::Left);
    assert!(tugs[0].peak > 0.5);
    assert!(ipc_runtime::config::check(&TugDetectorConfig {
        min_peak: -1.0,
        ..TugDetectorConfig::default()
    })
    .unwrap_err()
    .contains("min_peak"));
}

#[test]
fn with_first_peak_a_rebound_larger_than_the_tug_does_not_name_the_side() {
    // Measured on the demo's walks: a RIGHT tug at the handle peaks at -0.56 and the
    // recovery swings to +0.75 half a second later, both new at the same query.
    let s = add(&bump(400, 201, -0.56), &bump(400, 216, 0.75));
    let base = TugDetectorConfig {
        delta: 0.4,
        refractory: 50,
        min_peak: 0.3,
        ..TugDetectorConfig::default()
    };
    let strongest: Vec<Side> = detect_all(&s, base).iter().map(|t| t.side).collect();
    assert_eq!(
        strongest.first(),
        Some(&Side::Left),
        "the strongest peak is the rebound: {strongest:?}"
    );
    let first = detect_all(
        &s,
        TugDetectorConfig {
            first_peak: true,
            ..base
        },
    );
    let got: Vec<(Side, u64)> = first.iter().map(|t| (t.side, t.sample)).collect();
    assert_eq!(got.first().map(|g| g.0), Some(Side::Right), "{first:?}");
    assert!(
        got.iter().skip(1).all(|g| g.1 > 260),
        "the rebound is not a tug: {first:?}"
    );
}

#[test]
fn judged_from_the_median_a_standing_offset_makes_no_tug_and_hides_none() {
    // The realistic robot's walking estimate sits about 0.1 to the right: with noise of
    // +-0.25 its troughs pass a 0.35 least peak; a 0.42 LEFT tug on it peaks near 0.3 and
    // falls under it.
    let n = 1000;
    let offset = vec![-0.12f32; n];
    let s = add(&add(&offset, &noise(n, 0.25, 3)), &bump(n, 600, 0.42));
    let plain = TugDetectorConfig {
        delta: 0.3,
        min_peak: 0.35,
        refractory: 100,
        first_peak: true,
        ..TugDetectorConfig::default()
    };
    let sides = |c: TugDetectorConfig| -> Vec<(Side, u64)> {
        detect_all(&s, c)
            .iter()
            .map(|t| (t.side, t.sample))
            .collect()
    };
    let before = sides(plain);
    assert!(
        before.iter().any(|t| t.0 == Side::Right),
        "the offset's troughs read as RIGHT tugs: {before:?}"
    );
    assert!(
        !before.iter().any(|t| t.0 == Side::Left),
        "the offset keeps the LEFT tug under the least peak: {before:?}"
    );
    let after = sides(TugDetectorConfig {
        subtract_median: true,
        ..plain
    });
    assert_eq!(after.len(), 1, "{after:?}");
    assert_eq!(after[0].0, Side::Left);
    assert!(after[0].1.abs_diff(600) <= 3, "{after:?}");
}

mod monitor {
    use intent::node::TugMonitor;
    use intent::tug::TugDetectorConfig;
    use ipc_types::ForceEstimate;

    fn estimate(value: f32, stamp_ns: u64, valid: bool) -> ForceEstimate {
        let mut f = ForceEstimate {
            value: [0.0, value, 0.0],
            valid: u8::from(valid),
            ..Default::default()
        };
        f.header.stamp_ns = stamp_ns;
        f
    }

    /// A signal at zero that rises to `before` in its last 0.2 s before the break and is at
    /// `after` for 4 s after it, every 20 ms; `between` says what the break is (nothing,
    /// invalid estimates, a silence).
    fn tugs_across(before: f32, after: f32, between: &str) -> (usize, u64) {
        let mut m = TugMonitor::new(TugDetectorConfig::default());
        let mut t = 0u64;
        let mut tugs = 0;
        let mut feed = |m: &mut TugMonitor, v: f32, t: u64, valid: bool| {
            tugs += usize::from(m.on_force(&estimate(v, t, valid)).is_some());
        };
        for k in 0..100 {
            let v = before * (k as f32 - 89.0).clamp(0.0, 10.0) / 10.0;
            feed(&mut m, v, t, true);
            t += 20_000_000;
        }
        match between {
            "invalid" => {
                for _ in 0..25 {
                    feed(&mut m, 0.0, t, false);
                    t += 20_000_000;
                }
            }
            "silence" => t += 1_500_000_000,
            _ => {}
        }
        for _ in 0..200 {
            feed(&mut m, after, t, true);
            t += 20_000_000;
        }
        (tugs, m.restarts)
    }

    /// The values before and after a restart are not one signal: joined, a rise cut off by
    /// the break and the level after it read as a peak.
    #[test]
    fn a_restart_of_the_estimate_does_not_join_the_values_on_either_side() {
        let (joined, _) = tugs_across(0.6, 0.0, "");
        assert_eq!(
            joined, 1,
            "a rise to 0.6 and back is a LEFT peak when the signal is one"
        );
        for between in ["invalid", "silence"] {
            let (tugs, restarts) = tugs_across(0.6, 0.0, between);
            assert_eq!((tugs, restarts), (0, 1), "across {between}");
        }
    }
}
