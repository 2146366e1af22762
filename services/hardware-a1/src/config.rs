//! `hardware-a1`'s configuration.

use std::net::SocketAddr;
use std::path::PathBuf;

use ipc_runtime::config::{Invalid, Validate};
use serde::Deserialize;

use crate::safety::SafetyConfig;

/// Overrides `robot_addr`, so that an unchanged stack config can run against a robot double.
pub const ROBOT_ADDR_ENV: &str = "SEEING_EYE_A1_ROBOT_ADDR";
/// Overrides `local_addr`.
pub const LOCAL_ADDR_ENV: &str = "SEEING_EYE_A1_LOCAL_ADDR";

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HardwareConfig {
    /// The robot's low-level UDP endpoint (the SDK's default 192.168.123.10:8007).
    #[serde(default = "robot_addr")]
    pub robot_addr: SocketAddr,
    /// Where we listen (the SDK's default local port 8080).
    #[serde(default = "local_addr")]
    pub local_addr: SocketAddr,
    #[serde(default = "rate")]
    pub rate_hz: f64,
    /// For joint limits, efforts and the standing pose.
    #[serde(default = "urdf")]
    pub robot_urdf: PathBuf,
    #[serde(default = "one")]
    pub foot_force_scale: f32,
    #[serde(default)]
    pub safety: SafetyConfig,
    #[serde(default)]
    pub lidar: LidarSource,
}

/// Where `robot/lidar_scan` comes from on the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub enum LidarSource {
    /// Another process (a lidar driver, `replay`) publishes `robot/lidar_scan` itself.
    #[default]
    ExternalTopic,
    /// No lidar on this robot.
    None,
}

fn robot_addr() -> SocketAddr {
    "192.168.123.10:8007".parse().expect("valid address")
}
fn local_addr() -> SocketAddr {
    "0.0.0.0:8080".parse().expect("valid address")
}
fn rate() -> f64 {
    500.0
}
fn urdf() -> PathBuf {
    "config/robots/a1.urdf".into()
}
fn one() -> f32 {
    1.0
}

impl Validate for HardwareConfig {
    fn validate(&self, p: &mut Vec<Invalid>) {
        ipc_runtime::config::check_range(p, "rate_hz", self.rate_hz, 50.0, 1000.0);
        if !(self.foot_force_scale.is_finite() && self.foot_force_scale > 0.0) {
            p.push(Invalid::new(
                "foot_force_scale",
                "must be a positive number",
            ));
        }
        ipc_runtime::config::validate_table(p, "safety", &self.safety);
    }
}

impl HardwareConfig {
    /// Applies the address overrides from the environment.
    pub fn apply_env(&mut self) -> Result<(), String> {
        for (var, slot) in [
            (ROBOT_ADDR_ENV, &mut self.robot_addr),
            (LOCAL_ADDR_ENV, &mut self.local_addr),
        ] {
            if let Ok(v) = std::env::var(var) {
                *slot = v.parse().map_err(|e| format!("{var}={v}: {e}"))?;
            }
        }
        Ok(())
    }
}
