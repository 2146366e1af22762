//! `decisions draft` against the decision points a person drew by hand for the hallway, and
//! the draft-fill-check round trip a new building goes through.

use std::path::{Path, PathBuf};
use std::process::Command;

use occupancy_map::decisions::DecisionMap;
use occupancy_map::draft::{Draft, DraftConfig, GAP};
use occupancy_map::OccupancyMap;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("se-decisions-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn decisions(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_decisions"))
        .current_dir(root())
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_draft_finds_the_hallways_hand_made_points() {
    let yaml = root().join("maps/hallway.yaml");
    let map = OccupancyMap::load(&yaml).unwrap();
    let hand = DecisionMap::load(&DecisionMap::path_beside(&yaml), &map).unwrap();
    let draft = Draft::of(&map, &DraftConfig::default());
    let found: Vec<(u32, f64)> = hand
        .points
        .iter()
        .map(|h| {
            let d = draft
                .points
                .iter()
                .map(|p| (p.x_m - h.x_m).hypot(p.y_m - h.y_m))
                .fold(f64::INFINITY, f64::min);
            (h.id, d)
        })
        .collect();
    let near = found.iter().filter(|(_, d)| *d <= 1.0).count();
    assert!(
        near >= 8,
        "hand-made points and the nearest drafted one (m): {found:?}; drafted: {:?}",
        draft
            .points
            .iter()
            .map(|p| (
                p.id,
                p.kind,
                (p.x_m * 10.0).round() / 10.0,
                (p.y_m * 10.0).round() / 10.0
            ))
            .collect::<Vec<_>>()
    );
    // And not a junction at every wobble: no more than half as many again as a person drew.
    assert!(
        draft.points.len() <= hand.points.len() * 3 / 2,
        "{} drafted for {} hand-made",
        draft.points.len(),
        hand.points.len()
    );
}

/// Every gap filled as a person would: a name in place of each mark.
fn filled(draft: &str) -> String {
    draft
        .lines()
        .map(|l| match l.find(GAP) {
            Some(i) => {
                let end = l[i..].find('"').map_or(l.len(), |j| i + j);
                format!("{}filled by hand{}", &l[..i], &l[end..])
            }
            None => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn a_draft_fails_the_check_until_its_gaps_are_filled_then_passes() {
    for map in ["maps/hallway.yaml", "maps/office.yaml"] {
        let dir = scratch(map.trim_start_matches("maps/").trim_end_matches(".yaml"));
        let out_file = dir.join("draft.decisions.yaml");
        let svg = dir.join("draft.svg");
        let out = decisions(&[
            "draft",
            map,
            "--output",
            out_file.to_str().unwrap(),
            "--picture",
            svg.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = std::fs::read_to_string(&out_file).unwrap();
        assert!(text.contains(GAP), "{text}");
        assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));

        // The file names its map relative to itself, so the check finds it.
        let check = decisions(&["check", out_file.to_str().unwrap()]);
        let said = String::from_utf8_lossy(&check.stdout);
        assert_eq!(check.status.code(), Some(1), "{said}");
        assert!(
            said.contains("FAILED") && said.contains("fill in"),
            "{said}"
        );

        std::fs::write(&out_file, filled(&text)).unwrap();
        let check = decisions(&["check", out_file.to_str().unwrap()]);
        let said = String::from_utf8_lossy(&check.stdout);
        assert!(check.status.success(), "{map}: {said}\n{}", filled(&text));
        assert!(said.contains(": ok,"), "{said}");
        let _ = std::fs::remove_dir_all(dir);
    }
}

#[test]
fn the_shipped_files_pass_the_check_and_a_broken_one_is_named() {
    for file in ["maps/hallway.decisions.yaml", "maps/office.decisions.yaml"] {
        let out = decisions(&["check", file]);
        let said = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{file}: {said}");
    }
    let dir = scratch("broken");
    let text = std::fs::read_to_string(root().join("maps/office.decisions.yaml")).unwrap();
    let broken = dir.join("office.decisions.yaml");
    // A point moved into a wall.
    let first = text.find("position: [").unwrap();
    let end = first + text[first..].find(']').unwrap() + 1;
    std::fs::write(
        &broken,
        format!("{}position: [0.1, 0.1]{}", &text[..first], &text[end..]),
    )
    .unwrap();
    let map = root().join("maps/office.yaml");
    let out = decisions(&[
        "check",
        broken.to_str().unwrap(),
        "--map",
        map.to_str().unwrap(),
    ]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{said}");
    assert!(
        said.contains("points[0].position") && said.contains("not free"),
        "{said}"
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// The ROS 2 navigation stack's own maps (public field data, not drawn by us): open
/// warehouses with racks, where the draft proposes many points. Whatever it proposes must pass
/// the check once the marked gaps are filled.
#[test]
fn drafts_of_the_nav2_maps_pass_the_check_once_filled() {
    for name in ["depot", "warehouse", "tb3_sandbox"] {
        let Some(map) = shared_data::file_or_skip(
            &format!("maps/{name}.yaml"),
            "drafts_of_the_nav2_maps_pass_the_check_once_filled",
        ) else {
            return;
        };
        let out_dir = scratch(name);
        let out_file = out_dir.join(format!("{name}.decisions.yaml"));
        let out = decisions(&[
            "draft",
            map.to_str().unwrap(),
            "--output",
            out_file.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = std::fs::read_to_string(&out_file).unwrap();
        std::fs::write(&out_file, filled(&text)).unwrap();
        let check = decisions(&[
            "check",
            out_file.to_str().unwrap(),
            "--map",
            map.to_str().unwrap(),
        ]);
        let said = String::from_utf8_lossy(&check.stdout);
        assert!(check.status.success(), "{name}: {said}");
        let _ = std::fs::remove_dir_all(out_dir);
    }
}
