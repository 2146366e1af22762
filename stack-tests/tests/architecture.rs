//! The crate graph drawn in docs/architecture.md is the one the Cargo.toml files declare, and
//! it keeps the rules the page states: no process depends on another process, libraries depend
//! on libraries only, every folder is named as its crate, internal dependencies go through
//! `[workspace.dependencies]`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn read_toml(path: &Path) -> toml::Table {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.parse()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[derive(Debug, PartialEq, Eq, Clone, Default)]
struct Edges {
    deps: BTreeSet<String>,
    dev: BTreeSet<String>,
}

struct Member {
    folder: String,
    edges: Edges,
    /// Internal dependencies written with a path instead of `workspace = true`.
    by_path: Vec<String>,
}

/// Every member's package name, folder and internal dependencies, from the Cargo.toml files.
fn declared() -> BTreeMap<String, Member> {
    let root = read_toml(&repo().join("Cargo.toml"));
    let members: Vec<String> = root["workspace"]["members"]
        .as_array()
        .expect("workspace.members")
        .iter()
        .map(|m| m.as_str().expect("member path").to_string())
        .collect();
    let mut packages = BTreeMap::new();
    for folder in &members {
        let t = read_toml(&repo().join(folder).join("Cargo.toml"));
        let name = t["package"]["name"]
            .as_str()
            .expect("package.name")
            .to_string();
        packages.insert(name, (folder.clone(), t));
    }
    let internal: BTreeSet<String> = packages.keys().cloned().collect();
    let mut out = BTreeMap::new();
    for (name, (folder, t)) in packages {
        let mut by_path = Vec::new();
        let mut table = |key: &str| -> BTreeSet<String> {
            let Some(deps) = t.get(key).and_then(|d| d.as_table()) else {
                return BTreeSet::new();
            };
            deps.iter()
                .filter(|(dep, _)| internal.contains(*dep))
                .map(|(dep, spec)| {
                    if spec.get("path").is_some() {
                        by_path.push(format!("{name} -> {dep} ({key})"));
                    }
                    dep.clone()
                })
                .collect()
        };
        let deps = table("dependencies");
        let dev = table("dev-dependencies")
            .difference(&deps)
            .cloned()
            .collect();
        out.insert(
            name,
            Member {
                folder,
                edges: Edges { deps, dev },
                by_path,
            },
        );
    }
    out
}

/// The `deps` block of docs/architecture.md: `name: a, b | dev: c, d`.
fn drawn() -> BTreeMap<String, Edges> {
    let path = repo().join("docs/architecture.md");
    let text = std::fs::read_to_string(&path).expect("docs/architecture.md");
    let block = text
        .split("```deps\n")
        .nth(1)
        .and_then(|rest| rest.split("```").next())
        .expect("docs/architecture.md has a ```deps block");
    let list = |s: &str| -> BTreeSet<String> {
        s.split(',')
            .map(str::trim)
            .filter(|d| !d.is_empty())
            .map(String::from)
            .collect()
    };
    let mut out = BTreeMap::new();
    for line in block.lines().filter(|l| !l.trim().is_empty()) {
        let (name, rest) = line
            .split_once(':')
            .unwrap_or_else(|| panic!("docs/architecture.md: `{line}`: no `name:`"));
        let (deps, dev) = match rest.split_once("| dev:") {
            Some((d, v)) => (list(d), list(v)),
            None => (list(rest), BTreeSet::new()),
        };
        let previous = out.insert(name.trim().to_string(), Edges { deps, dev });
        assert!(
            previous.is_none(),
            "docs/architecture.md lists `{name}` twice"
        );
    }
    out
}

#[test]
fn the_drawn_graph_is_the_declared_one() {
    let declared = declared();
    let drawn = drawn();
    let mut problems = Vec::new();
    for (name, m) in &declared {
        match drawn.get(name) {
            None => problems.push(format!("{name}: in the workspace, not in the drawing")),
            Some(e) if *e != m.edges => problems.push(format!(
                "{name}: Cargo.toml has deps {:?} dev {:?}, the drawing {:?} dev {:?}",
                m.edges.deps, m.edges.dev, e.deps, e.dev
            )),
            Some(_) => {}
        }
    }
    for name in drawn.keys().filter(|n| !declared.contains_key(*n)) {
        problems.push(format!(
            "{name}: drawn, but no workspace member has that name"
        ));
    }
    assert!(
        problems.is_empty(),
        "docs/architecture.md is out of date:\n{}",
        problems.join("\n")
    );
}

#[test]
fn processes_share_through_libraries_only() {
    let declared = declared();
    let kind = |name: &str| declared[name].folder.split('/').next().unwrap().to_string();
    let mut problems = Vec::new();
    for (name, m) in &declared {
        let tail = m.folder.rsplit('/').next().unwrap();
        if tail != name {
            problems.push(format!(
                "{}: folder `{tail}` holds crate `{name}`",
                m.folder
            ));
        }
        for p in &m.by_path {
            problems.push(format!("{p}: a path, not `workspace = true`"));
        }
        for dep in &m.edges.deps {
            match (kind(name).as_str(), kind(dep).as_str()) {
                ("services", "services") => {
                    problems.push(format!("process {name} depends on process {dep}"))
                }
                ("crates", k) if k != "crates" => {
                    problems.push(format!("library {name} depends on {k}/{dep}"))
                }
                _ => {}
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
