//! The public field data (ROS 2 navigation maps, the legged_gym A1 description) is not part of
//! this repository: it lies beside a checkout, in `../shared/data`, where the development
//! machines and CI have it. Tests that read it ask here first, and a clone with nothing beside
//! it skips them with one line on the terminal instead of failing.
//!
//! `SEEING_EYE_SHARED_DATA` points somewhere else; `SEEING_EYE_REQUIRE_SHARED_DATA=1` turns a
//! missing file into a failure (CI sets it when the folder is there, so a wrong path here
//! cannot make every such test skip unnoticed).

use std::io::Write;
use std::path::PathBuf;

/// Environment variable naming the data folder, instead of `../shared/data`.
pub const DATA_DIR_ENV: &str = "SEEING_EYE_SHARED_DATA";
/// Environment variable that makes a missing file a failure rather than a skip.
pub const REQUIRE_ENV: &str = "SEEING_EYE_REQUIRE_SHARED_DATA";

/// Where the data folder should be: `SEEING_EYE_SHARED_DATA`, else `../shared/data` beside the
/// checkout. It may not exist.
pub fn data_dir() -> PathBuf {
    match std::env::var_os(DATA_DIR_ENV) {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        // This crate sits at <checkout>/crates/shared-data.
        _ => lexically_normal(
            &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        ),
    }
}

/// `path` with `..` folded into what it climbs out of, so that messages show the folder a
/// person would type (the folder need not exist, so this cannot ask the file system).
fn lexically_normal(path: &std::path::Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir
                if matches!(out.components().next_back(), Some(Component::Normal(_))) =>
            {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    out
}

/// The file `relative` (e.g. `maps/depot.yaml`) of the data folder, or `None` after printing
/// one line saying that `test` skips and why. Panics instead when `SEEING_EYE_REQUIRE_SHARED_DATA`
/// is set.
pub fn file_or_skip(relative: &str, test: &str) -> Option<PathBuf> {
    let required = std::env::var(REQUIRE_ENV).is_ok_and(|v| v == "1");
    match find(&data_dir(), relative) {
        Ok(path) => Some(path),
        Err(why) => {
            assert!(!required, "{test}: {why}, and {REQUIRE_ENV}=1");
            // Straight to the terminal: the test harness captures `eprintln!` of passing
            // tests, and a skip nobody sees is a test that silently stopped running.
            let _ = writeln!(
                std::io::stderr(),
                "skipped {test}: {why} (set {DATA_DIR_ENV} to the folder)"
            );
            None
        }
    }
}

fn find(dir: &std::path::Path, relative: &str) -> Result<PathBuf, String> {
    let path = dir.join(relative);
    if path.is_file() {
        Ok(path)
    } else if dir.is_dir() {
        Err(format!(
            "the public data folder {} has no {relative}",
            dir.display()
        ))
    } else {
        Err(format!("no public data folder at {}", dir.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_folder_is_shown_without_dot_dots() {
        let p = lexically_normal(std::path::Path::new(
            "/a/b/crates/shared-data/../../../shared/data",
        ));
        assert_eq!(p, PathBuf::from("/a/shared/data"));
        assert_eq!(
            lexically_normal(std::path::Path::new("../x/./y")),
            PathBuf::from("../x/y")
        );
    }

    #[test]
    fn finds_files_and_says_what_is_missing() {
        let dir = std::env::temp_dir().join(format!("shared-data-test-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("maps")).unwrap();
        std::fs::write(dir.join("maps/a.yaml"), "x").unwrap();
        assert_eq!(find(&dir, "maps/a.yaml"), Ok(dir.join("maps/a.yaml")));
        let no_file = find(&dir, "maps/b.yaml").unwrap_err();
        assert!(no_file.contains("has no maps/b.yaml"), "{no_file}");
        // A folder is not a file.
        assert!(find(&dir, "maps").is_err());
        let no_dir = find(&dir.join("absent"), "maps/a.yaml").unwrap_err();
        assert!(no_dir.contains("no public data folder"), "{no_dir}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
