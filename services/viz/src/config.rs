//! `config/viz.toml`.

use std::path::PathBuf;

use ipc_runtime::config::{check_range, Invalid, Validate};
use serde::Deserialize;

/// What the live view serves, and where.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VizConfig {
    /// The WebSocket server's address. 127.0.0.1 keeps the view on this machine; give the
    /// robot's address (or 0.0.0.0) to watch it from a laptop on the same network.
    #[serde(default = "default_host")]
    pub host: String,
    #[serde(default = "default_port")]
    pub port: u16,
    /// The map_server map the stack localises on (sent once to each client that subscribes).
    pub map: PathBuf,
    /// Its decision points (default: NAME.decisions.yaml beside the map).
    #[serde(default)]
    pub decisions: Option<PathBuf>,
    /// The robot description: the leg links' frames and the body drawn from the joint angles.
    pub urdf: PathBuf,
    /// The lidar on the body: x, y (m), yaw (rad), as localisation has it.
    pub laser_pose: [f64; 3],
    /// The tug detector's least peak (`[tug] min_peak` of config/intent.toml), drawn beside
    /// the lateral force estimate so that a person sees how near a swing came to a tug.
    pub tug_min_peak: f64,
    /// How often the robot's frames and body go out (LowState arrives at 500 Hz).
    #[serde(default = "default_frames_rate_hz")]
    pub frames_rate_hz: f64,
    /// The operator's hand on the leash, in simulation: clients may publish on
    /// /operator/tug (the simulated person tugs) and /operator/cmd_vel (manual velocity).
    /// Off by default; `viz --operator-leash` turns it on (config/sim.toml does). Never on
    /// the robot: config/hardware.toml does not, and a client could steer it.
    #[serde(default)]
    pub operator_leash: bool,
    /// The operator's tug: force on the handle (N) and how long (s), as the scenarios' tugs.
    #[serde(default = "default_operator_tug_force_n")]
    pub operator_tug_force_n: f64,
    #[serde(default = "default_operator_tug_duration_s")]
    pub operator_tug_duration_s: f64,
}

fn default_operator_tug_force_n() -> f64 {
    45.0
}

fn default_operator_tug_duration_s() -> f64 {
    0.4
}

fn default_host() -> String {
    "127.0.0.1".into()
}

fn default_port() -> u16 {
    8765
}

fn default_frames_rate_hz() -> f64 {
    30.0
}

impl Validate for VizConfig {
    fn validate(&self, problems: &mut Vec<Invalid>) {
        if self.host.parse::<std::net::IpAddr>().is_err() {
            problems.push(Invalid::new(
                "host",
                format!("`{}` is not an IP address", self.host),
            ));
        }
        check_range(problems, "frames_rate_hz", self.frames_rate_hz, 1.0, 500.0);
        check_range(problems, "tug_min_peak", self.tug_min_peak, 0.0, 100.0);
        check_range(
            problems,
            "operator_tug_force_n",
            self.operator_tug_force_n,
            1.0,
            500.0,
        );
        check_range(
            problems,
            "operator_tug_duration_s",
            self.operator_tug_duration_s,
            0.05,
            10.0,
        );
        for (i, v) in self.laser_pose.iter().enumerate() {
            if !v.is_finite() {
                problems.push(Invalid::new(format!("laser_pose[{i}]"), "must be finite"));
            }
        }
    }
}
