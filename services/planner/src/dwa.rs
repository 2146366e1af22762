//! The dynamic window: sample commands reachable from the current one, roll each forward,
//! drop those that hit something before the robot could stop, score the rest.

use occupancy_map::decisions::angle_diff;

use crate::config::{DwaConfig, Footprint, Limits};
use occupancy_map::costmap::{CostToGo, Costmap};
pub use occupancy_map::Pose;

/// A body-frame velocity command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Velocity {
    pub vx_m_s: f64,
    pub vy_m_s: f64,
    pub wz_rad_s: f64,
}

/// The route the field descends, near the robot, for the path and heading terms.
pub struct LocalPath<'a> {
    pub points: &'a [(f64, f64)],
    pub lookahead_m: f64,
}

/// The best command, or why there is none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Choice {
    pub command: Velocity,
    pub cost: f64,
    /// Least clearance of the chosen trajectory's footprint.
    pub clearance_m: f64,
}

/// Where a rolled-out command ends and how near it came to something.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollOut {
    pub end: Pose,
    pub least_clearance_m: f64,
    /// When it would come too close, if only after the robot could have stopped.
    pub late_hit_s: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Counts {
    pub sampled: usize,
    /// Rejected: they hit something before the robot could stop.
    pub unsafe_: usize,
}

fn linspace(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
    (0..n).map(move |i| {
        if n == 1 {
            0.5 * (lo + hi)
        } else {
            lo + (hi - lo) * i as f64 / (n - 1) as f64
        }
    })
}

fn approach(v: f64, target: f64, step: f64) -> f64 {
    if target > v {
        (v + step).min(target)
    } else {
        (v - step).max(target)
    }
}

/// Least clearance of the footprint at a pose: each circle's clearance less its radius.
pub fn footprint_clearance(map: &Costmap, fp: &Footprint, p: Pose) -> f64 {
    let (s, c) = p.yaw_rad.sin_cos();
    fp.circles
        .iter()
        .map(|k| {
            let x = p.x_m + c * k[0] - s * k[1];
            let y = p.y_m + s * k[0] + c * k[1];
            map.clearance(x, y) - k[2]
        })
        .fold(f64::INFINITY, f64::min)
}

pub struct Window<'a> {
    pub limits: &'a Limits,
    pub dwa: &'a DwaConfig,
    pub footprint: &'a Footprint,
}

impl Window<'_> {
    /// Scores every sampled command from `pose` moving at `current`; None when none is safe.
    pub fn choose(
        &self,
        map: &Costmap,
        field: &CostToGo,
        path: &LocalPath,
        pose: Pose,
        current: Velocity,
        counts: &mut Counts,
    ) -> Option<Choice> {
        let (l, d) = (self.limits, self.dwa);
        let w = d.window_s;
        let range = |v: f64, a: f64, lo: f64, hi: f64| {
            let (a0, b0) = ((v - a * w).max(lo), (v + a * w).min(hi));
            if a0 <= b0 {
                (a0, b0)
            } else {
                // Above the limits (a config change): come back into them.
                let x = v.clamp(lo, hi);
                (x, x)
            }
        };
        let (vx0, vx1) = range(current.vx_m_s, l.accel_x_m_s2, l.vx_min_m_s, l.vx_max_m_s);
        let (vy0, vy1) = range(current.vy_m_s, l.accel_y_m_s2, -l.vy_max_m_s, l.vy_max_m_s);
        let (wz0, wz1) = range(
            current.wz_rad_s,
            l.accel_wz_rad_s2,
            -l.wz_max_rad_s,
            l.wz_max_rad_s,
        );
        let limit = self.clearance_limit(map, pose);
        let g0 = field.at(&map.map, pose.x_m, pose.y_m);
        let mut best: Option<Choice> = None;
        for vx in linspace(vx0, vx1, d.vx_samples) {
            for vy in linspace(vy0, vy1, d.vy_samples) {
                for wz in linspace(wz0, wz1, d.wz_samples) {
                    counts.sampled += 1;
                    let target = Velocity {
                        vx_m_s: vx,
                        vy_m_s: vy,
                        wz_rad_s: wz,
                    };
                    match self.score(map, field, path, pose, current, target, limit, g0) {
                        Some(c) => {
                            if best.is_none_or(|b| c.cost < b.cost) {
                                best = Some(c);
                            }
                        }
                        None => counts.unsafe_ += 1,
                    }
                }
            }
        }
        best
    }

    /// The margin a trajectory from `pose` must keep: the safety margin, or, already too
    /// close (an obstacle appeared, the pose jumped), no closer than now, so the robot can
    /// back out instead of freezing against it.
    pub fn clearance_limit(&self, map: &Costmap, pose: Pose) -> f64 {
        let margin = self.footprint.safety_margin_m;
        let start_clearance = footprint_clearance(map, self.footprint, pose);
        if start_clearance < margin {
            start_clearance - 0.01
        } else {
            margin
        }
    }

    /// Rolls `target` forward from `start` moving at `current` (each axis ramping at its
    /// acceleration limit) for the configured horizon, or until the footprint comes closer
    /// than `limit_m`; None when that happens before the robot could have stopped.
    /// `points` receives the trajectory's positions when given.
    pub fn roll_out(
        &self,
        map: &Costmap,
        start: Pose,
        current: Velocity,
        target: Velocity,
        limit_m: f64,
        mut points: Option<&mut Vec<(f64, f64)>>,
    ) -> Option<RollOut> {
        let (l, d) = (self.limits, self.dwa);
        let dt = d.sim_dt_s;
        let steps = (d.sim_time_s / d.sim_dt_s).round().max(1.0) as usize;
        let (mut p, mut v) = (start, current);
        let mut ramp_s: f64 = 0.0;
        let mut least = f64::INFINITY;
        let mut late_hit_s = None;
        // Time within which a hit rules the command out: reaching it, then stopping from it.
        let stop_s = (target.vx_m_s.abs() / l.accel_x_m_s2)
            .max(target.vy_m_s.abs() / l.accel_y_m_s2)
            + d.reaction_s;
        if let Some(points) = points.as_deref_mut() {
            points.push((p.x_m, p.y_m));
        }
        for k in 1..=steps {
            let before = v;
            v.vx_m_s = approach(v.vx_m_s, target.vx_m_s, l.accel_x_m_s2 * dt);
            v.vy_m_s = approach(v.vy_m_s, target.vy_m_s, l.accel_y_m_s2 * dt);
            v.wz_rad_s = approach(v.wz_rad_s, target.wz_rad_s, l.accel_wz_rad_s2 * dt);
            if v != before {
                ramp_s = k as f64 * dt;
            }
            let (s, c) = p.yaw_rad.sin_cos();
            p.x_m += (c * v.vx_m_s - s * v.vy_m_s) * dt;
            p.y_m += (s * v.vx_m_s + c * v.vy_m_s) * dt;
            p.yaw_rad += v.wz_rad_s * dt;
            if let Some(points) = points.as_deref_mut() {
                points.push((p.x_m, p.y_m));
            }
            let clear = footprint_clearance(map, self.footprint, p);
            least = least.min(clear);
            if clear < limit_m {
                let t = k as f64 * dt;
                if t <= ramp_s + stop_s {
                    return None;
                }
                late_hit_s.get_or_insert(t);
                break;
            }
        }
        Some(RollOut {
            end: p,
            least_clearance_m: least,
            late_hit_s,
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn score(
        &self,
        map: &Costmap,
        field: &CostToGo,
        path: &LocalPath,
        start: Pose,
        current: Velocity,
        target: Velocity,
        limit_m: f64,
        g0: f64,
    ) -> Option<Choice> {
        let (l, d) = (self.limits, self.dwa);
        let RollOut {
            end: p,
            least_clearance_m: least,
            late_hit_s: late_hit,
        } = self.roll_out(map, start, current, target, limit_m, None)?;
        let g = field.at(&map.map, p.x_m, p.y_m);
        if !g.is_finite() {
            return None;
        }
        // Path terms at the end pose: distance to the route, and the heading toward a point
        // a little further along it.
        let (mut path_m, mut heading_err) = (0.0, 0.0);
        if let Some((k, dist)) = path
            .points
            .iter()
            .enumerate()
            .map(|(i, q)| (i, (q.0 - p.x_m).hypot(q.1 - p.y_m)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
        {
            path_m = dist;
            let mut along = 0.0;
            let mut j = k;
            while j + 1 < path.points.len() && along < path.lookahead_m {
                let (a, b) = (path.points[j], path.points[j + 1]);
                along += (b.0 - a.0).hypot(b.1 - a.1);
                j += 1;
            }
            if along >= 0.5 * path.lookahead_m {
                let q = path.points[j];
                heading_err = angle_diff((q.1 - p.y_m).atan2(q.0 - p.x_m), p.yaw_rad).abs();
            }
        }
        let closeness = ((d.comfortable_clearance_m - least) / d.comfortable_clearance_m.max(1e-6))
            .clamp(0.0, 1.0);
        let slowness = (l.vx_max_m_s - target.vx_m_s.max(0.0)) / l.vx_max_m_s;
        let mut cost = d.goal_weight * (g - g0)
            + d.path_weight * path_m
            + d.heading_weight * heading_err
            + d.clearance_weight * closeness
            + d.speed_weight * slowness;
        if let Some(t) = late_hit {
            // It would hit later: allowed (it can still stop), but far worse than any clear one.
            cost += 10.0 * (1.0 - t / d.sim_time_s) + 1.0;
        }
        Some(Choice {
            command: target,
            cost,
            clearance_m: least,
        })
    }
}
