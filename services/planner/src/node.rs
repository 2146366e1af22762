//! The planner process's logic without IPC: the newest tracked pose (driven on while fresh),
//! goals from intent, scans into the costmap, and a velocity command each cycle. The process
//! wires it to topics; the evaluations drive it in process.

use ipc_runtime::Rejected;
use ipc_types::{
    operator, pose_status, CueEvent, LidarScan, NavGoal, OperatorCommand, Path2D, Pose2D,
    VelocityCommand,
};

use crate::{Goal, Planner, Pose, Status, Velocity};

/// A pose older than this is not driven on.
pub const POSE_TIMEOUT_S: f64 = 1.0;

/// Manual mode lasts this long after the operator's last velocity: a client that stops
/// sending (a released key, a closed tab) gives the robot back to the route.
pub const MANUAL_TIMEOUT_S: f64 = 0.5;

/// The planner with the inputs the process subscribes to.
pub struct PlannerNode {
    pub planner: Planner,
    pose: Option<(Pose, f64)>,
    manual: Option<(Velocity, f64)>,
    route_sent: u64,
}

impl PlannerNode {
    pub fn new(planner: Planner) -> Self {
        Self {
            planner,
            pose: None,
            manual: None,
            route_sent: 0,
        }
    }

    /// An `operator/command`: a manual velocity starts (or extends) manual mode; tugs are
    /// the simulation's business.
    pub fn on_operator(&mut self, c: &OperatorCommand, now_s: f64) -> Result<(), Rejected> {
        if c.kind != operator::VELOCITY {
            return Ok(());
        }
        if !(c.vx_m_s.is_finite() && c.vy_m_s.is_finite() && c.wz_rad_s.is_finite()) {
            return Err(Rejected("operator/command with a non-finite velocity"));
        }
        let v = Velocity {
            vx_m_s: c.vx_m_s as f64,
            vy_m_s: c.vy_m_s as f64,
            wz_rad_s: c.wz_rad_s as f64,
        };
        self.manual = Some((v, now_s));
        Ok(())
    }

    /// The operator's velocity while manual mode lasts.
    pub fn manual(&self, now_s: f64) -> Option<Velocity> {
        self.manual
            .filter(|(_, t)| now_s - t <= MANUAL_TIMEOUT_S)
            .map(|(v, _)| v)
    }

    /// The route for `planner/route`, once per replan.
    pub fn new_route(&mut self) -> Option<Path2D> {
        let version = self.planner.route_version();
        if version == self.route_sent {
            return None;
        }
        self.route_sent = version;
        let goal_id = self.planner.goal().map_or(u32::MAX, |g| g.id);
        Some(Path2D::from_points(self.planner.path(), goal_id))
    }

    /// The trajectory chosen this cycle, for `planner/trajectory` (empty when stopped).
    pub fn trajectory(&self) -> Path2D {
        let goal_id = self.planner.goal().map_or(u32::MAX, |g| g.id);
        Path2D::from_points(self.planner.trajectory(), goal_id)
    }

    /// A `localisation/pose` at `now_s`; only a tracked one is driven on.
    pub fn on_pose(&mut self, p: &Pose2D, now_s: f64) -> Result<(), Rejected> {
        let pose =
            Pose::from_msg(p).ok_or(Rejected("localisation/pose with a non-finite value"))?;
        if p.status == pose_status::TRACKING {
            self.pose = Some((pose, now_s));
        }
        Ok(())
    }

    /// An `intent/cue`: the handler's speed cue as the guide acted on it (a logged one, with
    /// no guide, changes nothing).
    pub fn on_cue(&mut self, c: &CueEvent) -> Result<(), Rejected> {
        if !c.speed_scale.is_finite() {
            return Err(Rejected("intent/cue with a non-finite speed_scale"));
        }
        if c.disposition == ipc_types::tug::ACTED {
            self.planner.set_speed_scale(c.speed_scale as f64);
        }
        Ok(())
    }

    /// An `intent/goal`; the goal when it is new (intent repeats its goal every 2 s).
    pub fn on_goal(&mut self, g: &NavGoal) -> Result<Option<Goal>, Rejected> {
        let goal = Goal::from_msg(g).ok_or(Rejected("intent/goal with a non-finite value"))?;
        let new = self.planner.goal() != Some(goal);
        self.planner.set_goal(goal);
        Ok(new.then_some(goal))
    }

    /// The pose driven on at `now_s`: the newest tracked one, while fresh.
    pub fn fresh_pose(&self, now_s: f64) -> Option<Pose> {
        self.pose
            .filter(|(_, t)| now_s - t <= POSE_TIMEOUT_S)
            .map(|(p, _)| p)
    }

    /// The newest `robot/lidar_scan`, into the costmap at the fresh pose (none: not used).
    pub fn on_scan(&mut self, scan: &LidarScan, now_s: f64) -> Result<(), Rejected> {
        if scan.count as usize > scan.ranges_m.len() {
            return Err(Rejected("robot/lidar_scan with count beyond its capacity"));
        }
        if let Some(p) = self.fresh_pose(now_s) {
            self.planner.on_scan(scan, p, now_s);
        }
        Ok(())
    }

    /// One cycle: the command to publish on `planner/cmd_vel` (zero without a fresh pose)
    /// and the planner's status (None: no pose). The operator's velocity while manual mode
    /// lasts, the route's otherwise.
    pub fn step(&mut self, now_s: f64) -> (VelocityCommand, Option<Status>) {
        let manual = self.manual(now_s);
        let (command, status) = match (self.fresh_pose(now_s), manual) {
            (Some(p), Some(v)) => {
                let d = self.planner.step_manual(p, now_s, v);
                (d.command, Some(d.status))
            }
            (Some(p), None) => {
                let d = self.planner.step(p, now_s);
                (d.command, Some(d.status))
            }
            (None, _) => (Default::default(), None),
        };
        let msg = VelocityCommand {
            vx_m_s: command.vx_m_s as f32,
            vy_m_s: command.vy_m_s as f32,
            wz_rad_s: command.wz_rad_s as f32,
            ..Default::default()
        };
        (msg, status)
    }
}
