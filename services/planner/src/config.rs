//! `config/planner.toml`.

use std::path::PathBuf;

use ipc_runtime::config::{check_range, Invalid, Validate};
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerConfig {
    /// The map_server YAML planned on.
    pub map: PathBuf,
    /// Planning cycles per second.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Lidar pose on the body (x, y, yaw), as localisation has it.
    #[serde(default = "default_laser_pose")]
    pub laser_pose: [f64; 3],
    /// Without a scan this recent the planner stops: it cannot see what is in the way.
    #[serde(default = "default_scan_timeout")]
    pub scan_timeout_ms: f64,
    #[serde(default)]
    pub limits: Limits,
    #[serde(default)]
    pub dwa: DwaConfig,
    #[serde(default)]
    pub footprint: Footprint,
    #[serde(default)]
    pub global: GlobalConfig,
}

fn default_rate() -> f64 {
    20.0
}
fn default_scan_timeout() -> f64 {
    500.0
}
fn default_laser_pose() -> [f64; 3] {
    [0.1, 0.0, 0.0]
}

/// What the base may be asked for. The forward limit is for a person walking behind on a leash.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    pub vx_min_m_s: f64,
    pub vx_max_m_s: f64,
    pub vy_max_m_s: f64,
    pub wz_max_rad_s: f64,
    pub accel_x_m_s2: f64,
    pub accel_y_m_s2: f64,
    pub accel_wz_rad_s2: f64,
}

impl Limits {
    /// The speed limits times `scale` (the handler's slow cue), the accelerations kept.
    pub fn scaled(&self, scale: f64) -> Self {
        Self {
            vx_min_m_s: self.vx_min_m_s * scale,
            vx_max_m_s: self.vx_max_m_s * scale,
            vy_max_m_s: self.vy_max_m_s * scale,
            wz_max_rad_s: self.wz_max_rad_s * scale,
            ..*self
        }
    }
}

impl Default for Limits {
    fn default() -> Self {
        // Below locomotion's own command rate limits (1.5 m/s^2, 1 m/s^2, 3 rad/s^2), so what
        // the planner predicts is what the robot can follow.
        Self {
            vx_min_m_s: -0.1,
            vx_max_m_s: 0.5,
            vy_max_m_s: 0.15,
            wz_max_rad_s: 1.0,
            accel_x_m_s2: 1.0,
            accel_y_m_s2: 0.8,
            accel_wz_rad_s2: 2.0,
        }
    }
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DwaConfig {
    /// How far ahead each sampled command is rolled out.
    pub sim_time_s: f64,
    pub sim_dt_s: f64,
    /// The dynamic window: commands reachable within this time at the acceleration limits.
    pub window_s: f64,
    pub vx_samples: usize,
    pub vy_samples: usize,
    pub wz_samples: usize,
    /// Weights of the cost terms (per metre of cost-to-goal, per metre off the path, per
    /// radian of heading error, per unit of closeness, per unit of missing speed).
    pub goal_weight: f64,
    pub path_weight: f64,
    pub heading_weight: f64,
    pub clearance_weight: f64,
    pub speed_weight: f64,
    /// Clearance under which a trajectory is closer than we like (the clearance cost rises
    /// from zero here).
    pub comfortable_clearance_m: f64,
    /// Time the robot needs to react to a new command, added to the stopping time when
    /// checking for collisions.
    pub reaction_s: f64,
    /// Commands slower than this for `stall_s` without arriving count as a stall.
    pub stall_speed_m_s: f64,
    pub stall_s: f64,
}

impl Default for DwaConfig {
    fn default() -> Self {
        Self {
            sim_time_s: 1.7,
            sim_dt_s: 0.1,
            window_s: 0.3,
            vx_samples: 7,
            vy_samples: 5,
            wz_samples: 11,
            goal_weight: 1.0,
            path_weight: 0.8,
            heading_weight: 0.4,
            clearance_weight: 0.3,
            speed_weight: 0.15,
            comfortable_clearance_m: 0.25,
            reaction_s: 0.4,
            stall_speed_m_s: 0.03,
            stall_s: 5.0,
        }
    }
}

/// The robot's outline as circles on the body frame: (x, y, radius).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Footprint {
    pub circles: Vec<[f64; 3]>,
    /// Clearance every circle keeps from obstacles on a trajectory.
    pub safety_margin_m: f64,
}

impl Default for Footprint {
    fn default() -> Self {
        // The A1 with its feet: about 0.6 m long and 0.4 m wide in two circles.
        Self {
            circles: vec![[0.1, 0.0, 0.2], [-0.1, 0.0, 0.2]],
            safety_margin_m: 0.05,
        }
    }
}

impl Footprint {
    /// Radius of the circle around the body origin that holds every circle.
    pub fn circumscribed_m(&self) -> f64 {
        self.circles
            .iter()
            .map(|c| c[0].hypot(c[1]) + c[2])
            .fold(0.0, f64::max)
    }
    /// The narrowest half-width: what a passage must leave on either side.
    pub fn inscribed_m(&self) -> f64 {
        self.circles
            .iter()
            .map(|c| c[2] - c[1].abs())
            .fold(f64::INFINITY, f64::min)
    }
}

/// The cost-to-goal field over the whole map.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GlobalConfig {
    /// Recompute the field (with the live scan's obstacles) every this many cycles.
    pub replan_every: u32,
    /// Cells closer to an obstacle than this cost more to cross, so routes keep to the
    /// middle of corridors and doorways.
    pub inflation_m: f64,
    /// How much more a cell at the lethal edge costs than open floor.
    pub inflation_cost: f64,
    /// Scan points further than this are left out of the obstacles.
    pub scan_range_m: f64,
    /// Half-size of the window around the robot where scan points become obstacles.
    pub window_m: f64,
    /// Look this far along the path for the heading to face.
    pub lookahead_m: f64,
}

impl Default for GlobalConfig {
    fn default() -> Self {
        Self {
            replan_every: 5,
            inflation_m: 0.7,
            inflation_cost: 4.0,
            scan_range_m: 4.0,
            window_m: 4.5,
            lookahead_m: 0.8,
        }
    }
}

impl Validate for PlannerConfig {
    fn validate(&self, p: &mut Vec<Invalid>) {
        check_range(p, "rate_hz", self.rate_hz, 1.0, 200.0);
        check_range(p, "scan_timeout_ms", self.scan_timeout_ms, 10.0, 10_000.0);
        for (i, v) in self.laser_pose.iter().enumerate() {
            check_range(p, format!("laser_pose[{i}]"), *v, -10.0, 10.0);
        }
        let l = &self.limits;
        check_range(p, "limits.vx_max_m_s", l.vx_max_m_s, 0.05, 3.0);
        check_range(p, "limits.vx_min_m_s", l.vx_min_m_s, -1.0, 0.0);
        check_range(p, "limits.vy_max_m_s", l.vy_max_m_s, 0.0, 1.0);
        check_range(p, "limits.wz_max_rad_s", l.wz_max_rad_s, 0.05, 4.0);
        check_range(p, "limits.accel_x_m_s2", l.accel_x_m_s2, 0.05, 10.0);
        check_range(p, "limits.accel_y_m_s2", l.accel_y_m_s2, 0.05, 10.0);
        check_range(p, "limits.accel_wz_rad_s2", l.accel_wz_rad_s2, 0.05, 20.0);
        let d = &self.dwa;
        check_range(p, "dwa.sim_time_s", d.sim_time_s, 0.2, 5.0);
        check_range(p, "dwa.sim_dt_s", d.sim_dt_s, 0.01, d.sim_time_s.max(0.01));
        check_range(p, "dwa.window_s", d.window_s, 0.01, 2.0);
        for (k, n) in [
            ("dwa.vx_samples", d.vx_samples),
            ("dwa.vy_samples", d.vy_samples),
            ("dwa.wz_samples", d.wz_samples),
        ] {
            check_range(p, k, n as f64, 1.0, 51.0);
        }
        for (k, w) in [
            ("dwa.goal_weight", d.goal_weight),
            ("dwa.path_weight", d.path_weight),
            ("dwa.heading_weight", d.heading_weight),
            ("dwa.clearance_weight", d.clearance_weight),
            ("dwa.speed_weight", d.speed_weight),
        ] {
            check_range(p, k, w, 0.0, 100.0);
        }
        check_range(
            p,
            "dwa.comfortable_clearance_m",
            d.comfortable_clearance_m,
            0.0,
            5.0,
        );
        check_range(p, "dwa.reaction_s", d.reaction_s, 0.0, 5.0);
        check_range(p, "dwa.stall_speed_m_s", d.stall_speed_m_s, 0.0, 1.0);
        check_range(p, "dwa.stall_s", d.stall_s, 0.1, 600.0);
        if self.footprint.circles.is_empty() {
            p.push(Invalid::new(
                "footprint.circles",
                "needs at least one circle",
            ));
        }
        for (i, c) in self.footprint.circles.iter().enumerate() {
            check_range(p, format!("footprint.circles[{i}][0]"), c[0], -2.0, 2.0);
            check_range(p, format!("footprint.circles[{i}][1]"), c[1], -2.0, 2.0);
            check_range(p, format!("footprint.circles[{i}][2]"), c[2], 0.01, 2.0);
        }
        check_range(
            p,
            "footprint.safety_margin_m",
            self.footprint.safety_margin_m,
            0.0,
            1.0,
        );
        let g = &self.global;
        check_range(p, "global.replan_every", g.replan_every as f64, 1.0, 1000.0);
        check_range(p, "global.inflation_m", g.inflation_m, 0.0, 5.0);
        check_range(p, "global.inflation_cost", g.inflation_cost, 0.0, 100.0);
        check_range(p, "global.scan_range_m", g.scan_range_m, 0.2, 30.0);
        check_range(p, "global.window_m", g.window_m, 1.0, 30.0);
        check_range(p, "global.lookahead_m", g.lookahead_m, 0.05, 5.0);
    }
}

impl PlannerConfig {
    /// Defaults for everything but the map.
    pub fn with_map(map: impl Into<PathBuf>) -> Self {
        Self {
            map: map.into(),
            rate_hz: default_rate(),
            laser_pose: default_laser_pose(),
            scan_timeout_ms: default_scan_timeout(),
            limits: Limits::default(),
            dwa: DwaConfig::default(),
            footprint: Footprint::default(),
            global: GlobalConfig::default(),
        }
    }
}
