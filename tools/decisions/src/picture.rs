//! The draft drawn over its map: what a person checks before filling the gaps in.

use occupancy_map::draft::{Draft, FloorGraph, PlaceKind};
use occupancy_map::{Cell, OccupancyMap};
use plotters::prelude::*;

/// An SVG of the map (walls dark, unknown grey), the skeleton's ways (blue), the proposed
/// points by kind with their ids and radii, and the goals (green).
pub fn draw(map: &OccupancyMap, graph: &FloorGraph, draft: &Draft) -> String {
    let (x0, y0, x1, y1) = map.bounds();
    let width_px: u32 = 1000;
    let scale = width_px as f64 / (x1 - x0).max(1e-6);
    let height_px = ((y1 - y0) * scale).ceil().max(50.0) as u32;
    let px = |x: f64, y: f64| -> (i32, i32) {
        (
            ((x - x0) * scale).round() as i32,
            ((y1 - y) * scale).round() as i32,
        )
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width_px, height_px)).into_drawing_area();
        // Drawing into a string cannot fail but for a backend bug; a picture is a courtesy.
        let _ = root.fill(&WHITE);
        for row in 0..map.height {
            let mut col = 0;
            while col < map.width {
                let cell = map.cells[row * map.width + col];
                let run = (col..map.width)
                    .take_while(|&c| map.cells[row * map.width + c] == cell)
                    .count();
                let shade = match cell {
                    Cell::Occupied => Some(RGBColor(40, 40, 45)),
                    Cell::Unknown => Some(RGBColor(225, 225, 225)),
                    Cell::Free => None,
                };
                if let Some(shade) = shade {
                    let a = map.cell_center(col as i64, row as i64);
                    let b = map.cell_center((col + run - 1) as i64, row as i64);
                    let h = map.resolution_m / 2.0;
                    let _ = root.draw(&Rectangle::new(
                        [px(a.0 - h, a.1 + h), px(b.0 + h, b.1 - h)],
                        shade.filled(),
                    ));
                }
                col += run;
            }
        }
        for w in &graph.ways {
            let pts: Vec<(i32, i32)> = w.path.iter().map(|&(x, y)| px(x, y)).collect();
            let _ = root.draw(&PathElement::new(
                pts,
                RGBColor(40, 110, 220).stroke_width(2),
            ));
        }
        for p in graph.places.iter().filter(|p| p.kind == PlaceKind::End) {
            let (cx, cy) = px(p.x_m, p.y_m);
            let _ = root.draw(&Rectangle::new(
                [(cx - 6, cy - 6), (cx + 6, cy + 6)],
                RGBColor(0, 150, 70).filled(),
            ));
        }
        for p in &draft.points {
            let colour = match p.kind {
                PlaceKind::Junction => RGBColor(220, 60, 40),
                PlaceKind::Door => RGBColor(230, 150, 0),
                PlaceKind::Corner => RGBColor(140, 60, 200),
                PlaceKind::End => RGBColor(0, 150, 70),
            };
            let c = px(p.x_m, p.y_m);
            let _ = root.draw(&Circle::new(
                c,
                (p.radius_m * scale).round() as i32,
                colour.stroke_width(1),
            ));
            let _ = root.draw(&Circle::new(c, 7, colour.filled()));
            let _ = root.draw(&Text::new(
                p.id.to_string(),
                (c.0 + 9, c.1 - 18),
                ("sans-serif", 18).into_font().color(&colour),
            ));
        }
        let _ = root.draw(&Text::new(
            format!(
                "decisions draft of {}: junctions red, doorways orange, corners violet, goals green, ways blue",
                map.source.display()
            ),
            (8, 8),
            ("sans-serif", 14).into_font().color(&BLACK),
        ));
        let _ = root.present();
    }
    svg
}
