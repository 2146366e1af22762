//! The world around the robot: the occupancy map extruded into walls, plus obstacles.

use occupancy_map::{Cell, OccupancyMap};
use serde::Deserialize;

use crate::SimRobot;

/// Height of walls extruded from the map.
pub const WALL_HEIGHT_M: f64 = 2.0;

/// Something standing in the world that the map does not show.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, tag = "shape", rename_all = "lowercase")]
pub enum Obstacle {
    /// A box of `size_x` by `size_y`, rotated by `yaw_rad`, centred at (x, y).
    Box {
        x: f64,
        y: f64,
        size_x: f64,
        size_y: f64,
        #[serde(default)]
        yaw_rad: f64,
        #[serde(default = "box_height")]
        height: f64,
    },
    /// An upright cylinder: a post, a standing person.
    Cylinder {
        x: f64,
        y: f64,
        radius: f64,
        #[serde(default = "person_height")]
        height: f64,
    },
}

fn box_height() -> f64 {
    0.6
}
fn person_height() -> f64 {
    1.7
}

impl ipc_runtime::config::Validate for Obstacle {
    fn validate(&self, p: &mut Vec<ipc_runtime::config::Invalid>) {
        use ipc_runtime::config::Invalid;
        let ok = |v: f64| v.is_finite();
        match *self {
            Obstacle::Box {
                x,
                y,
                size_x,
                size_y,
                yaw_rad,
                height,
            } => {
                let finite = [x, y, yaw_rad].iter().all(|v| ok(*v));
                // Written so that NaN sizes fail too.
                let positive = size_x > 0.0 && size_y > 0.0 && height > 0.0;
                if !(finite && positive) {
                    p.push(Invalid::new(
                        "",
                        "a box needs finite x, y, yaw_rad and positive size_x, size_y, height",
                    ));
                }
            }
            Obstacle::Cylinder {
                x,
                y,
                radius,
                height,
            } => {
                if !(ok(x) && ok(y) && radius > 0.0 && height > 0.0) {
                    p.push(Invalid::new(
                        "",
                        "a cylinder needs finite x, y and positive radius, height",
                    ));
                }
            }
        }
    }
}

/// The map with the scenario's boxes drawn in as occupied cells (a cell is occupied when its
/// centre lies inside a box, rotations included); cylinders are left out, for callers that
/// treat them apart (people). The true world as a grid, for judging clearance.
pub fn with_boxes(map: &OccupancyMap, obstacles: &[Obstacle]) -> OccupancyMap {
    let mut m = map.clone();
    for o in obstacles {
        let Obstacle::Box {
            x,
            y,
            size_x,
            size_y,
            yaw_rad,
            ..
        } = *o
        else {
            continue;
        };
        let (s, c) = yaw_rad.sin_cos();
        for r in 0..m.height {
            for col in 0..m.width {
                let (cx, cy) = m.cell_center(col as i64, r as i64);
                let (dx, dy) = (cx - x, cy - y);
                let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
                if u.abs() <= size_x / 2.0 && v.abs() <= size_y / 2.0 {
                    m.cells[r * m.width + col] = Cell::Occupied;
                }
            }
        }
    }
    m
}

/// Occupied cells merged into rectangles (col0, row0, cols, rows): runs along each row,
/// stacked with identical runs of the rows above, so a wall is one box, not hundreds.
pub fn wall_rectangles(map: &OccupancyMap) -> Vec<(usize, usize, usize, usize)> {
    let mut open: Vec<(usize, usize, usize, usize)> = Vec::new(); // (col0, row0, cols, rows) still growing
    let mut done = Vec::new();
    for row in 0..map.height {
        let mut runs = Vec::new();
        let mut col = 0;
        while col < map.width {
            if map.cells[row * map.width + col] == Cell::Occupied {
                let start = col;
                while col < map.width && map.cells[row * map.width + col] == Cell::Occupied {
                    col += 1;
                }
                runs.push((start, col - start));
            } else {
                col += 1;
            }
        }
        let mut next_open = Vec::new();
        for (c0, n) in runs {
            if let Some(i) = open
                .iter()
                .position(|r| r.0 == c0 && r.2 == n && r.1 + r.3 == row)
            {
                let mut r = open.swap_remove(i);
                r.3 += 1;
                next_open.push(r);
            } else {
                next_open.push((c0, row, n, 1));
            }
        }
        done.append(&mut open);
        open = next_open;
    }
    done.append(&mut open);
    done
}

/// Puts the map's walls and the obstacles into the robot's physics world.
pub fn build(robot: &mut SimRobot, map: Option<&OccupancyMap>, obstacles: &[Obstacle]) -> usize {
    let mut count = 0;
    if let Some(map) = map {
        let r = map.resolution_m;
        let (s, c) = map.origin[2].sin_cos();
        for (c0, r0, cols, rows) in wall_rectangles(map) {
            let lx = (c0 as f64 + cols as f64 / 2.0) * r;
            let ly = (r0 as f64 + rows as f64 / 2.0) * r;
            let x = map.origin[0] + c * lx - s * ly;
            let y = map.origin[1] + s * lx + c * ly;
            robot.add_static_box(
                x,
                y,
                cols as f64 * r / 2.0,
                rows as f64 * r / 2.0,
                WALL_HEIGHT_M,
                map.origin[2],
            );
            count += 1;
        }
    }
    for o in obstacles {
        match *o {
            Obstacle::Box {
                x,
                y,
                size_x,
                size_y,
                yaw_rad,
                height,
            } => robot.add_static_box(x, y, size_x / 2.0, size_y / 2.0, height, yaw_rad),
            Obstacle::Cylinder {
                x,
                y,
                radius,
                height,
            } => robot.add_static_cylinder(x, y, radius, height),
        }
        count += 1;
    }
    count
}
