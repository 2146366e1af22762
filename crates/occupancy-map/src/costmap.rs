//! Clearance (distance to the nearest obstacle) over the map, with the live scan's points
//! merged in around the robot, and the cost-to-goal field planned over it.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::{Cell, DistanceField, OccupancyMap};

/// Clearance is capped here: further than this from everything is "open floor".
pub const MAX_CLEARANCE_M: f64 = 2.0;

/// Clearance per map cell from the static map (occupied and unknown cells are obstacles)
/// and the obstacles the scans have shown. Scan obstacles are remembered where seen and
/// forgotten when a later beam passes through them, so a box stays on the map after it has
/// gone out of range or out of sight (without that memory the route flips between going past
/// it and going round it each time it drops out of the scan).
pub struct Costmap {
    pub map: OccupancyMap,
    static_obstacle: Vec<bool>,
    static_m: Vec<f32>,
    clear_m: Vec<f32>,
    /// Cells a scan return fell in and no later beam passed through.
    marks: Vec<bool>,
    marked: usize,
}

impl Costmap {
    pub fn new(map: OccupancyMap) -> Self {
        let static_obstacle: Vec<bool> = map.cells.iter().map(|c| *c != Cell::Free).collect();
        let field = DistanceField::from_occupied(
            map.width,
            map.height,
            &static_obstacle,
            map.resolution_m,
            MAX_CLEARANCE_M,
        );
        let static_m: Vec<f32> = (0..map.width * map.height)
            .map(|i| field.at_cell((i % map.width) as i64, (i / map.width) as i64) as f32)
            .collect();
        Self {
            clear_m: static_m.clone(),
            marks: vec![false; map.width * map.height],
            marked: 0,
            static_obstacle,
            static_m,
            map,
        }
    }

    pub fn width(&self) -> usize {
        self.map.width
    }
    pub fn height(&self) -> usize {
        self.map.height
    }

    /// Cells marked as obstacles by scans.
    pub fn marked(&self) -> usize {
        self.marked
    }

    fn index(&self, x: f64, y: f64) -> Option<usize> {
        let (c, r) = self.map.world_to_cell(x, y);
        (c >= 0 && r >= 0 && (c as usize) < self.map.width && (r as usize) < self.map.height)
            .then(|| r as usize * self.map.width + c as usize)
    }

    /// Forgets every scan obstacle.
    pub fn clear_marks(&mut self) {
        self.marks.fill(false);
        self.marked = 0;
        self.clear_m.copy_from_slice(&self.static_m);
    }

    /// Takes in one scan's rays (map frame): cells a beam passed through are cleared, cells
    /// it ended in (a return) are marked; then clearance is recomputed within `half_m` of
    /// (cx, cy). Call [`refresh`](Self::refresh) to bring the whole map up to date.
    pub fn update_scan(&mut self, rays: &[ipc_types::ScanRay], cx: f64, cy: f64, half_m: f64) {
        let step = 0.5 * self.map.resolution_m;
        for ray in rays {
            let (ox, oy) = ray.origin;
            let (ex, ey) = ray.end;
            let len = (ex - ox).hypot(ey - oy);
            let end_cell = self.index(ex, ey);
            let n = (len / step) as usize;
            for k in 0..n {
                let f = k as f64 * step / len.max(1e-9);
                if let Some(i) = self.index(ox + f * (ex - ox), oy + f * (ey - oy)) {
                    if Some(i) != end_cell && self.marks[i] {
                        self.marks[i] = false;
                        self.marked -= 1;
                    }
                }
            }
            if ray.hit {
                if let Some(i) = end_cell {
                    if !self.marks[i] {
                        self.marks[i] = true;
                        self.marked += 1;
                    }
                }
            }
        }
        self.recompute_window(cx, cy, half_m);
    }

    /// Clearance within `half_m` of (cx, cy) from the static map and the marks; outside the
    /// window it stays as last computed.
    fn recompute_window(&mut self, cx: f64, cy: f64, half_m: f64) {
        let (ca, ra) = self.map.world_to_cell(cx - half_m, cy - half_m);
        let (cb, rb) = self.map.world_to_cell(cx + half_m, cy + half_m);
        let clamp_c = |c: i64| c.clamp(0, self.map.width as i64 - 1) as usize;
        let clamp_r = |r: i64| r.clamp(0, self.map.height as i64 - 1) as usize;
        let (c0, c1, r0, r1) = (clamp_c(ca), clamp_c(cb), clamp_r(ra), clamp_r(rb));
        let (w, h) = (c1 - c0 + 1, r1 - r0 + 1);
        let mut occupied = vec![false; w * h];
        for r in 0..h {
            let row = (r0 + r) * self.map.width + c0;
            for c in 0..w {
                occupied[r * w + c] = self.static_obstacle[row + c] || self.marks[row + c];
            }
        }
        let res = self.map.resolution_m;
        let local = DistanceField::from_occupied(w, h, &occupied, res, MAX_CLEARANCE_M);
        for r in 0..h {
            for c in 0..w {
                let i = (r0 + r) * self.map.width + c0 + c;
                // Obstacles just outside the window still count through the static field.
                self.clear_m[i] = self.static_m[i].min(local.at_cell(c as i64, r as i64) as f32);
            }
        }
    }

    /// Clearance over the whole map from the static map and every mark.
    pub fn refresh(&mut self) {
        if self.marked == 0 {
            self.clear_m.copy_from_slice(&self.static_m);
            return;
        }
        let occupied: Vec<bool> = self
            .static_obstacle
            .iter()
            .zip(&self.marks)
            .map(|(a, b)| *a || *b)
            .collect();
        let field = DistanceField::from_occupied(
            self.map.width,
            self.map.height,
            &occupied,
            self.map.resolution_m,
            MAX_CLEARANCE_M,
        );
        for (i, v) in self.clear_m.iter_mut().enumerate() {
            *v = field.at_cell((i % self.map.width) as i64, (i / self.map.width) as i64) as f32;
        }
    }

    /// Clearance of a cell (0 outside the map).
    pub fn clearance_cell(&self, col: i64, row: i64) -> f64 {
        if col < 0 || row < 0 || col as usize >= self.map.width || row as usize >= self.map.height {
            return 0.0;
        }
        self.clear_m[row as usize * self.map.width + col as usize] as f64
    }

    /// Distance from a world point to the nearest obstacle's edge: the cell-centre distance
    /// less half a cell, so that a point is never thought further from a wall than it is.
    pub fn clearance(&self, x: f64, y: f64) -> f64 {
        let (c, r) = self.map.world_to_cell(x, y);
        (self.clearance_cell(c, r) - 0.5 * self.map.resolution_m).max(0.0)
    }
}

/// Why no cost-to-goal field could be made.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GoalError {
    #[error("goal ({0:.2}, {1:.2}) is off the map")]
    OffMap(f64, f64),
    #[error("goal ({0:.2}, {1:.2}) is inside an obstacle, with no free cell within 0.5 m")]
    Blocked(f64, f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    cost: f32,
    cell: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.cost.total_cmp(&self.cost)
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// How far (m, along the cheapest route) every cell is from the goal: Dijkstra over the
/// cells where the robot fits, 8-connected, with cells near obstacles costing more.
pub struct CostToGo {
    width: usize,
    height: usize,
    cost_m: Vec<f32>,
    pub goal_cell: (i64, i64),
}

/// What makes a cell passable and what it costs.
#[derive(Debug, Clone, Copy)]
pub struct CostParams {
    /// Cells with less clearance are impassable.
    pub lethal_m: f64,
    pub inflation_m: f64,
    pub inflation_cost: f64,
}

impl CostParams {
    /// Cost per metre of crossing a cell with this clearance, or None where impassable.
    fn cell_factor(&self, clearance_m: f64) -> Option<f32> {
        if clearance_m < self.lethal_m {
            return None;
        }
        let span = (self.inflation_m - self.lethal_m).max(1e-6);
        let near = ((self.inflation_m - clearance_m) / span).clamp(0.0, 1.0);
        Some((1.0 + self.inflation_cost * near * near) as f32)
    }
}

impl CostToGo {
    pub fn compute(map: &Costmap, goal: (f64, f64), p: CostParams) -> Result<Self, GoalError> {
        let (w, h) = (map.width(), map.height());
        let res = map.map.resolution_m;
        let (gc, gr) = map.map.world_to_cell(goal.0, goal.1);
        if gc < 0 || gr < 0 || gc as usize >= w || gr as usize >= h {
            return Err(GoalError::OffMap(goal.0, goal.1));
        }
        let passable = |c: i64, r: i64| {
            // The cell-centre clearance, as edges are judged on the same grid.
            p.cell_factor(map.clearance_cell(c, r) - 0.5 * res)
        };
        // Snap a goal that sits too near an obstacle to the nearest cell where the robot fits.
        let reach = (0.5 / res).ceil() as i64;
        let mut start = None;
        let mut best = f64::INFINITY;
        for dr in -reach..=reach {
            for dc in -reach..=reach {
                let d = ((dc * dc + dr * dr) as f64).sqrt();
                if d <= reach as f64 && d < best && passable(gc + dc, gr + dr).is_some() {
                    best = d;
                    start = Some((gc + dc, gr + dr));
                }
            }
        }
        let (sc, sr) = start.ok_or(GoalError::Blocked(goal.0, goal.1))?;
        let mut cost = vec![f32::INFINITY; w * h];
        let mut heap = BinaryHeap::new();
        let s = sr as usize * w + sc as usize;
        cost[s] = 0.0;
        heap.push(Open { cost: 0.0, cell: s });
        const STEPS: [(i64, i64, f32); 8] = [
            (1, 0, 1.0),
            (-1, 0, 1.0),
            (0, 1, 1.0),
            (0, -1, 1.0),
            (1, 1, std::f32::consts::SQRT_2),
            (1, -1, std::f32::consts::SQRT_2),
            (-1, 1, std::f32::consts::SQRT_2),
            (-1, -1, std::f32::consts::SQRT_2),
        ];
        let res32 = res as f32;
        while let Some(Open { cost: c, cell }) = heap.pop() {
            if c > cost[cell] {
                continue;
            }
            let (col, row) = ((cell % w) as i64, (cell / w) as i64);
            let here = passable(col, row).unwrap_or(1.0);
            for (dc, dr, len) in STEPS {
                let (nc, nr) = (col + dc, row + dr);
                if nc < 0 || nr < 0 || nc as usize >= w || nr as usize >= h {
                    continue;
                }
                let Some(there) = passable(nc, nr) else {
                    continue;
                };
                let n = nr as usize * w + nc as usize;
                let nc_cost = c + len * res32 * 0.5 * (here + there);
                if nc_cost < cost[n] {
                    cost[n] = nc_cost;
                    heap.push(Open {
                        cost: nc_cost,
                        cell: n,
                    });
                }
            }
        }
        Ok(Self {
            width: w,
            height: h,
            cost_m: cost,
            goal_cell: (sc, sr),
        })
    }

    pub fn at_cell(&self, col: i64, row: i64) -> f32 {
        if col < 0 || row < 0 || col as usize >= self.width || row as usize >= self.height {
            return f32::INFINITY;
        }
        self.cost_m[row as usize * self.width + col as usize]
    }

    /// Cost-to-goal at a world point, interpolated between the four nearest cell centres
    /// where all are reachable (so that nearby trajectories rank smoothly), else the cell's.
    pub fn at(&self, map: &OccupancyMap, x: f64, y: f64) -> f64 {
        let res = map.resolution_m;
        let (c, r) = map.world_to_cell(x, y);
        let own = self.at_cell(c, r) as f64;
        if !own.is_finite() {
            return own;
        }
        let (c0, r0) = map.world_to_cell(x - 0.5 * res, y - 0.5 * res);
        let (x0, y0) = map.cell_center(c0, r0);
        let (fx, fy) = (
            ((x - x0) / res).clamp(0.0, 1.0),
            ((y - y0) / res).clamp(0.0, 1.0),
        );
        let v = [
            self.at_cell(c0, r0) as f64,
            self.at_cell(c0 + 1, r0) as f64,
            self.at_cell(c0, r0 + 1) as f64,
            self.at_cell(c0 + 1, r0 + 1) as f64,
        ];
        if v.iter().any(|v| !v.is_finite()) {
            return own;
        }
        (1.0 - fy) * ((1.0 - fx) * v[0] + fx * v[1]) + fy * ((1.0 - fx) * v[2] + fx * v[3])
    }

    /// The cheapest route from (x, y) to the goal as world points (cell centres), by steepest
    /// descent; empty where (x, y) cannot reach the goal.
    pub fn path_from(&self, map: &OccupancyMap, x: f64, y: f64) -> Vec<(f64, f64)> {
        let (mut c, mut r) = map.world_to_cell(x, y);
        let mut out = vec![(x, y)];
        if !self.at_cell(c, r).is_finite() {
            // The robot's centre sits where the field says it does not fit (a pose estimate
            // that jumped, an obstacle that appeared beside it): route from the nearest cell
            // within 0.6 m that can reach the goal, so the way out is part of the path.
            let reach = (0.6 / map.resolution_m).ceil() as i64;
            let mut best: Option<(i64, i64, i64)> = None;
            for dr in -reach..=reach {
                for dc in -reach..=reach {
                    let d2 = dc * dc + dr * dr;
                    if d2 <= reach * reach
                        && self.at_cell(c + dc, r + dr).is_finite()
                        && best.is_none_or(|b| d2 < b.0)
                    {
                        best = Some((d2, c + dc, r + dr));
                    }
                }
            }
            let Some((_, bc, br)) = best else {
                return Vec::new();
            };
            (c, r) = (bc, br);
        }
        out.push(map.cell_center(c, r));
        for _ in 0..(self.width + self.height) * 4 {
            if (c, r) == self.goal_cell {
                break;
            }
            let mut best = (self.at_cell(c, r), c, r);
            for dr in -1..=1 {
                for dc in -1..=1 {
                    let v = self.at_cell(c + dc, r + dr);
                    if v < best.0 {
                        best = (v, c + dc, r + dr);
                    }
                }
            }
            if (best.1, best.2) == (c, r) {
                break;
            }
            (c, r) = (best.1, best.2);
            out.push(map.cell_center(c, r));
        }
        out
    }
}
