//! Decision points: the places on a map where the person chooses the way by tugging.
//!
//! A decision-point file sits beside its map (`maps/NAME.decisions.yaml`). Each point has an
//! id, a position and a radius (tugs inside it are acted on), and for each direction the robot
//! may arrive from, the exit taken on a LEFT tug, on a RIGHT tug and on no tug (`straight`:
//! straight on, or the only way). An exit leads to another decision point or to a goal where
//! the walk ends. A missing exit means that way is closed: a tug toward it is refused, and a
//! missing `straight` makes the robot stop at the point and wait for a tug.
//!
//! ```yaml
//! map: hallway.yaml
//! points:
//!   - id: 1
//!     name: west junction
//!     position: [5.0, 10.0]
//!     radius_m: 2.0
//!     arrivals:
//!       - heading_deg: 0          # travelling east (map frame, counter-clockwise from +x)
//!         straight: { point: 4 }
//!         left: { goal: [5.0, 17.0], name: north end }
//!         right: { point: 2 }
//! ```
//!
//! Loading checks every field and names the file, the point and the field on error; checks
//! against the map that every point and goal lies in free space, that every referenced point
//! exists, and that a LEFT exit lies to the left of its arrival heading and a RIGHT exit to
//! the right (the mistake that would lead a person the wrong way).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::{Cell, OccupancyMap};

/// Why a decision-point file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum DecisionError {
    #[error("{}: cannot read: {source}", file.display())]
    Read {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {reason}", file.display())]
    Yaml { file: PathBuf, reason: String },
    #[error("{}: {}`{field}`: {reason}", file.display(), point.map(|p| format!("point {p}: ")).unwrap_or_default())]
    Field {
        file: PathBuf,
        /// The point's id, where the problem belongs to one.
        point: Option<u32>,
        field: String,
        reason: String,
    },
}

/// Where an exit leads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// Another decision point (by id).
    Point(u32),
    /// A place where the walk ends.
    Goal { x_m: f64, y_m: f64 },
}

/// One way out of a decision point.
#[derive(Debug, Clone, PartialEq)]
pub struct Exit {
    pub target: Target,
    /// What a person would call it ("meeting room"), for logs.
    pub name: String,
}

/// The exits for one direction of arrival.
#[derive(Debug, Clone, PartialEq)]
pub struct Arrival {
    /// Direction of travel when arriving, map frame, radians counter-clockwise from +x.
    pub heading_rad: f64,
    pub left: Option<Exit>,
    pub right: Option<Exit>,
    pub straight: Option<Exit>,
}

/// Which exit a choice names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Choice {
    Left,
    Right,
    /// No tug.
    Straight,
}

impl Arrival {
    pub fn exit(&self, choice: Choice) -> Option<&Exit> {
        match choice {
            Choice::Left => self.left.as_ref(),
            Choice::Right => self.right.as_ref(),
            Choice::Straight => self.straight.as_ref(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct DecisionPoint {
    pub id: u32,
    pub name: String,
    pub x_m: f64,
    pub y_m: f64,
    /// Tugs while the robot is this close are acted on.
    pub radius_m: f64,
    pub arrivals: Vec<Arrival>,
}

/// Arrivals more than this far from every declared heading match none.
pub const ARRIVAL_TOLERANCE_RAD: f64 = 60.0 * std::f64::consts::PI / 180.0;

impl DecisionPoint {
    /// The arrival whose heading is nearest `heading_rad`, within [`ARRIVAL_TOLERANCE_RAD`].
    pub fn arrival(&self, heading_rad: f64) -> Option<&Arrival> {
        self.arrivals
            .iter()
            .map(|a| (angle_diff(a.heading_rad, heading_rad).abs(), a))
            .filter(|(d, _)| *d <= ARRIVAL_TOLERANCE_RAD)
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, a)| a)
    }
}

/// The decision points of one map.
#[derive(Debug, Clone)]
pub struct DecisionMap {
    pub points: Vec<DecisionPoint>,
    pub source: PathBuf,
}

impl DecisionMap {
    pub fn point(&self, id: u32) -> Option<&DecisionPoint> {
        self.points.iter().find(|p| p.id == id)
    }

    /// The nearest point ahead of a robot at (x, y) facing `yaw_rad` (within 45 degrees of its
    /// heading) in plain sight on the map: where a walk starts.
    pub fn first_ahead(&self, map: &OccupancyMap, x: f64, y: f64, yaw_rad: f64) -> Option<u32> {
        self.points
            .iter()
            .filter(|q| {
                let bearing = (q.y_m - y).atan2(q.x_m - x);
                let d = (q.x_m - x).hypot(q.y_m - y);
                angle_diff(bearing, yaw_rad).abs() <= std::f64::consts::FRAC_PI_4
                    && map.raycast(x, y, bearing, d).is_none()
            })
            .min_by(|a, b| {
                let da = (a.x_m - x).hypot(a.y_m - y);
                let db = (b.x_m - x).hypot(b.y_m - y);
                da.total_cmp(&db)
            })
            .map(|q| q.id)
    }

    /// The places a walk goes through from (x, y) to `first` and on, taking `choose(point)` at
    /// each point, until it reaches a goal: the route a person's choices make. Errs where a
    /// choice has no exit (a wall, or a T-junction with no turn chosen) or after 50 points.
    pub fn walk(
        &self,
        from: (f64, f64),
        first: u32,
        mut choose: impl FnMut(u32) -> Choice,
    ) -> Result<Vec<Target>, String> {
        let mut out = vec![Target::Point(first)];
        let (mut prev, mut here) = (from, first);
        for _ in 0..50 {
            let q = self
                .point(here)
                .ok_or_else(|| format!("no decision point {here}"))?;
            let heading = (q.y_m - prev.1).atan2(q.x_m - prev.0);
            let arrival = q.arrival(heading).ok_or_else(|| {
                format!(
                    "point {here} ({}): no way in from heading {:.0} deg",
                    q.name,
                    heading.to_degrees()
                )
            })?;
            let choice = choose(here);
            let exit = arrival.exit(choice).ok_or_else(|| {
                format!(
                    "point {here} ({}): no {choice:?} exit arriving at {:.0} deg",
                    q.name,
                    arrival.heading_rad.to_degrees()
                )
            })?;
            out.push(exit.target);
            match exit.target {
                Target::Point(id) => {
                    prev = (q.x_m, q.y_m);
                    here = id;
                }
                Target::Goal { .. } => return Ok(out),
            }
        }
        Err("the walk does not end within 50 decision points".into())
    }

    /// Where a target lies.
    pub fn position(&self, target: Target) -> Option<(f64, f64)> {
        match target {
            Target::Point(id) => self.point(id).map(|p| (p.x_m, p.y_m)),
            Target::Goal { x_m, y_m } => Some((x_m, y_m)),
        }
    }

    /// The decision-point file conventionally beside a map: `NAME.yaml` -> `NAME.decisions.yaml`.
    pub fn path_beside(map_yaml: &Path) -> PathBuf {
        let stem = map_yaml
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        map_yaml.with_file_name(format!("{stem}.decisions.yaml"))
    }

    /// The map a decision-point file names in its `map` key, resolved against the file's
    /// folder (None when it names none).
    pub fn map_named(path: &Path) -> Result<Option<PathBuf>, DecisionError> {
        #[derive(Deserialize)]
        struct MapOnly {
            #[serde(default)]
            map: Option<String>,
        }
        let text = std::fs::read_to_string(path).map_err(|source| DecisionError::Read {
            file: path.into(),
            source,
        })?;
        let raw: MapOnly = serde_yaml_ng::from_str(&text).map_err(|e| DecisionError::Yaml {
            file: path.into(),
            reason: e.to_string(),
        })?;
        Ok(raw
            .map
            .map(|m| path.parent().unwrap_or(Path::new(".")).join(m)))
    }

    /// Loads and checks a decision-point file against its map.
    pub fn load(path: &Path, map: &OccupancyMap) -> Result<Self, DecisionError> {
        let text = std::fs::read_to_string(path).map_err(|source| DecisionError::Read {
            file: path.into(),
            source,
        })?;
        Self::parse(path, &text, map)
    }

    /// Parses and checks file contents (`path` names it in errors).
    pub fn parse(path: &Path, text: &str, map: &OccupancyMap) -> Result<Self, DecisionError> {
        let raw: RawFile = serde_yaml_ng::from_str(text).map_err(|e| DecisionError::Yaml {
            file: path.into(),
            reason: e.to_string(),
        })?;
        let err = |point: Option<u32>, field: String, reason: String| DecisionError::Field {
            file: path.into(),
            point,
            field,
            reason,
        };
        if raw.points.is_empty() {
            return Err(err(None, "points".into(), "no decision points".into()));
        }
        for (i, p) in raw.points.iter().enumerate() {
            if raw.points[..i].iter().any(|q| q.id == p.id) {
                let field = format!("points[{i}].id");
                return Err(err(Some(p.id), field, "used by an earlier point".into()));
            }
        }
        let free = |x: f64, y: f64| map.at(x, y) == Cell::Free;
        let mut points = Vec::with_capacity(raw.points.len());
        for (i, p) in raw.points.iter().enumerate() {
            let id = p.id;
            let at = |f: &str| format!("points[{i}].{f}");
            let [x, y] = p.position;
            if !(x.is_finite() && y.is_finite()) {
                return Err(err(Some(id), at("position"), "must be finite".into()));
            }
            if !free(x, y) {
                return Err(err(
                    Some(id),
                    at("position"),
                    format!("({x}, {y}) is not free space on {}", map.source.display()),
                ));
            }
            if !(p.radius_m > 0.0 && p.radius_m.is_finite()) {
                return Err(err(
                    Some(id),
                    at("radius_m"),
                    format!("{} is not a positive distance", p.radius_m),
                ));
            }
            if let Some(name) = p.name.as_deref().filter(|n| n.contains(crate::draft::GAP)) {
                return Err(err(Some(id), at("name"), gap_left(name)));
            }
            if p.arrivals.is_empty() {
                return Err(err(Some(id), at("arrivals"), "none given".into()));
            }
            let mut arrivals: Vec<Arrival> = Vec::with_capacity(p.arrivals.len());
            for (j, a) in p.arrivals.iter().enumerate() {
                let af = |f: &str| format!("points[{i}].arrivals[{j}].{f}");
                if !a.heading_deg.is_finite() {
                    return Err(err(Some(id), af("heading_deg"), "must be finite".into()));
                }
                let heading_rad = a.heading_deg.to_radians();
                if arrivals
                    .iter()
                    .any(|b| angle_diff(b.heading_rad, heading_rad).abs() < 30f64.to_radians())
                {
                    return Err(err(
                        Some(id),
                        af("heading_deg"),
                        "within 30 degrees of another arrival of this point".into(),
                    ));
                }
                let exit = |given: &Option<RawExit>,
                            name: &str,
                            side: Option<f64>|
                 -> Result<Option<Exit>, DecisionError> {
                    let Some(e) = given else { return Ok(None) };
                    let field = af(name);
                    let target = match (e.point, e.goal) {
                        (Some(pid), None) => {
                            if pid == id {
                                return Err(err(
                                    Some(id),
                                    field + ".point",
                                    "leads back to this point".into(),
                                ));
                            }
                            if !raw.points.iter().any(|q| q.id == pid) {
                                return Err(err(
                                    Some(id),
                                    field + ".point",
                                    format!("no decision point {pid} in this file"),
                                ));
                            }
                            Target::Point(pid)
                        }
                        (None, Some([gx, gy])) => {
                            if !(gx.is_finite() && gy.is_finite() && free(gx, gy)) {
                                return Err(err(
                                    Some(id),
                                    field + ".goal",
                                    format!(
                                        "({gx}, {gy}) is not free space on {}",
                                        map.source.display()
                                    ),
                                ));
                            }
                            Target::Goal { x_m: gx, y_m: gy }
                        }
                        _ => {
                            return Err(err(
                                Some(id),
                                field,
                                "needs exactly one of `point` and `goal`".into(),
                            ))
                        }
                    };
                    let (tx, ty) = match target {
                        Target::Point(pid) => {
                            let q = raw.points.iter().find(|q| q.id == pid).expect("checked");
                            (q.position[0], q.position[1])
                        }
                        Target::Goal { x_m, y_m } => (x_m, y_m),
                    };
                    if let Some(sign) = side {
                        let bearing = (ty - y).atan2(tx - x);
                        let rel = angle_diff(bearing, heading_rad) * sign;
                        if !(rel > 10f64.to_radians() && rel < 170f64.to_radians()) {
                            return Err(err(
                                Some(id),
                                field,
                                format!(
                                    "leads to ({tx}, {ty}), which is not on the {name} of heading {} degrees",
                                    a.heading_deg
                                ),
                            ));
                        }
                    }
                    let name = e.name.clone().unwrap_or_default();
                    if name.contains(crate::draft::GAP) {
                        return Err(err(Some(id), field + ".name", gap_left(&name)));
                    }
                    Ok(Some(Exit { target, name }))
                };
                let left = exit(&a.left, "left", Some(1.0))?;
                let right = exit(&a.right, "right", Some(-1.0))?;
                let straight = exit(&a.straight, "straight", None)?;
                if left.is_none() && right.is_none() && straight.is_none() {
                    return Err(err(
                        Some(id),
                        format!("points[{i}].arrivals[{j}]"),
                        "has no exit: give at least one of left, right, straight".into(),
                    ));
                }
                arrivals.push(Arrival {
                    heading_rad,
                    left,
                    right,
                    straight,
                });
            }
            points.push(DecisionPoint {
                id,
                name: p.name.clone().unwrap_or_else(|| format!("point {id}")),
                x_m: x,
                y_m: y,
                radius_m: p.radius_m,
                arrivals,
            });
        }
        Ok(Self {
            points,
            source: path.into(),
        })
    }
}

fn gap_left(text: &str) -> String {
    format!("`{text}`: a gap `decisions draft` left for a person to fill in")
}

/// a - b wrapped into (-pi, pi].
pub fn angle_diff(a: f64, b: f64) -> f64 {
    crate::wrap_angle(a - b)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    /// The map this file belongs to (informative; the caller passes the map).
    #[serde(default)]
    #[allow(dead_code)]
    map: Option<String>,
    points: Vec<RawPoint>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPoint {
    id: u32,
    #[serde(default)]
    name: Option<String>,
    position: [f64; 2],
    radius_m: f64,
    arrivals: Vec<RawArrival>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArrival {
    heading_deg: f64,
    #[serde(default)]
    left: Option<RawExit>,
    #[serde(default)]
    right: Option<RawExit>,
    #[serde(default)]
    straight: Option<RawExit>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExit {
    #[serde(default)]
    point: Option<u32>,
    #[serde(default)]
    goal: Option<[f64; 2]>,
    #[serde(default)]
    name: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A plus-shaped junction: corridors along x and y through (2, 2), 1 m wide.
    fn plus() -> OccupancyMap {
        let mut rows = Vec::new();
        for r in 0..40 {
            let mut s = String::new();
            for c in 0..40 {
                let (x, y) = (c as f64 * 0.1 + 0.05, (39 - r) as f64 * 0.1 + 0.05);
                let in_x = (y - 2.0).abs() < 0.5;
                let in_y = (x - 2.0).abs() < 0.5;
                s.push(if in_x || in_y { '.' } else { '#' });
            }
            rows.push(s);
        }
        let refs: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
        OccupancyMap::from_rows(&refs, 0.1, [0.0, 0.0, 0.0])
    }

    const GOOD: &str = "
points:
  - id: 1
    position: [2.0, 2.0]
    radius_m: 1.0
    arrivals:
      - heading_deg: 0
        left: { goal: [2.0, 3.8], name: north }
        right: { goal: [2.0, 0.2] }
        straight: { point: 2 }
  - id: 2
    position: [3.7, 2.0]
    radius_m: 0.5
    arrivals:
      - heading_deg: 180
        straight: { point: 1 }
";

    fn parse(text: &str) -> Result<DecisionMap, DecisionError> {
        DecisionMap::parse(Path::new("test.decisions.yaml"), text, &plus())
    }

    #[test]
    fn a_good_file_loads_and_arrivals_match_by_heading() {
        let d = parse(GOOD).unwrap();
        let p = d.point(1).unwrap();
        let a = p.arrival(0.3).expect("0.3 rad is near heading 0");
        assert_eq!(
            a.exit(Choice::Left).unwrap().target,
            Target::Goal { x_m: 2.0, y_m: 3.8 }
        );
        assert_eq!(a.exit(Choice::Straight).unwrap().target, Target::Point(2));
        assert!(
            p.arrival(std::f64::consts::PI).is_none(),
            "no westward arrival"
        );
        assert_eq!(d.position(Target::Point(2)), Some((3.7, 2.0)));
    }

    fn message(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    #[test]
    fn errors_name_the_file_point_and_field() {
        let m = message(&GOOD.replace("{ point: 2 }", "{ point: 9 }"));
        assert!(m.contains("test.decisions.yaml"), "{m}");
        assert!(m.contains("point 1"), "{m}");
        assert!(m.contains("arrivals[0].straight.point"), "{m}");
        assert!(m.contains("no decision point 9"), "{m}");

        let m = message(&GOOD.replace("[2.0, 3.8]", "[0.5, 0.5]"));
        assert!(m.contains("left.goal") && m.contains("not free"), "{m}");

        let m = message(&GOOD.replace("position: [3.7, 2.0]", "position: [0.3, 0.3]"));
        assert!(
            m.contains("point 2") && m.contains("points[1].position"),
            "{m}"
        );

        let m = message(&GOOD.replace("radius_m: 0.5", "radius_m: -1"));
        assert!(m.contains("radius_m"), "{m}");

        let m = message(&GOOD.replace("id: 2", "id: 1"));
        assert!(m.contains("points[1].id"), "{m}");

        let m = message(&GOOD.replace("radius_m: 1.0", "radius_m: 1.0\n    colour: red"));
        assert!(m.contains("colour"), "{m}");

        let m = message(&GOOD.replace("{ goal: [2.0, 0.2] }", "{ goal: [2.0, 0.2], point: 2 }"));
        assert!(m.contains("exactly one"), "{m}");
    }

    #[test]
    fn swapped_left_and_right_are_caught() {
        let swapped = GOOD
            .replace(
                "left: { goal: [2.0, 3.8], name: north }",
                "left: { goal: [2.0, 0.2] }",
            )
            .replace("right: { goal: [2.0, 0.2] }", "right: { goal: [2.0, 3.8] }");
        let m = message(&swapped);
        assert!(m.contains("not on the left"), "{m}");
    }

    #[test]
    fn a_gap_the_draft_left_is_refused_until_filled() {
        let gap = format!("{}: what is at (2.0, 3.8)", crate::draft::GAP);
        let m = message(&GOOD.replace("name: north", &format!("name: \"{gap}\"")));
        assert!(m.contains("left.name") && m.contains("fill in"), "{m}");
        let m = message(&GOOD.replace("  - id: 2\n", &format!("  - id: 2\n    name: \"{gap}\"\n")));
        assert!(m.contains("points[1].name") && m.contains("point 2"), "{m}");
        parse(&GOOD.replace("name: north", "name: \"north stairs\"")).expect("filled in");
    }

    #[test]
    fn an_arrival_without_exits_is_refused() {
        let m = message(&GOOD.replace("        straight: { point: 1 }\n", ""));
        assert!(m.contains("has no exit"), "{m}");
    }

    #[test]
    fn angle_diff_wraps() {
        assert!((angle_diff(3.0, -3.0) - (6.0 - std::f64::consts::TAU)).abs() < 1e-12);
        assert!((angle_diff(0.1, 0.0) - 0.1).abs() < 1e-12);
    }
}
