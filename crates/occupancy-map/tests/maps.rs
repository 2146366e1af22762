//! Maps made by other people's tools load unchanged; cells land where map_server puts them;
//! ray casts and distances agree with what is worked out by hand or by brute force; broken
//! files name the file and the field.

use std::path::{Path, PathBuf};

use occupancy_map::{Cell, DistanceField, OccupancyMap};

/// A ROS 2 navigation map from the public data folder, or `None` (the test skips) without it.
fn shared(name: &str, test: &str) -> Option<PathBuf> {
    shared_data::file_or_skip(&format!("maps/{name}"), test)
}

fn counts(m: &OccupancyMap) -> (usize, usize, usize) {
    let c = |k| m.cells.iter().filter(|c| **c == k).count();
    (c(Cell::Free), c(Cell::Occupied), c(Cell::Unknown))
}

#[test]
fn loads_the_public_nav2_maps() {
    for (name, w, h, res, origin) in [
        ("depot.yaml", 604, 307, 0.05, [0.0, 0.0, 0.0]),
        ("tb3_sandbox.yaml", 384, 384, 0.05, [-10.0, -10.0, 0.0]),
        ("warehouse.yaml", 1006, 1674, 0.03, [-15.1, -25.0, 0.0]),
    ] {
        let Some(path) = shared(name, "loads_the_public_nav2_maps") else {
            return;
        };
        let m = OccupancyMap::load(&path).unwrap();
        assert_eq!((m.width, m.height), (w, h), "{name}");
        assert_eq!(m.resolution_m, res);
        assert_eq!(m.origin, origin);
        let (free, occ, unknown) = counts(&m);
        assert!(
            free > 1000 && occ > 100,
            "{name}: free {free} occupied {occ} unknown {unknown}"
        );
        assert_eq!(free + occ + unknown, w * h);
    }
}

#[test]
fn the_bottom_row_of_the_image_is_at_the_origin() {
    // Read the raw PGM ourselves: the first pixel in the file is the top-left corner.
    let test = "the_bottom_row_of_the_image_is_at_the_origin";
    let Some(yaml) = shared("tb3_sandbox.yaml", test) else {
        return;
    };
    let Some(pgm) = shared("tb3_sandbox.pgm", test) else {
        return;
    };
    let bytes = std::fs::read(pgm).unwrap();
    let m = OccupancyMap::load(&yaml).unwrap();
    let data = &bytes[bytes.len() - m.width * m.height..];
    let expect = |v: u8| {
        let p = 1.0 - v as f64 / 255.0;
        if p > 0.65 {
            Cell::Occupied
        } else if p < 0.196 {
            Cell::Free
        } else {
            Cell::Unknown
        }
    };
    for (col, row_from_top) in [(0, 0), (100, 50), (200, 300), (383, 383)] {
        let v = data[row_from_top * m.width + col];
        let row = (m.height - 1 - row_from_top) as i64;
        assert_eq!(
            m.cell(col as i64, row),
            Some(expect(v)),
            "pixel ({col}, {row_from_top})"
        );
    }
    // The origin is the bottom-left corner of cell (0, 0).
    assert_eq!(m.world_to_cell(-10.0 + 0.025, -10.0 + 0.025), (0, 0));
    assert_eq!(m.cell_center(0, 0), (-9.975, -9.975));
}

#[test]
fn raycast_matches_distances_by_hand() {
    // 10 x 6 cells of 0.1 m, walls all round; a pillar at column 6, row 2 (from the bottom).
    let m = OccupancyMap::from_rows(
        &[
            "##########",
            "#........#",
            "#........#",
            "#.....#..#",
            "#........#",
            "##########",
        ],
        0.1,
        [0.0, 0.0, 0.0],
    );
    // From (0.25, 0.25) (centre of cell 2,2) east: the pillar's west face is at x = 0.6.
    let d = m.raycast(0.25, 0.25, 0.0, 5.0).unwrap();
    assert!((d - 0.35).abs() < 1e-9, "{d}");
    // North: the top wall (row 5) starts at y = 0.5.
    assert!(
        (m.raycast(0.25, 0.25, std::f64::consts::FRAC_PI_2, 5.0)
            .unwrap()
            - 0.25)
            .abs()
            < 1e-9
    );
    // West: the wall's east face is at x = 0.1.
    assert!((m.raycast(0.25, 0.25, std::f64::consts::PI, 5.0).unwrap() - 0.15).abs() < 1e-9);
    // 45 degrees from (0.15, 0.15): the first occupied cell on the diagonal is (5, 5) at the
    // corner (0.5, 0.5)... unless a wall cell is crossed first: (9, ...) no; top row at y 0.5.
    let diag = m
        .raycast(0.15, 0.15, std::f64::consts::FRAC_PI_4, 5.0)
        .unwrap();
    assert!((diag - 0.35 * 2f64.sqrt()).abs() < 1e-6, "{diag}");
    // Out of range: nothing.
    assert_eq!(m.raycast(0.25, 0.25, 0.0, 0.2), None);
}

#[test]
fn distance_field_matches_brute_force() {
    let rows = [
        "..........#.",
        "....#.......",
        "............",
        "#......##...",
        "............",
        "...........#",
    ];
    let m = OccupancyMap::from_rows(&rows, 0.05, [1.0, 2.0, 0.0]);
    let df = DistanceField::new(&m, 10.0);
    let occupied: Vec<(i64, i64)> = (0..m.height as i64)
        .flat_map(|r| (0..m.width as i64).map(move |c| (c, r)))
        .filter(|(c, r)| m.cell(*c, *r) == Some(Cell::Occupied))
        .collect();
    for r in 0..m.height as i64 {
        for c in 0..m.width as i64 {
            let brute = occupied
                .iter()
                .map(|(oc, or)| (((oc - c).pow(2) + (or - r).pow(2)) as f64).sqrt())
                .fold(f64::MAX, f64::min)
                * 0.05;
            assert!(
                (df.at_cell(c, r) - brute).abs() < 1e-6,
                "cell ({c}, {r}): {} vs {brute}",
                df.at_cell(c, r)
            );
        }
    }
    let capped = DistanceField::new(&m, 0.1);
    assert!(capped.at_cell(5, 5) <= 0.1);
}

fn write_map(dir: &Path, yaml: &str, pgm: Option<&[u8]>) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    if let Some(p) = pgm {
        std::fs::write(dir.join("m.pgm"), p).unwrap();
    }
    let y = dir.join("m.yaml");
    std::fs::write(&y, yaml).unwrap();
    y
}

#[test]
fn broken_maps_name_the_file_and_the_field() {
    let dir = std::env::temp_dir().join(format!("se-map-{}", std::process::id()));
    let pgm = b"P5\n# made by hand\n2 2\n255\n\x00\xfe\xcd\x00";
    let ok = write_map(
        &dir,
        "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n",
        Some(pgm),
    );
    let m = OccupancyMap::load(&ok).unwrap();
    // Top row (0, 254) is row 1; bottom row (205, 0) is row 0.
    assert_eq!(
        m.cells,
        vec![Cell::Unknown, Cell::Occupied, Cell::Occupied, Cell::Free]
    );

    let cases = [
        ("resolution: 0.1\norigin: [0, 0, 0]\n", "`image`"),
        ("image: m.pgm\norigin: [0, 0, 0]\n", "`resolution`"),
        (
            "image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n",
            "`resolution`",
        ),
        (
            "image: m.pgm\nresolution: 0.1\norigin: [0, 0]\n",
            "`origin`",
        ),
        (
            "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 0.9\n",
            "`free_thresh`",
        ),
        (
            "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fuzzy\n",
            "mode",
        ),
        (
            "image: nothere.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n",
            "nothere.pgm",
        ),
        ("image: [oops\n", "m.yaml"),
    ];
    for (yaml, needle) in cases {
        let y = write_map(&dir, yaml, None);
        let e = OccupancyMap::load(&y).unwrap_err().to_string();
        assert!(e.contains(needle), "{yaml:?}: {e}");
        assert!(
            e.contains(&dir.display().to_string()),
            "{yaml:?}: error does not name the file: {e}"
        );
    }
    let ok = write_map(
        &dir,
        "image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n",
        None,
    );
    std::fs::write(dir.join("m.pgm"), b"P5\n4 4\n255\n\x00").unwrap();
    let e = OccupancyMap::load(&ok).unwrap_err().to_string();
    assert!(
        e.contains("m.pgm") && e.contains("expected 16 bytes"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
