//! Local planning for the guide dog: a dynamic-window planner for the omnidirectional base.
//!
//! Each cycle (20 Hz) it samples (vx, vy, wz) commands reachable from the last one within the
//! acceleration limits, rolls each forward 1.7 s, throws out those whose footprint would come
//! closer to an obstacle than the safety margin before the robot could stop, and picks the
//! cheapest by progress along a cost-to-goal field, distance from the route, heading along
//! the route, clearance and speed. Obstacles are the map's and the live scan's; the
//! cost-to-goal field is Dijkstra over the map with the scan's obstacles merged in around the
//! robot, recomputed a few times a second, so a box in a corridor is planned around rather
//! than stalled at. With no safe command, no route or no fresh scan it commands zero.

pub mod config;
pub mod dwa;
pub mod node;

use ipc_types::LidarScan;
use occupancy_map::OccupancyMap;

use crate::config::PlannerConfig;
use crate::dwa::{Counts, LocalPath, Window};
pub use crate::dwa::{Pose, Velocity};
use occupancy_map::costmap::{CostParams, CostToGo, Costmap, GoalError};

/// Where to go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    pub x_m: f64,
    pub y_m: f64,
    pub tolerance_m: f64,
    /// Stop here and hold (intent's "wait for a tug", "arrived").
    pub stop: bool,
    pub id: u32,
}

impl Goal {
    /// From intent's message; None for a non-finite one.
    pub fn from_msg(g: &ipc_types::NavGoal) -> Option<Self> {
        (g.x_m.is_finite() && g.y_m.is_finite() && g.tolerance_m.is_finite()).then(|| Self {
            x_m: g.x_m,
            y_m: g.y_m,
            tolerance_m: (g.tolerance_m as f64).clamp(0.05, 5.0),
            stop: g.kind == 1,
            id: g.goal_id,
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// No goal yet.
    Idle,
    Moving,
    Arrived,
    /// The goal says stop.
    Holding,
    /// Every sampled command would hit something before the robot could stop.
    Blocked,
    /// The goal cannot be reached on the map (with the scan's obstacles).
    NoPath,
    /// No scan recent enough to see what is in the way.
    NoScan,
    /// Moving, but hardly, for a while.
    Stalled,
    /// Following the operator's velocity (simulation, the live view's manual mode).
    Manual,
    /// Standing where it is: the handler's stop cue (a firm pull back), until a push forward.
    StoppedByHandler,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Idle => "idle",
            Status::Moving => "moving",
            Status::Arrived => "arrived",
            Status::Holding => "holding",
            Status::Blocked => "blocked",
            Status::NoPath => "no path",
            Status::NoScan => "no scan",
            Status::Stalled => "stalled",
            Status::Manual => "manual",
            Status::StoppedByHandler => "stopped by the handler",
        }
    }

    /// Doing what it was asked (the process reports Running), as opposed to commanding zero
    /// for want of something (Degraded).
    pub fn is_running(self) -> bool {
        matches!(
            self,
            Status::Moving
                | Status::Arrived
                | Status::Holding
                | Status::Idle
                | Status::Manual
                | Status::StoppedByHandler
        )
    }
}

/// One cycle's outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    pub command: Velocity,
    pub status: Status,
    /// The chosen trajectory's least footprint clearance.
    pub clearance_m: Option<f64>,
    /// Cost-to-goal at the robot (route length, inflated near obstacles).
    pub to_goal_m: Option<f64>,
    pub counts: Counts,
}

pub struct Planner {
    pub config: PlannerConfig,
    costmap: Costmap,
    field: Option<Result<CostToGo, GoalError>>,
    goal: Option<Goal>,
    path: Vec<(f64, f64)>,
    last_command: Velocity,
    last_scan_s: Option<f64>,
    cycles: u64,
    slow_since_s: Option<f64>,
    route_version: u64,
    trajectory: Vec<(f64, f64)>,
    /// The share of the speed limits the handler's cues keep ([`Planner::set_speed_scale`]).
    speed_scale: f64,
}

impl Planner {
    pub fn new(map: OccupancyMap, config: PlannerConfig) -> Self {
        Self {
            costmap: Costmap::new(map),
            config,
            field: None,
            goal: None,
            path: Vec::new(),
            last_command: Velocity::default(),
            last_scan_s: None,
            cycles: 0,
            slow_since_s: None,
            route_version: 0,
            trajectory: Vec::new(),
            speed_scale: 1.0,
        }
    }

    /// The handler's speed cue (`intent/cue`): the planned mode keeps this share of the
    /// speed limits (0: stands where it is; clamped to 0..1, NaN taken as 0).
    pub fn set_speed_scale(&mut self, scale: f64) {
        self.speed_scale = if scale.is_nan() {
            0.0
        } else {
            scale.clamp(0.0, 1.0)
        };
    }

    pub fn speed_scale(&self) -> f64 {
        self.speed_scale
    }

    pub fn map(&self) -> &OccupancyMap {
        &self.costmap.map
    }

    pub fn costmap(&self) -> &Costmap {
        &self.costmap
    }

    pub fn goal(&self) -> Option<Goal> {
        self.goal
    }

    /// The route last planned, from the robot to the goal.
    pub fn path(&self) -> &[(f64, f64)] {
        &self.path
    }

    /// +1 each time the route is planned again (the process republishes it then).
    pub fn route_version(&self) -> u64 {
        self.route_version
    }

    /// The trajectory of the last command chosen, from the robot's pose then (empty after a
    /// stop).
    pub fn trajectory(&self) -> &[(f64, f64)] {
        &self.trajectory
    }

    pub fn set_goal(&mut self, goal: Goal) {
        if self.goal != Some(goal) {
            self.goal = Some(goal);
            self.field = None;
            self.slow_since_s = None;
        }
    }

    /// A scan taken at `pose`: its returns become obstacles (remembered until a later beam
    /// passes through them), the space its beams crossed is cleared.
    pub fn on_scan(&mut self, scan: &LidarScan, pose: Pose, now_s: f64) {
        let g = self.config.global;
        // Returns from inside the footprint are the robot itself (legs, the leash).
        let self_radius = 0.5 * self.config.footprint.circumscribed_m();
        let rays: Vec<ipc_types::ScanRay> = scan
            .world_rays(
                [pose.x_m, pose.y_m, pose.yaw_rad],
                self.config.laser_pose,
                g.scan_range_m,
            )
            .filter(|r| (r.end.0 - pose.x_m).hypot(r.end.1 - pose.y_m) >= self_radius)
            .collect();
        self.costmap
            .update_scan(&rays, pose.x_m, pose.y_m, g.window_m);
        self.last_scan_s = Some(now_s);
    }

    fn stop(&mut self, status: Status, to_goal_m: Option<f64>, counts: Counts) -> Decision {
        self.last_command = Velocity::default();
        self.trajectory.clear();
        Decision {
            command: Velocity::default(),
            status,
            clearance_m: None,
            to_goal_m,
            counts,
        }
    }

    /// One planning cycle from `pose` at time `now_s`.
    pub fn step(&mut self, pose: Pose, now_s: f64) -> Decision {
        self.cycles += 1;
        let mut counts = Counts::default();
        let Some(goal) = self.goal else {
            return self.stop(Status::Idle, None, counts);
        };
        let scan_fresh = self
            .last_scan_s
            .is_some_and(|t| now_s - t <= self.config.scan_timeout_ms / 1000.0);
        if !scan_fresh {
            return self.stop(Status::NoScan, None, counts);
        }
        let within = (goal.x_m - pose.x_m).hypot(goal.y_m - pose.y_m) <= goal.tolerance_m;
        if goal.stop && within {
            return self.stop(Status::Holding, None, counts);
        }
        // A robot told to hold that has crept or been pulled off its place (a standing trot
        // creeps a centimetre a second, more with the leash pulling) walks back to it.
        if within {
            return self.stop(Status::Arrived, Some(0.0), counts);
        }
        if self.speed_scale <= 0.0 {
            // The goal and its route stay: a push forward walks on from here.
            return self.stop(Status::StoppedByHandler, None, counts);
        }
        let fp = &self.config.footprint;
        let g = self.config.global;
        if self.field.is_none() || self.cycles.is_multiple_of(g.replan_every as u64) {
            let params = CostParams {
                lethal_m: fp.inscribed_m() + fp.safety_margin_m,
                inflation_m: g.inflation_m,
                inflation_cost: g.inflation_cost,
            };
            self.costmap.refresh();
            let field = CostToGo::compute(&self.costmap, (goal.x_m, goal.y_m), params);
            self.path = match &field {
                Ok(f) => f.path_from(&self.costmap.map, pose.x_m, pose.y_m),
                Err(_) => Vec::new(),
            };
            self.route_version += 1;
            self.field = Some(field);
        }
        let Some(Ok(field)) = &self.field else {
            return self.stop(Status::NoPath, None, counts);
        };
        let g0 = field.at(&self.costmap.map, pose.x_m, pose.y_m);
        // The robot's own cell can be judged too close while nearby cells are fine: the
        // planned path starts from the best one, so only an empty path means "no route".
        if self.path.is_empty() {
            return self.stop(Status::NoPath, None, counts);
        }
        let to_goal_m = g0.is_finite().then_some(g0);
        // The part of the route near the robot: from its nearest point, a few metres on.
        let nearest = self
            .path
            .iter()
            .enumerate()
            .map(|(i, q)| (i, (q.0 - pose.x_m).hypot(q.1 - pose.y_m)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(0, |(i, _)| i);
        let reach = ((self.config.dwa.sim_time_s * self.config.limits.vx_max_m_s
            + 2.0 * g.lookahead_m)
            / self.costmap.map.resolution_m)
            .ceil() as usize
            * 2;
        let end = (nearest + reach).min(self.path.len());
        let local = LocalPath {
            points: &self.path[nearest..end],
            lookahead_m: g.lookahead_m,
        };
        let limits = self.config.limits.scaled(self.speed_scale);
        let window = Window {
            limits: &limits,
            dwa: &self.config.dwa,
            footprint: fp,
        };
        let choice = window.choose(
            &self.costmap,
            field,
            &local,
            pose,
            self.last_command,
            &mut counts,
        );
        let Some(choice) = choice else {
            return self.stop(Status::Blocked, to_goal_m, counts);
        };
        self.trajectory.clear();
        let limit = window.clearance_limit(&self.costmap, pose);
        window.roll_out(
            &self.costmap,
            pose,
            self.last_command,
            choice.command,
            limit,
            Some(&mut self.trajectory),
        );
        self.last_command = choice.command;
        let c = choice.command;
        let speed = c.vx_m_s.hypot(c.vy_m_s) + 0.2 * c.wz_rad_s.abs();
        let status = if speed < self.config.dwa.stall_speed_m_s {
            let since = *self.slow_since_s.get_or_insert(now_s);
            if now_s - since >= self.config.dwa.stall_s {
                Status::Stalled
            } else {
                Status::Moving
            }
        } else {
            self.slow_since_s = None;
            Status::Moving
        };
        Decision {
            command: c,
            status,
            clearance_m: Some(choice.clearance_m),
            to_goal_m,
            counts,
        }
    }

    /// One cycle in manual mode: the operator's `wanted` velocity, clamped to the limits and
    /// reached at the acceleration limits, unless its trajectory would come closer to
    /// something than the safety margin before the robot could stop (then zero, Blocked).
    /// Needs a fresh scan like the planned mode; ignores the goal.
    pub fn step_manual(&mut self, pose: Pose, now_s: f64, wanted: Velocity) -> Decision {
        self.cycles += 1;
        let counts = Counts {
            sampled: 1,
            unsafe_: 0,
        };
        let scan_fresh = self
            .last_scan_s
            .is_some_and(|t| now_s - t <= self.config.scan_timeout_ms / 1000.0);
        if !scan_fresh {
            return self.stop(Status::NoScan, None, counts);
        }
        let l = &self.config.limits;
        let w = self.config.dwa.window_s;
        let toward = |v: f64, want: f64, a: f64, lo: f64, hi: f64| {
            let want = if want.is_finite() {
                want.clamp(lo, hi)
            } else {
                0.0
            };
            let step = a * w;
            v + (want - v).clamp(-step, step)
        };
        let last = self.last_command;
        let command = Velocity {
            vx_m_s: toward(
                last.vx_m_s,
                wanted.vx_m_s,
                l.accel_x_m_s2,
                l.vx_min_m_s,
                l.vx_max_m_s,
            ),
            vy_m_s: toward(
                last.vy_m_s,
                wanted.vy_m_s,
                l.accel_y_m_s2,
                -l.vy_max_m_s,
                l.vy_max_m_s,
            ),
            wz_rad_s: toward(
                last.wz_rad_s,
                wanted.wz_rad_s,
                l.accel_wz_rad_s2,
                -l.wz_max_rad_s,
                l.wz_max_rad_s,
            ),
        };
        let window = Window {
            limits: &self.config.limits,
            dwa: &self.config.dwa,
            footprint: &self.config.footprint,
        };
        let limit = window.clearance_limit(&self.costmap, pose);
        let mut trajectory = Vec::new();
        // A hit later than the robot could stop is allowed, as in the planned mode: the next
        // cycle looks again, nearer.
        let Some(roll) = window.roll_out(
            &self.costmap,
            pose,
            last,
            command,
            limit,
            Some(&mut trajectory),
        ) else {
            let mut counts = counts;
            counts.unsafe_ = 1;
            return self.stop(Status::Blocked, None, counts);
        };
        self.trajectory = trajectory;
        self.last_command = command;
        self.slow_since_s = None;
        Decision {
            command,
            status: Status::Manual,
            clearance_m: Some(roll.least_clearance_m),
            to_goal_m: None,
            counts,
        }
    }
}
