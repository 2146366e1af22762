//! `decisions`: decision points for a building of your own (docs/your-building.md).
//!
//!   decisions draft maps/office.yaml --output maps/office.decisions.yaml --picture draft.svg
//!   decisions check maps/office.decisions.yaml

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use occupancy_map::decisions::{Choice, DecisionMap, Target};
use occupancy_map::draft::{Draft, DraftConfig, FloorGraph, GAP};
use occupancy_map::OccupancyMap;

mod picture;

/// Decision points (the places where the person on the leash chooses the way) for any
/// map_server map: draft them from the map's free space, check a file before a walk.
#[derive(Debug, Parser)]
#[command(version, about, verbatim_doc_comment)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Propose a decision-point file for a map: junctions, corners and doorways found on the
    /// skeleton of the floor the robot fits on, each with an arrival along every arm and the
    /// exits (left, right, straight on) the other arms give; dead ends and rooms as goals.
    /// What the map cannot say (every name, and any exit whose side the angle leaves in
    /// doubt) is marked FILL IN, which `decisions check` refuses until a person fills it.
    Draft {
        /// A map_server YAML (any ROS mapping tool writes one).
        map: PathBuf,
        /// Write the draft here instead of standard output.
        #[arg(long, short)]
        output: Option<PathBuf>,
        /// Also draw the map, the skeleton's ways and the proposed points as an SVG.
        #[arg(long)]
        picture: Option<PathBuf>,
        /// Floor nearer a wall than this is not walkable (m): the robot's half width and a
        /// margin.
        #[arg(long, default_value_t = DraftConfig::default().clearance_m)]
        clearance_m: f64,
        /// A branch counts as a way when it reaches this far (m) beyond its junction's
        /// clearance; shorter ones (a room's corners, a bay) are dropped.
        #[arg(long, default_value_t = DraftConfig::default().spur_m)]
        spur_m: f64,
        /// A way that bends more than this (degrees) has a corner.
        #[arg(long, default_value_t = DraftConfig::default().corner_deg)]
        corner_deg: f64,
    },
    /// Load a decision-point file as the guide and the evaluations do (every field, each
    /// point and goal in free space, left exits on the left), and print what it holds: the
    /// points, their arrivals and exits, the goals, and points no exit leads to.
    Check {
        file: PathBuf,
        /// The map it belongs to (default: the file's `map`, else NAME.yaml beside it).
        #[arg(long)]
        map: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("decisions: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Draft {
            map,
            output,
            picture,
            clearance_m,
            spur_m,
            corner_deg,
        } => {
            anyhow::ensure!(
                clearance_m > 0.0 && spur_m >= 0.0 && corner_deg > 0.0 && corner_deg < 180.0,
                "--clearance-m must be positive, --spur-m at least 0, --corner-deg within (0, 180)"
            );
            let grid = OccupancyMap::load(&map)?;
            let cfg = DraftConfig {
                clearance_m,
                spur_m,
                corner_deg,
                ..DraftConfig::default()
            };
            let graph = FloorGraph::of(&grid, &cfg);
            let draft = Draft::from_graph(&graph);
            let map_name = match &output {
                // The file names its map relative to itself, as the loader resolves it.
                Some(out) => relative_to(&map, out.parent().unwrap_or(Path::new("."))),
                None => map
                    .file_name()
                    .map_or_else(String::new, |f| f.to_string_lossy().into_owned()),
            };
            let yaml = draft.to_yaml(&map_name);
            match &output {
                Some(out) => std::fs::write(out, &yaml)
                    .with_context(|| format!("writing {}", out.display()))?,
                None => print!("{yaml}"),
            }
            if let Some(svg) = &picture {
                std::fs::write(svg, picture::draw(&grid, &graph, &draft))
                    .with_context(|| format!("writing {}", svg.display()))?;
            }
            let goals = graph
                .places
                .iter()
                .filter(|p| p.kind == occupancy_map::draft::PlaceKind::End)
                .count();
            eprintln!(
                "decisions draft: {} points ({} junctions, {} doorways, {} corners), {goals} goals, {} ways on {}; {} exits of unsure side or left out (named in the file); fill in every `{GAP}`, then `decisions check`",
                draft.points.len(),
                count(&draft, occupancy_map::draft::PlaceKind::Junction),
                count(&draft, occupancy_map::draft::PlaceKind::Door),
                count(&draft, occupancy_map::draft::PlaceKind::Corner),
                graph.ways.len(),
                map.display(),
                draft.unsure_exits
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Check { file, map } => {
            let map = match map {
                Some(m) => m,
                None => DecisionMap::map_named(&file)?.unwrap_or_else(|| beside(&file)),
            };
            let grid = OccupancyMap::load(&map)
                .with_context(|| format!("the map of {}", file.display()))?;
            let d = match DecisionMap::load(&file, &grid) {
                Ok(d) => d,
                Err(e) => {
                    println!("decisions check {}: FAILED: {e}", file.display());
                    return Ok(ExitCode::from(1));
                }
            };
            print!("{}", report(&d));
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn count(d: &Draft, kind: occupancy_map::draft::PlaceKind) -> usize {
    d.points.iter().filter(|p| p.kind == kind).count()
}

/// `NAME.decisions.yaml` -> `NAME.yaml` beside it.
fn beside(file: &Path) -> PathBuf {
    let name = file
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    file.with_file_name(name.replace(".decisions.yaml", ".yaml"))
}

/// `path` as seen from `dir` (both as given, made absolute through the working directory).
fn relative_to(path: &Path, dir: &Path) -> String {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (p, d) = (abs(path), abs(dir));
    let (pc, dc): (Vec<_>, Vec<_>) = (p.components().collect(), d.components().collect());
    let common = pc.iter().zip(&dc).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..dc.len() {
        out.push("..");
    }
    for c in &pc[common..] {
        out.push(c);
    }
    out.display().to_string()
}

/// What a loaded file holds, for a person to read.
fn report(d: &DecisionMap) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let target = |t: Target| match t {
        Target::Point(id) => format!("point {id}"),
        Target::Goal { x_m, y_m } => format!("goal ({x_m:.1}, {y_m:.1})"),
    };
    let mut goals: Vec<(f64, f64, String)> = Vec::new();
    let mut reached: std::collections::BTreeSet<u32> = Default::default();
    let mut arrivals = 0;
    for p in &d.points {
        let _ = writeln!(
            s,
            "point {} \"{}\" at ({:.1}, {:.1}), radius {:.1} m",
            p.id, p.name, p.x_m, p.y_m, p.radius_m
        );
        for a in &p.arrivals {
            arrivals += 1;
            let mut exits = Vec::new();
            for (label, c) in [
                ("left", Choice::Left),
                ("straight", Choice::Straight),
                ("right", Choice::Right),
            ] {
                if let Some(e) = a.exit(c) {
                    exits.push(format!("{label} -> {}", target(e.target)));
                    match e.target {
                        Target::Point(id) => {
                            reached.insert(id);
                        }
                        Target::Goal { x_m, y_m } => {
                            if !goals.iter().any(|g| (g.0 - x_m).hypot(g.1 - y_m) < 0.1) {
                                goals.push((x_m, y_m, e.name.clone()));
                            }
                        }
                    }
                }
            }
            let waits = if a.straight.is_none() {
                " (no tug: waits for one)"
            } else {
                ""
            };
            let _ = writeln!(
                s,
                "  arriving at {:>4.0} deg: {}{waits}",
                a.heading_rad.to_degrees(),
                exits.join(", ")
            );
        }
    }
    for (x, y, name) in &goals {
        let _ = writeln!(s, "goal ({x:.1}, {y:.1}) \"{name}\"");
    }
    let unreached: Vec<String> = d
        .points
        .iter()
        .filter(|p| !reached.contains(&p.id))
        .map(|p| p.id.to_string())
        .collect();
    if !unreached.is_empty() {
        let _ = writeln!(
            s,
            "note: no exit leads to point(s) {} (a walk can only start there)",
            unreached.join(", ")
        );
    }
    let _ = writeln!(
        s,
        "decisions check {}: ok, {} points, {arrivals} arrivals, {} goals",
        d.source.display(),
        d.points.len(),
        goals.len()
    );
    s
}
