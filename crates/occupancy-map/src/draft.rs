//! Drafting decision points from a map's free space: the junctions, corners and doorways of
//! a building, each with its arms, for a person to complete (`decisions draft`).
//!
//! The way through a building is the skeleton of the floor the robot fits on: the free
//! space eroded by the robot's clearance (so alcoves, niches and gaps it cannot pass drop
//! out), thinned to lines one cell wide (Zhang-Suen). Where three or more lines meet is a
//! junction; where a line ends, a dead end or a room (a goal); where a line bends sharply, a
//! corner. Short spurs (a room's corners, a bay off a corridor) are pruned: a branch counts
//! as a way when it reaches `spur_m` beyond the clearance at its junction. A junction whose
//! arm passes a narrow place on its way to a dead end is a doorway (a room's door).
//!
//! What the map cannot say is left for a person, marked [`GAP`]: what each place is called,
//! and an exit whose side (left, right, straight on) is not clear from the angle.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt::Write as _;

use crate::distance::DistanceField;
use crate::{Cell, OccupancyMap};

/// The mark on what a draft leaves for a person; the loader refuses a file that still has
/// one (`decisions check`).
pub const GAP: &str = "FILL IN";

/// How a draft reads a map.
#[derive(Debug, Clone, Copy)]
pub struct DraftConfig {
    /// Floor nearer a wall than this is not walkable (the robot's half width and a margin).
    pub clearance_m: f64,
    /// A branch is a way when it reaches this far beyond its junction's clearance.
    pub spur_m: f64,
    /// Tolerance of the lines' simplification (Douglas-Peucker).
    pub simplify_m: f64,
    /// A line bending more than this within `simplify_m` of a straight one is a corner.
    pub corner_deg: f64,
    /// An arm narrower than this (its least clearance, m) on the way to a dead end is a door.
    pub door_clearance_m: f64,
    /// Bends where the walls are farther than this (m) are a room's, not a corridor's corner.
    pub corner_max_clearance_m: f64,
}

impl Default for DraftConfig {
    fn default() -> Self {
        Self {
            clearance_m: 0.3,
            spur_m: 1.2,
            simplify_m: 0.3,
            corner_deg: 50.0,
            door_clearance_m: 0.6,
            corner_max_clearance_m: 1.5,
        }
    }
}

/// What a place on the skeleton is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlaceKind {
    /// Three or more ways meet.
    Junction,
    /// A junction with a door on one arm.
    Door,
    /// A line bends.
    Corner,
    /// A line ends: a dead end or a room.
    End,
}

/// One node of the skeleton's graph.
#[derive(Debug, Clone)]
pub struct Place {
    pub x_m: f64,
    pub y_m: f64,
    pub kind: PlaceKind,
    /// Distance to the nearest wall or unknown space.
    pub clearance_m: f64,
}

/// One line of the skeleton between two places.
#[derive(Debug, Clone)]
pub struct Way {
    pub from: usize,
    pub to: usize,
    /// World points from `from` to `to`, simplified.
    pub path: Vec<(f64, f64)>,
    pub length_m: f64,
    /// Least clearance along it.
    pub min_clearance_m: f64,
}

/// The floor's graph: places and the ways between them.
#[derive(Debug, Clone, Default)]
pub struct FloorGraph {
    pub places: Vec<Place>,
    pub ways: Vec<Way>,
}

/// One exit of a drafted arrival.
#[derive(Debug, Clone, PartialEq)]
pub struct DraftExit {
    /// A decision point's id, or a goal's position.
    pub point: Option<u32>,
    pub goal: Option<(f64, f64)>,
    /// A goal's name; a gap where the draft could not tell the side.
    pub name: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct DraftArrival {
    pub heading_deg: f64,
    pub left: Option<DraftExit>,
    pub right: Option<DraftExit>,
    pub straight: Option<DraftExit>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct DraftPoint {
    pub id: u32,
    pub kind: PlaceKind,
    /// What the draft left out at this point, for the person filling it in.
    pub notes: Vec<String>,
    pub x_m: f64,
    pub y_m: f64,
    pub radius_m: f64,
    pub arrivals: Vec<DraftArrival>,
}

/// A proposed decision-point file.
#[derive(Debug, Clone, Default)]
pub struct Draft {
    pub points: Vec<DraftPoint>,
    /// Exits the draft could not place on a side, and ways it left out, named in the file.
    pub unsure_exits: usize,
}

const NEIGHBOURS: [(i64, i64); 8] = [
    (0, 1),
    (1, 1),
    (1, 0),
    (1, -1),
    (0, -1),
    (-1, -1),
    (-1, 0),
    (-1, 1),
];

/// Zhang-Suen thinning of a row-major mask, in place.
fn thin(mask: &mut [bool], w: usize, h: usize) {
    let at = |m: &[bool], c: i64, r: i64| -> bool {
        c >= 0 && r >= 0 && (c as usize) < w && (r as usize) < h && m[r as usize * w + c as usize]
    };
    loop {
        let mut changed = false;
        for pass in 0..2 {
            let mut remove = Vec::new();
            for r in 0..h as i64 {
                for c in 0..w as i64 {
                    if !mask[r as usize * w + c as usize] {
                        continue;
                    }
                    // P2..P9 clockwise from north.
                    let p: Vec<bool> = NEIGHBOURS
                        .iter()
                        .map(|(dc, dr)| at(mask, c + dc, r + dr))
                        .collect();
                    let b = p.iter().filter(|x| **x).count();
                    if !(2..=6).contains(&b) {
                        continue;
                    }
                    let a = (0..8).filter(|&i| !p[i] && p[(i + 1) % 8]).count();
                    if a != 1 {
                        continue;
                    }
                    // North 0, east 2, south 4, west 6.
                    let ok = if pass == 0 {
                        !(p[2] && p[4] && (p[0] || p[6]))
                    } else {
                        !(p[0] && p[6] && (p[2] || p[4]))
                    };
                    if ok {
                        remove.push(r as usize * w + c as usize);
                    }
                }
            }
            changed |= !remove.is_empty();
            for i in remove {
                mask[i] = false;
            }
        }
        if !changed {
            return;
        }
    }
}

/// Douglas-Peucker simplification of a polyline.
fn simplify(points: &[(f64, f64)], tolerance: f64) -> Vec<(f64, f64)> {
    if points.len() < 3 {
        return points.to_vec();
    }
    let (a, b) = (points[0], points[points.len() - 1]);
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len = dx.hypot(dy);
    let dist = |p: &(f64, f64)| {
        if len < 1e-9 {
            (p.0 - a.0).hypot(p.1 - a.1)
        } else {
            ((p.0 - a.0) * dy - (p.1 - a.1) * dx).abs() / len
        }
    };
    let (i, d) = points[1..points.len() - 1]
        .iter()
        .enumerate()
        .map(|(i, p)| (i + 1, dist(p)))
        .fold((0, -1.0), |best, x| if x.1 > best.1 { x } else { best });
    if d <= tolerance {
        return vec![a, b];
    }
    let mut left = simplify(&points[..=i], tolerance);
    let right = simplify(&points[i..], tolerance);
    left.pop();
    left.extend(right);
    left
}

fn path_length(p: &[(f64, f64)]) -> f64 {
    p.windows(2)
        .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
        .sum()
}

impl FloorGraph {
    /// The skeleton's graph of `map`'s walkable floor.
    pub fn of(map: &OccupancyMap, cfg: &DraftConfig) -> Self {
        let (w, h) = (map.width, map.height);
        let blocked: Vec<bool> = map.cells.iter().map(|c| *c != Cell::Free).collect();
        let field = DistanceField::from_occupied(w, h, &blocked, map.resolution_m, 10.0);
        let clear = |i: usize| field.at_cell((i % w) as i64, (i / w) as i64);
        let mut skel: Vec<bool> = (0..w * h)
            .map(|i| !blocked[i] && clear(i) >= cfg.clearance_m)
            .collect();
        thin(&mut skel, w, h);
        let on = |c: i64, r: i64| {
            c >= 0
                && r >= 0
                && (c as usize) < w
                && (r as usize) < h
                && skel[r as usize * w + c as usize]
        };
        let degree = |c: i64, r: i64| {
            NEIGHBOURS
                .iter()
                .filter(|(dc, dr)| on(c + dc, r + dr))
                .count()
        };
        // Places: clusters of junction and end cells (a thinned crossing is often several
        // cells, and a staircase in a line reads as a junction: merged and, with two ways,
        // dissolved below).
        let mut cluster_of: HashMap<(i64, i64), usize> = HashMap::new();
        let mut clusters: Vec<Vec<(i64, i64)>> = Vec::new();
        for r in 0..h as i64 {
            for c in 0..w as i64 {
                if !on(c, r) || cluster_of.contains_key(&(c, r)) {
                    continue;
                }
                let d = degree(c, r);
                if d == 2 {
                    continue;
                }
                // Flood over nearby node cells (within 2 cells).
                let id = clusters.len();
                let mut members = vec![(c, r)];
                cluster_of.insert((c, r), id);
                let mut k = 0;
                while k < members.len() {
                    let (mc, mr) = members[k];
                    k += 1;
                    for dr in -2..=2 {
                        for dc in -2..=2 {
                            let q = (mc + dc, mr + dr);
                            if on(q.0, q.1) && degree(q.0, q.1) != 2 && !cluster_of.contains_key(&q)
                            {
                                cluster_of.insert(q, id);
                                members.push(q);
                            }
                        }
                    }
                }
                clusters.push(members);
            }
        }
        let world = |(c, r): (i64, i64)| map.cell_center(c, r);
        let mut places: Vec<Place> = clusters
            .iter()
            .map(|m| {
                let n = m.len() as f64;
                let (sx, sy) = m
                    .iter()
                    .map(|&p| world(p))
                    .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
                let best = m
                    .iter()
                    .map(|&(c, r)| field.at_cell(c, r))
                    .fold(0.0, f64::max);
                Place {
                    x_m: sx / n,
                    y_m: sy / n,
                    kind: PlaceKind::Junction,
                    clearance_m: best,
                }
            })
            .collect();
        // Ways: walk each line from a place to the next.
        let mut walked: HashSet<(i64, i64)> = HashSet::new();
        let mut ways: Vec<Way> = Vec::new();
        for (id, members) in clusters.iter().enumerate() {
            for &(c, r) in members {
                for (dc, dr) in NEIGHBOURS {
                    let first = (c + dc, r + dr);
                    if !on(first.0, first.1)
                        || cluster_of.contains_key(&first)
                        || walked.contains(&first)
                    {
                        continue;
                    }
                    let mut cells = vec![(c, r), first];
                    walked.insert(first);
                    let mut min_clear = field.at_cell(first.0, first.1);
                    let end = loop {
                        let cur = *cells.last().expect("two cells");
                        let prev = cells[cells.len() - 2];
                        // A place next to this cell ends the way (not the one it left from
                        // within its first cells).
                        let near_place = NEIGHBOURS.iter().find_map(|(dc, dr)| {
                            let q = (cur.0 + dc, cur.1 + dr);
                            cluster_of
                                .get(&q)
                                .filter(|&&p| p != id || cells.len() > 6)
                                .map(|&p| (p, q))
                        });
                        if let Some((p, q)) = near_place {
                            cells.push(q);
                            break Some(p);
                        }
                        let next = NEIGHBOURS
                            .iter()
                            .map(|(dc, dr)| (cur.0 + dc, cur.1 + dr))
                            .filter(|q| *q != prev && on(q.0, q.1) && !walked.contains(q))
                            // Orthogonal steps first: a diagonal would skip a corner cell.
                            .min_by_key(|q| (q.0 - cur.0).abs() + (q.1 - cur.1).abs());
                        match next {
                            Some(q) => {
                                walked.insert(q);
                                min_clear = min_clear.min(field.at_cell(q.0, q.1));
                                cells.push(q);
                            }
                            None => break None,
                        }
                    };
                    let Some(to) = end else { continue };
                    if to == id && cells.len() < 20 {
                        continue;
                    }
                    let mut path: Vec<(f64, f64)> = cells.iter().map(|&p| world(p)).collect();
                    path[0] = (places[id].x_m, places[id].y_m);
                    *path.last_mut().expect("cells") = (places[to].x_m, places[to].y_m);
                    ways.push(Way {
                        from: id,
                        to,
                        length_m: path_length(&path),
                        path,
                        min_clearance_m: min_clear,
                    });
                }
            }
        }
        let mut g = FloorGraph {
            places: std::mem::take(&mut places),
            ways,
        };
        g.prune(cfg);
        g.rooms_to_their_middle(|x, y| field.at(map, x, y));
        g.split_corners(cfg, |x, y| field.at(map, x, y));
        g.classify(cfg);
        g
    }

    fn degree(&self, p: usize) -> usize {
        self.ways
            .iter()
            .map(|w| usize::from(w.from == p) + usize::from(w.to == p))
            .sum()
    }

    /// Removes short spurs and dissolves places with two ways until nothing changes.
    fn prune(&mut self, cfg: &DraftConfig) {
        loop {
            let mut changed = false;
            // Spurs: a way from a junction to an end, shorter than the junction's clearance
            // and `spur_m`.
            let mut remove: Vec<usize> = Vec::new();
            for (i, w) in self.ways.iter().enumerate() {
                for (end, junction) in [(w.to, w.from), (w.from, w.to)] {
                    if end != junction
                        && self.degree(end) == 1
                        && self.degree(junction) >= 3
                        && w.length_m < self.places[junction].clearance_m + cfg.spur_m
                    {
                        remove.push(i);
                        break;
                    }
                }
            }
            // The shortest first: two spurs of one junction may not both go (the longer
            // may be the way on once the other is gone).
            remove.sort_by(|a, b| self.ways[*a].length_m.total_cmp(&self.ways[*b].length_m));
            if let Some(&i) = remove.first() {
                self.ways.remove(i);
                changed = true;
            }
            // Two ways through a place: one way.
            for p in 0..self.places.len() {
                let touching: Vec<usize> = (0..self.ways.len())
                    .filter(|&i| self.ways[i].from == p || self.ways[i].to == p)
                    .collect();
                if touching.len() != 2 || self.ways[touching[0]].from == self.ways[touching[0]].to {
                    continue;
                }
                let oriented = |w: &Way, into_p: bool| -> Way {
                    // `into_p`: the way as ending at p.
                    if (w.to == p) == into_p {
                        w.clone()
                    } else {
                        let mut r = w.clone();
                        std::mem::swap(&mut r.from, &mut r.to);
                        r.path.reverse();
                        r
                    }
                };
                let a = oriented(&self.ways[touching[0]], true);
                let b = oriented(&self.ways[touching[1]], false);
                if a.from == p && b.to == p {
                    continue; // a loop through p alone
                }
                let mut path = a.path.clone();
                path.extend_from_slice(&b.path[1..]);
                let merged = Way {
                    from: a.from,
                    to: b.to,
                    length_m: path_length(&path),
                    path,
                    min_clearance_m: a.min_clearance_m.min(b.min_clearance_m),
                };
                self.ways.remove(touching[1]);
                self.ways.remove(touching[0]);
                self.ways.push(merged);
                changed = true;
            }
            if !changed {
                break;
            }
        }
        // Places no way reaches any more are dropped, the ways renumbered.
        let used: Vec<usize> = (0..self.places.len())
            .filter(|&p| self.degree(p) > 0)
            .collect();
        let renumber: HashMap<usize, usize> =
            used.iter().enumerate().map(|(n, &p)| (p, n)).collect();
        self.places = used.iter().map(|&p| self.places[p].clone()).collect();
        for w in &mut self.ways {
            w.from = renumber[&w.from];
            w.to = renumber[&w.to];
        }
    }

    /// A way that widens past its narrowest place into a room ends in the room's middle (the
    /// widest place beyond the door), not at the tip of whatever line the thinning left in
    /// it: that is where a walk to the room should end.
    fn rooms_to_their_middle(&mut self, clearance: impl Fn(f64, f64) -> f64) {
        let places = self.places.len();
        for p in 0..places {
            if self.degree(p) != 1 {
                continue;
            }
            let Some(w) = self.ways.iter_mut().find(|w| w.from == p || w.to == p) else {
                continue;
            };
            if w.to != p {
                std::mem::swap(&mut w.from, &mut w.to);
                w.path.reverse();
            }
            let c: Vec<f64> = w.path.iter().map(|&(x, y)| clearance(x, y)).collect();
            // The widest place on the way, and the narrowest before it (a door).
            let Some(widest) = (1..c.len()).max_by(|&a, &b| c[a].total_cmp(&c[b])) else {
                continue;
            };
            let Some(narrow) = (1..=widest).min_by(|&a, &b| c[a].total_cmp(&c[b])) else {
                continue;
            };
            if c[widest] > c[narrow] + 0.4 && widest + 1 < c.len() {
                w.path.truncate(widest + 1);
                w.length_m = path_length(&w.path);
                let (x, y) = w.path[widest];
                self.places[p].x_m = x;
                self.places[p].y_m = y;
                self.places[p].clearance_m = c[widest];
            }
        }
    }

    /// Simplifies each way and puts a corner where it bends sharply.
    fn split_corners(&mut self, cfg: &DraftConfig, clearance: impl Fn(f64, f64) -> f64) {
        let mut out = Vec::new();
        for w in std::mem::take(&mut self.ways) {
            let simple = simplify(&w.path, cfg.simplify_m);
            let mut start = 0;
            let mut from = w.from;
            for i in 1..simple.len().saturating_sub(1) {
                let (a, b, c) = (simple[i - 1], simple[i], simple[i + 1]);
                let h1 = (b.1 - a.1).atan2(b.0 - a.0);
                let h2 = (c.1 - b.1).atan2(c.0 - b.0);
                let turn = crate::wrap_angle(h2 - h1).abs().to_degrees();
                // A bend at the very end of a way is the junction's own shape.
                let far_enough =
                    path_length(&simple[..=i]) > 1.0 && path_length(&simple[i..]) > 1.0;
                // In a room the thinned line wanders; a corner is a corridor's.
                let corridor = clearance(b.0, b.1) <= cfg.corner_max_clearance_m;
                if turn > cfg.corner_deg && far_enough && corridor {
                    let id = self.places.len();
                    self.places.push(Place {
                        x_m: b.0,
                        y_m: b.1,
                        kind: PlaceKind::Corner,
                        clearance_m: 0.0,
                    });
                    let path = simple[start..=i].to_vec();
                    out.push(Way {
                        from,
                        to: id,
                        length_m: path_length(&path),
                        path,
                        min_clearance_m: w.min_clearance_m,
                    });
                    start = i;
                    from = id;
                }
            }
            let path = simple[start..].to_vec();
            out.push(Way {
                from,
                to: w.to,
                length_m: path_length(&path),
                path,
                min_clearance_m: w.min_clearance_m,
            });
        }
        self.ways = out;
    }

    fn classify(&mut self, cfg: &DraftConfig) {
        for p in 0..self.places.len() {
            let d = self.degree(p);
            let kind = self.places[p].kind;
            self.places[p].kind = match (kind, d) {
                (_, 1) => PlaceKind::End,
                (PlaceKind::Corner, _) => PlaceKind::Corner,
                _ => {
                    let door = self.ways.iter().any(|w| {
                        let other = if w.from == p {
                            w.to
                        } else if w.to == p {
                            w.from
                        } else {
                            return false;
                        };
                        w.min_clearance_m < cfg.door_clearance_m && self.degree(other) == 1
                    });
                    if door {
                        PlaceKind::Door
                    } else {
                        PlaceKind::Junction
                    }
                }
            };
        }
    }

    /// The directions (rad) in which the ways leave a place, with the place each leads to.
    fn arms(&self, p: usize) -> Vec<(f64, usize)> {
        let here = (self.places[p].x_m, self.places[p].y_m);
        let mut arms = Vec::new();
        for w in &self.ways {
            let (path, other): (Vec<(f64, f64)>, usize) = if w.from == p {
                (w.path.clone(), w.to)
            } else if w.to == p {
                (w.path.iter().rev().copied().collect(), w.from)
            } else {
                continue;
            };
            // The first point of the line 1 m out (or its end).
            let toward = path
                .iter()
                .find(|q| (q.0 - here.0).hypot(q.1 - here.1) >= 1.0)
                .or(path.last())
                .copied()
                .unwrap_or(here);
            arms.push(((toward.1 - here.1).atan2(toward.0 - here.0), other));
        }
        arms
    }
}

impl Draft {
    /// Decision points for `map`: its junctions, doors and corners, numbered from the
    /// south-west, each with an arrival along every arm and the exits the other arms give.
    pub fn of(map: &OccupancyMap, cfg: &DraftConfig) -> Self {
        let g = FloorGraph::of(map, cfg);
        Self::from_graph(&g)
    }

    pub fn from_graph(g: &FloorGraph) -> Self {
        let mut order: Vec<usize> = (0..g.places.len())
            .filter(|&p| g.places[p].kind != PlaceKind::End)
            .collect();
        order.sort_by(|&a, &b| {
            let (pa, pb) = (&g.places[a], &g.places[b]);
            (pa.y_m.round() as i64, pa.x_m.round() as i64)
                .cmp(&(pb.y_m.round() as i64, pb.x_m.round() as i64))
        });
        let id_of: BTreeMap<usize, u32> = order
            .iter()
            .enumerate()
            .map(|(n, &p)| (p, n as u32 + 1))
            .collect();
        let mut unsure = 0;
        let mut points = Vec::new();
        for &p in &order {
            let place = &g.places[p];
            let arms = g.arms(p);
            let exit_to = |other: usize| -> DraftExit {
                match id_of.get(&other) {
                    Some(&id) => DraftExit {
                        point: Some(id),
                        goal: None,
                        name: String::new(),
                    },
                    None => {
                        let q = &g.places[other];
                        DraftExit {
                            point: None,
                            goal: Some((q.x_m, q.y_m)),
                            name: format!("{GAP}: what is at ({:.1}, {:.1})", q.x_m, q.y_m),
                        }
                    }
                }
            };
            let mut arrivals: Vec<DraftArrival> = Vec::new();
            let mut notes = Vec::new();
            for (i, &(arm, _)) in arms.iter().enumerate() {
                // Arriving along this arm: travelling opposite to it.
                let heading = crate::wrap_angle(arm + std::f64::consts::PI);
                // Two ways in within 30 degrees cannot be told apart by the heading.
                if arrivals.iter().any(|b| {
                    crate::wrap_angle(b.heading_deg.to_radians() - heading).abs()
                        < 30f64.to_radians()
                }) {
                    unsure += 1;
                    notes.push(format!(
                        "a way in at {:.0} degrees is within 30 of another and was left out",
                        heading.to_degrees()
                    ));
                    continue;
                }
                let mut a = DraftArrival {
                    heading_deg: heading.to_degrees().round(),
                    left: None,
                    right: None,
                    straight: None,
                };
                let others: Vec<(f64, usize)> = arms
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .map(|(_, &(dir, other))| {
                        (crate::wrap_angle(dir - heading).to_degrees(), other)
                    })
                    .collect();
                for &(rel, other) in &others {
                    let mut exit = exit_to(other);
                    // The loader judges a side by where the exit leads; a way that bends back
                    // across the heading needs a point on it, or a person's judgement.
                    let (tx, ty) = (g.places[other].x_m, g.places[other].y_m);
                    let to_target =
                        crate::wrap_angle((ty - place.y_m).atan2(tx - place.x_m) - heading)
                            .to_degrees();
                    let side_ok = rel.abs() <= 30.0
                        || (rel > 0.0 && to_target > 10.0 && to_target < 170.0)
                        || (rel < 0.0 && to_target < -10.0 && to_target > -170.0);
                    if !side_ok && rel.abs() < 170.0 {
                        unsure += 1;
                        notes.push(format!(
                            "arriving at {:.0} degrees, a way {:.0} degrees {} bends to ({tx:.1}, {ty:.1}) on the other side and was left out",
                            heading.to_degrees(),
                            rel.abs(),
                            if rel > 0.0 { "left" } else { "right" }
                        ));
                        continue;
                    }
                    let slot = if rel.abs() <= 30.0 {
                        &mut a.straight
                    } else if rel > 0.0 && rel < 170.0 {
                        &mut a.left
                    } else if rel < 0.0 && rel > -170.0 {
                        &mut a.right
                    } else {
                        continue; // back the way it came
                    };
                    let clear_side = rel.abs() <= 20.0 || (rel.abs() >= 45.0 && rel.abs() <= 135.0);
                    if slot.is_some() || !clear_side {
                        unsure += 1;
                        exit.name = format!(
                            "{GAP}: {:.0} degrees {} of the way in: check the side{}",
                            rel.abs(),
                            if rel >= 0.0 { "left" } else { "right" },
                            if slot.is_some() {
                                " (two exits fell on it)"
                            } else {
                                ""
                            }
                        );
                    }
                    if slot.is_none() {
                        *slot = Some(exit);
                    }
                }
                // A corner's only way on is also where no tug leads.
                if others.len() == 1 && a.straight.is_none() {
                    a.straight = a.left.clone().or_else(|| a.right.clone());
                }
                if a.left.is_some() || a.right.is_some() || a.straight.is_some() {
                    arrivals.push(a);
                }
            }
            points.push(DraftPoint {
                id: id_of[&p],
                kind: place.kind,
                notes,
                x_m: place.x_m,
                y_m: place.y_m,
                radius_m: match place.kind {
                    PlaceKind::Door => 1.5,
                    _ => (place.clearance_m + 1.0).clamp(1.5, 2.0),
                },
                arrivals,
            });
        }
        Draft {
            points,
            unsure_exits: unsure,
        }
    }

    /// The draft as a decision-point file (crate::decisions' format), gaps marked.
    pub fn to_yaml(&self, map_file: &str) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Decision points of {map_file}, drafted by `decisions draft` from the map's free space.\n\
             # Fill in every `{GAP}` (what a person calls each place, and any exit whose side the\n\
             # draft could not tell), delete what is not a real choice, then `decisions check`.\n\
             # Headings in degrees, map frame: 0 east, 90 north, 180 west, -90 south."
        );
        let _ = writeln!(s, "map: {map_file}\npoints:");
        let fmt_exit = |e: &DraftExit| -> String {
            match (e.point, e.goal) {
                (Some(id), _) if e.name.is_empty() => format!("{{ point: {id} }}"),
                (Some(id), _) => format!("{{ point: {id}, name: \"{}\" }}", e.name),
                (None, Some((x, y))) => {
                    format!("{{ goal: [{x:.2}, {y:.2}], name: \"{}\" }}", e.name)
                }
                _ => "{}".into(),
            }
        };
        for p in &self.points {
            let kind = match p.kind {
                PlaceKind::Junction => "junction",
                PlaceKind::Door => "doorway",
                PlaceKind::Corner => "corner",
                PlaceKind::End => "end",
            };
            let _ = writeln!(s, "  - id: {}", p.id);
            let notes: String = p.notes.iter().map(|n| format!("; {n}")).collect();
            let _ = writeln!(
                s,
                "    name: \"{GAP}: {kind} at ({:.1}, {:.1}){notes}\"",
                p.x_m, p.y_m
            );
            let _ = writeln!(s, "    position: [{:.2}, {:.2}]", p.x_m, p.y_m);
            let _ = writeln!(s, "    radius_m: {:.1}", p.radius_m);
            let _ = writeln!(s, "    arrivals:");
            for a in &p.arrivals {
                // (-180, 180], and no "-0".
                let mut heading = a.heading_deg.round();
                if heading <= -180.0 {
                    heading += 360.0;
                }
                let _ = writeln!(s, "      - heading_deg: {:.0}", heading + 0.0);
                for (key, e) in [
                    ("straight", &a.straight),
                    ("left", &a.left),
                    ("right", &a.right),
                ] {
                    if let Some(e) = e {
                        let _ = writeln!(s, "        {key}: {}", fmt_exit(e));
                    }
                }
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plan drawn in text: '.' free, '#' wall, 0.1 m cells, row 0 the top.
    fn map(rows: &[&str]) -> OccupancyMap {
        OccupancyMap::from_rows(rows, 0.1, [0.0, 0.0, 0.0])
    }

    /// A T: a corridor 1.2 m wide along x (9 m), another down from its middle (4.5 m).
    fn tee() -> OccupancyMap {
        let mut rows = Vec::new();
        for r in 0..70 {
            let mut s = String::new();
            for c in 0..100 {
                let (x, y) = (c as f64 * 0.1 + 0.05, (69 - r) as f64 * 0.1 + 0.05);
                let along = (y - 5.0).abs() < 0.6 && x > 0.5 && x < 9.5;
                let down = (x - 5.0).abs() < 0.6 && y > 0.5 && y < 5.0;
                s.push(if along || down { '.' } else { '#' });
            }
            rows.push(s);
        }
        let refs: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
        map(&refs)
    }

    #[test]
    fn a_tee_has_one_junction_with_three_arms() {
        let d = Draft::of(&tee(), &DraftConfig::default());
        assert_eq!(d.points.len(), 1, "{:?}", d.points);
        let p = &d.points[0];
        assert_eq!(p.kind, PlaceKind::Junction);
        assert!(
            (p.x_m - 5.0).abs() < 0.3 && (p.y_m - 5.0).abs() < 0.3,
            "{p:?}"
        );
        assert_eq!(p.arrivals.len(), 3, "{p:?}");
        // Arriving from the stem (heading north): left is west, right is east, no straight.
        let north = p
            .arrivals
            .iter()
            .find(|a| (a.heading_deg - 90.0).abs() < 15.0)
            .expect("an arrival from the stem");
        assert!(north.straight.is_none());
        let (lx, _) = north.left.as_ref().unwrap().goal.unwrap();
        let (rx, _) = north.right.as_ref().unwrap().goal.unwrap();
        assert!(lx < 3.0 && rx > 7.0, "left {lx}, right {rx}");
        // Arriving eastward: straight on to the east end, right down the stem.
        let east = p
            .arrivals
            .iter()
            .find(|a| a.heading_deg.abs() < 15.0)
            .expect("an eastward arrival");
        assert!(east.straight.as_ref().unwrap().goal.unwrap().0 > 7.0);
        assert!(east.right.as_ref().unwrap().goal.unwrap().1 < 3.0);
        assert!(east.left.is_none());
        assert_eq!(d.unsure_exits, 0);
    }

    #[test]
    fn an_l_has_a_corner_and_the_only_way_on_is_straight() {
        let mut rows = Vec::new();
        for r in 0..70 {
            let mut s = String::new();
            for c in 0..70 {
                let (x, y) = (c as f64 * 0.1 + 0.05, (69 - r) as f64 * 0.1 + 0.05);
                let along = (y - 1.0).abs() < 0.6 && x > 0.3 && x < 6.6;
                let up = (x - 6.0).abs() < 0.6 && y > 0.4 && y < 6.7;
                s.push(if along || up { '.' } else { '#' });
            }
            rows.push(s);
        }
        let refs: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
        let d = Draft::of(&map(&refs), &DraftConfig::default());
        assert_eq!(d.points.len(), 1, "{:?}", d.points);
        let p = &d.points[0];
        assert_eq!(p.kind, PlaceKind::Corner);
        assert!(
            (p.x_m - 6.0).abs() < 0.5 && (p.y_m - 1.0).abs() < 0.5,
            "{p:?}"
        );
        let east = p
            .arrivals
            .iter()
            .find(|a| a.heading_deg.abs() < 20.0)
            .unwrap();
        assert_eq!(east.left, east.straight, "the corner's only way, by either");
        assert!(east.right.is_none());
    }

    #[test]
    fn an_alcove_too_small_to_matter_is_no_junction() {
        // A straight corridor with a 0.5 m bay off it: no decision to make.
        let mut rows = Vec::new();
        for r in 0..30 {
            let mut s = String::new();
            for c in 0..60 {
                let (x, y) = (c as f64 * 0.1 + 0.05, (29 - r) as f64 * 0.1 + 0.05);
                let along = (y - 1.0).abs() < 0.6 && x > 0.3 && x < 5.7;
                let bay = (x - 3.0).abs() < 0.4 && y > 1.0 && y < 2.1;
                s.push(if along || bay { '.' } else { '#' });
            }
            rows.push(s);
        }
        let refs: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
        let d = Draft::of(&map(&refs), &DraftConfig::default());
        assert!(d.points.is_empty(), "{:?}", d.points);
    }

    #[test]
    fn simplify_keeps_the_bend_and_drops_the_wobble() {
        let pts = [(0.0, 0.0), (1.0, 0.05), (2.0, 0.0), (2.0, 1.0), (2.0, 2.0)];
        let s = simplify(&pts, 0.2);
        assert_eq!(s, vec![(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)]);
    }
}
