//! A picture of the live view without Foxglove: the same scene messages the server sends
//! (the map's grid, the scan, the particles, the route and trajectory, the decision points
//! and goal, the robot's body, the person and the leash, the pose's ellipse), drawn from
//! above into an SVG. `viz --snapshot FILE` keeps one on disk as the walk goes; the docs'
//! picture of the live view is one.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use foxglove::messages::{
    line_primitive, Color as FoxgloveColor, Grid, LaserScan, Pose, PosesInFrame, SceneEntity,
    SceneUpdate,
};
use plotters::prelude::*;

use crate::scene::{BASE_FRAME, MAP_FRAME};

/// The latest of everything drawn, by entity.
#[derive(Debug, Default, Clone)]
pub struct Picture {
    grid: Option<Grid>,
    entities: BTreeMap<String, SceneEntity>,
    scan: Option<LaserScan>,
    particles: Option<PosesInFrame>,
    /// `base` in `map` (x, y, yaw), as the frames put it.
    base_in_map: Option<[f64; 3]>,
    /// What the picture says it shows (the log's last lines).
    caption: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
#[error("drawing the picture: {0}")]
pub struct DrawError(String);

/// A planar pose (x, y, yaw) from a Foxglove pose.
fn planar(p: &Option<Pose>) -> [f64; 3] {
    let Some(p) = p else {
        return [0.0; 3];
    };
    let (x, y) = p.position.as_ref().map_or((0.0, 0.0), |v| (v.x, v.y));
    let yaw = p.orientation.as_ref().map_or(0.0, |q| {
        (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    });
    [x, y, yaw]
}

fn compose(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let (s, c) = a[2].sin_cos();
    [
        a[0] + c * b[0] - s * b[1],
        a[1] + s * b[0] + c * b[1],
        a[2] + b[2],
    ]
}

fn colour(c: &Option<FoxgloveColor>) -> RGBAColor {
    let c = c.clone().unwrap_or(FoxgloveColor {
        r: 0.3,
        g: 0.3,
        b: 0.3,
        a: 1.0,
    });
    let byte = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    RGBAColor(byte(c.r), byte(c.g), byte(c.b), c.a.clamp(0.0, 1.0))
}

impl Picture {
    pub fn on_grid(&mut self, grid: &Grid) {
        self.grid = Some(grid.clone());
    }

    pub fn on_scene(&mut self, update: &SceneUpdate) {
        for d in &update.deletions {
            self.entities.remove(&d.id);
        }
        for e in &update.entities {
            self.entities.insert(e.id.clone(), e.clone());
        }
    }

    pub fn on_scan(&mut self, scan: &LaserScan) {
        self.scan = Some(scan.clone());
    }

    pub fn on_particles(&mut self, particles: &PosesInFrame) {
        self.particles = Some(particles.clone());
    }

    pub fn on_base(&mut self, base_in_map: [f64; 3]) {
        self.base_in_map = Some(base_in_map);
    }

    /// A line under the picture (the newest few are kept).
    pub fn on_log(&mut self, line: String) {
        self.caption.push(line);
        let keep = 4;
        if self.caption.len() > keep {
            self.caption.drain(..self.caption.len() - keep);
        }
    }

    /// The frame's pose in `map`, where it is known.
    fn frame_in_map(&self, frame: &str) -> Option<[f64; 3]> {
        match frame {
            MAP_FRAME => Some([0.0; 3]),
            BASE_FRAME => self.base_in_map,
            _ => None,
        }
    }

    /// The picture, `width_px` wide, of `span_m` around the robot (the whole map when the
    /// robot's place is not known yet).
    pub fn svg(&self, width_px: u32, height_px: u32, span_m: f64) -> Result<String, DrawError> {
        let (cx, cy, half_w) = match (self.base_in_map, &self.grid) {
            (Some(b), _) => (b[0], b[1], 0.5 * span_m),
            (None, Some(g)) => {
                let o = planar(&g.pose);
                let cell = g.cell_size.as_ref().map_or(0.05, |c| c.x);
                let cols = g.column_count.max(1) as f64;
                let rows = (g.data.len() as f64 / cols).max(1.0);
                (
                    o[0] + 0.5 * cols * cell,
                    o[1] + 0.5 * rows * cell,
                    0.5 * (cols * cell).max(rows * cell * width_px as f64 / height_px as f64),
                )
            }
            (None, None) => (0.0, 0.0, 0.5 * span_m),
        };
        let caption_h = 18 * self.caption.len().max(1) as u32 + 34;
        let map_h = height_px.saturating_sub(caption_h).max(50);
        let scale = width_px as f64 / (2.0 * half_w);
        let px = |x: f64, y: f64| -> (i32, i32) {
            (
                ((x - cx) * scale + 0.5 * width_px as f64).round() as i32,
                (0.5 * map_h as f64 - (y - cy) * scale).round() as i32,
            )
        };
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (width_px, height_px)).into_drawing_area();
            let e = |e: DrawingAreaErrorKind<_>| DrawError(e.to_string());
            root.fill(&WHITE).map_err(e)?;
            let visible = |(x, y): (i32, i32)| {
                x >= -20 && y >= -20 && x <= width_px as i32 + 20 && y <= map_h as i32 + 20
            };

            // The map: occupied cells dark, unknown light grey, free white; each row's runs
            // of one shade as one rectangle (a map is a few hundred thousand cells).
            if let Some(g) = &self.grid {
                let o = planar(&g.pose);
                let cell = g.cell_size.as_ref().map_or(0.05, |c| c.x);
                let cols = g.column_count.max(1) as usize;
                let shade_of = |v: u8| match v as i8 {
                    -1 => Some(RGBColor(225, 225, 225)),
                    v if v >= 50 => Some(RGBColor(40, 40, 45)),
                    _ => None,
                };
                for (row, cells) in g.data.chunks(cols).enumerate() {
                    let mut col = 0;
                    while col < cells.len() {
                        let shade = shade_of(cells[col]);
                        let run = cells[col..]
                            .iter()
                            .take_while(|&&v| shade_of(v) == shade)
                            .count();
                        if let Some(shade) = shade {
                            let (r, c0, c1) = (row as f64, col as f64, (col + run) as f64);
                            let a = compose(o, [c0 * cell, r * cell, 0.0]);
                            let b = compose(o, [c1 * cell, (r + 1.0) * cell, 0.0]);
                            let (pa, pb) = (px(a[0], a[1]), px(b[0], b[1]));
                            let on_screen = pa.0.max(pb.0) >= 0
                                && pa.0.min(pb.0) <= width_px as i32
                                && pa.1.max(pb.1) >= 0
                                && pa.1.min(pb.1) <= map_h as i32;
                            if on_screen {
                                root.draw(&Rectangle::new([pa, pb], shade.filled()))
                                    .map_err(e)?;
                            }
                        }
                        col += run;
                    }
                }
            }

            // Particles: small dark red arrows.
            if let Some(p) = &self.particles {
                for pose in &p.poses {
                    let [x, y, yaw] = planar(&Some(pose.clone()));
                    let (a, b) = (px(x, y), px(x + 0.15 * yaw.cos(), y + 0.15 * yaw.sin()));
                    if visible(a) {
                        root.draw(&PathElement::new(
                            vec![a, b],
                            RGBAColor(170, 30, 30, 0.45).stroke_width(1),
                        ))
                        .map_err(e)?;
                    }
                }
            }

            // Scene entities: decision points, goal, route, trajectory, ellipse, person,
            // the robot's body (in `base`).
            let order = |id: &str| match id {
                i if i.starts_with("decision/") => 0,
                "route" => 1,
                "trajectory" => 2,
                "pose_covariance" => 3,
                "robot" => 5,
                _ => 4,
            };
            let mut entities: Vec<&SceneEntity> = self.entities.values().collect();
            entities.sort_by_key(|e| order(&e.id));
            for ent in entities {
                let Some(frame) = self.frame_in_map(&ent.frame_id) else {
                    continue;
                };
                let to_px = |local: [f64; 3], x: f64, y: f64| {
                    let p = compose(frame, compose(local, [x, y, 0.0]));
                    px(p[0], p[1])
                };
                for s in &ent.spheres {
                    let pose = planar(&s.pose);
                    let r = s.size.as_ref().map_or(0.05, |v| 0.5 * v.x);
                    let c = to_px(pose, 0.0, 0.0);
                    root.draw(&Circle::new(
                        c,
                        ((r * scale).round() as i32).max(1),
                        colour(&s.color).filled(),
                    ))
                    .map_err(e)?;
                }
                for l in &ent.lines {
                    let pose = planar(&l.pose);
                    let pts: Vec<(i32, i32)> =
                        l.points.iter().map(|p| to_px(pose, p.x, p.y)).collect();
                    let width = ((l.thickness * scale).round() as u32).max(1);
                    let style = colour(&l.color).stroke_width(width);
                    if l.r#type == line_primitive::Type::LineList as i32 {
                        for pair in pts.chunks_exact(2) {
                            root.draw(&PathElement::new(pair.to_vec(), style))
                                .map_err(e)?;
                        }
                    } else {
                        let mut pts = pts;
                        if l.r#type == line_primitive::Type::LineLoop as i32 {
                            if let Some(first) = pts.first().copied() {
                                pts.push(first);
                            }
                        }
                        root.draw(&PathElement::new(pts, style)).map_err(e)?;
                    }
                }
                for c in &ent.cubes {
                    let pose = planar(&c.pose);
                    let (hx, hy) = c
                        .size
                        .as_ref()
                        .map_or((0.1, 0.1), |s| (0.5 * s.x, 0.5 * s.y));
                    let corners: Vec<(i32, i32)> = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
                        .iter()
                        .map(|&(x, y)| to_px(pose, x, y))
                        .collect();
                    root.draw(&Polygon::new(corners, colour(&c.color).filled()))
                        .map_err(e)?;
                }
                for a in &ent.arrows {
                    let pose = planar(&a.pose);
                    let len = a.shaft_length + a.head_length;
                    let tip = to_px(pose, len, 0.0);
                    let style = colour(&a.color).stroke_width(3);
                    root.draw(&PathElement::new(vec![to_px(pose, 0.0, 0.0), tip], style))
                        .map_err(e)?;
                    let head = a.head_diameter * 0.5;
                    root.draw(&Polygon::new(
                        vec![
                            tip,
                            to_px(pose, a.shaft_length, head),
                            to_px(pose, a.shaft_length, -head),
                        ],
                        colour(&a.color).filled(),
                    ))
                    .map_err(e)?;
                }
                for t in &ent.texts {
                    let pose = planar(&t.pose);
                    let (x, y) = to_px(pose, 0.0, 0.0);
                    if !visible((x, y)) {
                        continue;
                    }
                    root.draw(&Text::new(
                        t.text.clone(),
                        (x + 6, y - 16),
                        ("sans-serif", 12).into_font().color(&colour(&t.color)),
                    ))
                    .map_err(e)?;
                }
            }

            // The scan, in `base` at the lidar's mounting pose.
            if let (Some(s), Some(base)) = (&self.scan, self.base_in_map) {
                let laser = compose(base, planar(&s.pose));
                let n = s.ranges.len().max(1);
                for (i, &r) in s.ranges.iter().enumerate() {
                    if !(r.is_finite() && r > 0.0 && r < 1e3) {
                        continue;
                    }
                    let a = s.start_angle + (s.end_angle - s.start_angle) * i as f64 / n as f64;
                    let p = compose(laser, [r * a.cos(), r * a.sin(), 0.0]);
                    let q = px(p[0], p[1]);
                    if visible(q) {
                        root.draw(&Circle::new(q, 2, RGBColor(0, 160, 80).filled()))
                            .map_err(e)?;
                    }
                }
            }

            // A scale bar and the caption.
            let bar_m = if half_w > 6.0 { 5.0 } else { 1.0 };
            let y = map_h as i32 - 14;
            root.draw(&PathElement::new(
                vec![(14, y), (14 + (bar_m * scale) as i32, y)],
                BLACK.stroke_width(3),
            ))
            .map_err(e)?;
            root.draw(&Text::new(
                format!("{bar_m} m"),
                (16, y - 18),
                ("sans-serif", 12).into_font(),
            ))
            .map_err(e)?;
            root.draw(&Rectangle::new(
                [(0, map_h as i32), (width_px as i32, height_px as i32)],
                RGBColor(245, 245, 248).filled(),
            ))
            .map_err(e)?;
            let mut legend = String::new();
            let _ = write!(
                legend,
                "map (grey), scan (green), particles (red), route (blue), trajectory (orange), decision points (yellow), goal (green arrow), robot, person and leash"
            );
            root.draw(&Text::new(
                legend,
                (10, map_h as i32 + 8),
                ("sans-serif", 12).into_font().color(&RGBColor(80, 80, 80)),
            ))
            .map_err(e)?;
            for (k, line) in self.caption.iter().enumerate() {
                root.draw(&Text::new(
                    line.clone(),
                    (10, map_h as i32 + 28 + 18 * k as i32),
                    ("monospace", 12).into_font(),
                ))
                .map_err(e)?;
            }
            root.present().map_err(e)?;
        }
        Ok(svg)
    }
}
