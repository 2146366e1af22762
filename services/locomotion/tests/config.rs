//! config/locomotion.toml and what a bad one gets.

use std::path::Path;

use ipc_runtime::config::{parse, ConfigError};
use locomotion::config::LocomotionConfig;

#[test]
fn the_shipped_file_lists_the_defaults() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/locomotion.toml");
    let cfg: LocomotionConfig = ipc_runtime::config::load(&path).unwrap();
    assert_eq!(cfg, LocomotionConfig::default());
}

#[test]
fn a_partial_table_keeps_the_other_defaults() {
    let cfg: LocomotionConfig = parse(
        Path::new("l.toml"),
        "[tracking_trim]\nyaw_gain_per_s = 1.0\nlinear_band_m_s = inf\n",
    )
    .unwrap();
    let d = LocomotionConfig::default().tracking_trim;
    assert_eq!(cfg.tracking_trim.yaw_gain_per_s, 1.0);
    assert!(cfg.tracking_trim.linear_band_m_s.is_infinite());
    assert_eq!(cfg.tracking_trim.linear_gain_per_s, d.linear_gain_per_s);
}

#[test]
fn bad_values_and_unknown_keys_name_the_file_and_the_key() {
    let err = parse::<LocomotionConfig>(
        Path::new("cfg/l.toml"),
        "[tracking_trim]\nyaw_gain_per_s = -1.0\nyaw_band_rad_s = nan\n",
    )
    .unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, ConfigError::Invalid { .. }), "{err:?}");
    assert!(msg.starts_with("cfg/l.toml"), "{msg}");
    assert!(msg.contains("tracking_trim.yaw_gain_per_s"), "{msg}");
    assert!(msg.contains("tracking_trim.yaw_band_rad_s"), "{msg}");
    let err = parse::<LocomotionConfig>(Path::new("cfg/l.toml"), "[tracking_trim]\ngain = 1.0\n")
        .unwrap_err();
    assert!(
        matches!(err, ConfigError::Parse { line: Some(2), .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("gain"), "{err}");
}
