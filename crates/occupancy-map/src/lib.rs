//! Occupancy maps in the ROS map_server format, shared by localisation, planning, intent and
//! the simulation.
//!
//! A map is a YAML file naming an image (path relative to the YAML), its resolution (m per
//! cell), the pose of its bottom-left cell ([x, y, yaw]), `negate`, `occupied_thresh`,
//! `free_thresh` and `mode` (trinary, scale or raw). Images are PGM (P5 or P2, comments
//! allowed) or PNG. The image's bottom row lies at the origin, so row 0 of [`OccupancyMap`] is
//! the image's last row. Errors name the file and the field.

pub mod costmap;
pub mod decisions;
mod distance;
pub mod draft;
mod image;

use std::path::{Path, PathBuf};

pub use distance::DistanceField;
use serde::Deserialize;

/// A planar pose, map frame: what localisation estimates, the planner and intent steer by.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

impl Pose {
    /// The pose of a `localisation/pose` (or `initial_pose`) message; None when a value is
    /// not finite, which every reader of the message refuses.
    pub fn from_msg(m: &ipc_types::Pose2D) -> Option<Self> {
        [m.x_m, m.y_m, m.yaw_rad]
            .iter()
            .all(|v| v.is_finite())
            .then_some(Self {
                x_m: m.x_m,
                y_m: m.y_m,
                yaw_rad: m.yaw_rad,
            })
    }
}

/// Wraps an angle into (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a % (2.0 * std::f64::consts::PI);
    if a > std::f64::consts::PI {
        a -= 2.0 * std::f64::consts::PI;
    } else if a <= -std::f64::consts::PI {
        a += 2.0 * std::f64::consts::PI;
    }
    a
}

/// Why a map could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("{}: cannot read: {source}", file.display())]
    Read {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {reason}", file.display())]
    Yaml { file: PathBuf, reason: String },
    #[error("{}: `{field}`: {reason}", file.display())]
    Field {
        file: PathBuf,
        field: &'static str,
        reason: String,
    },
    #[error("{}: {reason}", file.display())]
    Image { file: PathBuf, reason: String },
}

/// How cell values are interpreted (map_server's `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    #[default]
    Trinary,
    Scale,
    Raw,
}

#[derive(Debug, Deserialize)]
struct MapYaml {
    image: Option<String>,
    resolution: Option<f64>,
    origin: Option<Vec<f64>>,
    #[serde(default)]
    negate: i64,
    occupied_thresh: Option<f64>,
    free_thresh: Option<f64>,
    #[serde(default)]
    mode: Mode,
}

/// One cell's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cell {
    Free,
    Occupied,
    Unknown,
}

/// A 2D occupancy grid with its placement in the world.
#[derive(Debug, Clone)]
pub struct OccupancyMap {
    pub width: usize,
    pub height: usize,
    pub resolution_m: f64,
    /// World pose of the bottom-left corner of cell (0, 0): x, y, yaw.
    pub origin: [f64; 3],
    /// Row-major from the bottom row: `cells[row * width + col]`.
    pub cells: Vec<Cell>,
    /// Occupancy probability per cell (0 free .. 1 occupied), or -1 where unknown.
    pub occupancy: Vec<f32>,
    pub source: PathBuf,
}

impl OccupancyMap {
    /// Loads a map_server YAML and its image.
    pub fn load(yaml_path: &Path) -> Result<Self, MapError> {
        let text = std::fs::read_to_string(yaml_path).map_err(|source| MapError::Read {
            file: yaml_path.into(),
            source,
        })?;
        let y: MapYaml = serde_yaml_ng::from_str(&text).map_err(|e| MapError::Yaml {
            file: yaml_path.into(),
            reason: e.to_string(),
        })?;
        let field = |field: &'static str, reason: String| MapError::Field {
            file: yaml_path.into(),
            field,
            reason,
        };
        let image = y.image.ok_or_else(|| field("image", "missing".into()))?;
        let resolution = y
            .resolution
            .ok_or_else(|| field("resolution", "missing".into()))?;
        if !(resolution > 0.0 && resolution.is_finite()) {
            return Err(field(
                "resolution",
                format!("{resolution} is not a positive number"),
            ));
        }
        let origin = y.origin.ok_or_else(|| field("origin", "missing".into()))?;
        let origin: [f64; 3] = origin.as_slice().try_into().map_err(|_| {
            field(
                "origin",
                format!("needs [x, y, yaw], got {} values", origin.len()),
            )
        })?;
        if origin.iter().any(|v| !v.is_finite()) {
            return Err(field("origin", "values must be finite".into()));
        }
        let occ = y.occupied_thresh.unwrap_or(0.65);
        let free = y.free_thresh.unwrap_or(0.196);
        if !(0.0..=1.0).contains(&occ) {
            return Err(field("occupied_thresh", format!("{occ} is outside [0, 1]")));
        }
        if !(0.0..=1.0).contains(&free) || free > occ {
            return Err(field(
                "free_thresh",
                format!("{free} must be in [0, occupied_thresh]"),
            ));
        }
        if y.negate != 0 && y.negate != 1 {
            return Err(field("negate", format!("{} must be 0 or 1", y.negate)));
        }
        let image_path = yaml_path.parent().unwrap_or(Path::new(".")).join(&image);
        let img = image::read_gray(&image_path)?;
        let mut cells = Vec::with_capacity(img.width * img.height);
        let mut occupancy = Vec::with_capacity(img.width * img.height);
        for row in 0..img.height {
            // Row 0 is the image's bottom row.
            let src_row = img.height - 1 - row;
            for col in 0..img.width {
                let v = img.pixels[src_row * img.width + col] as f64 / img.max_value as f64;
                let p = if y.negate == 1 { v } else { 1.0 - v };
                let (cell, prob) = match y.mode {
                    Mode::Raw => {
                        let raw = img.pixels[src_row * img.width + col] as f64;
                        if raw >= 100.0 {
                            (Cell::Occupied, 1.0)
                        } else if raw <= 0.0 {
                            (Cell::Free, 0.0)
                        } else {
                            (Cell::Unknown, -1.0)
                        }
                    }
                    _ if p > occ => (Cell::Occupied, 1.0),
                    _ if p < free => (Cell::Free, 0.0),
                    Mode::Scale => (Cell::Unknown, ((p - free) / (occ - free)) as f32 as f64),
                    _ => (Cell::Unknown, -1.0),
                };
                cells.push(cell);
                occupancy.push(prob as f32);
            }
        }
        Ok(Self {
            width: img.width,
            height: img.height,
            resolution_m: resolution,
            origin,
            cells,
            occupancy,
            source: yaml_path.into(),
        })
    }

    /// A map from cells given top row first (as one would draw it), for tests and tools.
    pub fn from_rows(rows: &[&str], resolution_m: f64, origin: [f64; 3]) -> Self {
        let height = rows.len();
        let width = rows.first().map_or(0, |r| r.len());
        let mut cells = Vec::with_capacity(width * height);
        for r in rows.iter().rev() {
            for c in r.chars() {
                cells.push(match c {
                    '#' => Cell::Occupied,
                    '?' => Cell::Unknown,
                    _ => Cell::Free,
                });
            }
        }
        let occupancy = cells
            .iter()
            .map(|c| match c {
                Cell::Occupied => 1.0,
                Cell::Free => 0.0,
                Cell::Unknown => -1.0,
            })
            .collect();
        Self {
            width,
            height,
            resolution_m,
            origin,
            cells,
            occupancy,
            source: PathBuf::from("(constructed)"),
        }
    }

    /// The cell at (col, row), or None outside the map.
    pub fn cell(&self, col: i64, row: i64) -> Option<Cell> {
        (col >= 0 && row >= 0 && (col as usize) < self.width && (row as usize) < self.height)
            .then(|| self.cells[row as usize * self.width + col as usize])
    }

    /// World point to (col, row); may lie outside the map.
    pub fn world_to_cell(&self, x: f64, y: f64) -> (i64, i64) {
        let (s, c) = self.origin[2].sin_cos();
        let dx = x - self.origin[0];
        let dy = y - self.origin[1];
        let lx = c * dx + s * dy;
        let ly = -s * dx + c * dy;
        (
            (lx / self.resolution_m).floor() as i64,
            (ly / self.resolution_m).floor() as i64,
        )
    }

    /// The world position of a cell's centre.
    pub fn cell_center(&self, col: i64, row: i64) -> (f64, f64) {
        let lx = (col as f64 + 0.5) * self.resolution_m;
        let ly = (row as f64 + 0.5) * self.resolution_m;
        let (s, c) = self.origin[2].sin_cos();
        (
            self.origin[0] + c * lx - s * ly,
            self.origin[1] + s * lx + c * ly,
        )
    }

    /// The state at a world point (outside the map: unknown).
    pub fn at(&self, x: f64, y: f64) -> Cell {
        let (c, r) = self.world_to_cell(x, y);
        self.cell(c, r).unwrap_or(Cell::Unknown)
    }

    /// World extent: (min x, min y, max x, max y) of the map's corners.
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        let w = self.width as f64 * self.resolution_m;
        let h = self.height as f64 * self.resolution_m;
        let (s, c) = self.origin[2].sin_cos();
        let corners = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)].map(|(lx, ly)| {
            (
                self.origin[0] + c * lx - s * ly,
                self.origin[1] + s * lx + c * ly,
            )
        });
        corners.iter().fold(
            (f64::MAX, f64::MAX, f64::MIN, f64::MIN),
            |(a, b, cc, d), (x, y)| (a.min(*x), b.min(*y), cc.max(*x), d.max(*y)),
        )
    }

    /// Distance along a ray to the first occupied cell (grid traversal, Amanatides-Woo), up
    /// to `max_range_m`; None when nothing is hit.
    pub fn raycast(&self, x: f64, y: f64, angle_rad: f64, max_range_m: f64) -> Option<f64> {
        let (s, c) = (angle_rad - self.origin[2]).sin_cos();
        let (s0, c0) = self.origin[2].sin_cos();
        let dx0 = x - self.origin[0];
        let dy0 = y - self.origin[1];
        // Work in map-local cell units.
        let px = (c0 * dx0 + s0 * dy0) / self.resolution_m;
        let py = (-s0 * dx0 + c0 * dy0) / self.resolution_m;
        let max_t = max_range_m / self.resolution_m;
        let (mut col, mut row) = (px.floor() as i64, py.floor() as i64);
        let step_c = if c > 0.0 { 1 } else { -1 };
        let step_r = if s > 0.0 { 1 } else { -1 };
        let t_delta_c = if c != 0.0 {
            (1.0 / c).abs()
        } else {
            f64::INFINITY
        };
        let t_delta_r = if s != 0.0 {
            (1.0 / s).abs()
        } else {
            f64::INFINITY
        };
        let mut t_max_c = if c > 0.0 {
            (col as f64 + 1.0 - px) / c
        } else if c < 0.0 {
            (col as f64 - px) / c
        } else {
            f64::INFINITY
        };
        let mut t_max_r = if s > 0.0 {
            (row as f64 + 1.0 - py) / s
        } else if s < 0.0 {
            (row as f64 - py) / s
        } else {
            f64::INFINITY
        };
        let mut t = 0.0;
        while t <= max_t {
            match self.cell(col, row) {
                Some(Cell::Occupied) => return Some(t * self.resolution_m),
                None if t > 0.0 => return None,
                _ => {}
            }
            if t_max_c < t_max_r {
                t = t_max_c;
                t_max_c += t_delta_c;
                col += step_c;
            } else {
                t = t_max_r;
                t_max_r += t_delta_r;
                row += step_r;
            }
        }
        None
    }
}
