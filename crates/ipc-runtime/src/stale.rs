//! What a killed stack leaves under its iceoryx2 prefix, and removing it.
//!
//! iceoryx2 cleans up after a dead node when someone asks it to ([`clean_dead_nodes`](crate::clean_dead_nodes)), but not
//! after every way a run can die. A process killed while it removes a service can leave the
//! service's static file (`<root>/services/<prefix><hash>.service`) without its dynamic segment
//! (`/dev/shm/<prefix><id>.dynamic`): every later `open_or_create` then waits for a creation
//! that will never finish and fails with `HangsInCreation`, on every start, until the file is
//! deleted. A node killed before its details were written leaves a folder under `nodes/` that
//! iceoryx2 does not list as dead, so nobody removes it. This module finds both, and when no
//! process of the prefix is alive it removes every file of the prefix: nothing can be using
//! them.
//!
//! File names (iceoryx2 0.10, `iceoryx2::config` defaults): every file of a prefix is named
//! `<prefix><stem>.<suffix>`, where the stem is a node or port id (decimal), two ids joined by
//! `_` (connections), or a service hash (URL-safe base64); node folders are
//! `<root>/nodes/<node id>/`. The stems are checked, so that the files of a prefix that merely
//! begins with ours (`seeing_eye_b_` against `seeing_eye_`) are never taken for ours.

use std::path::{Path, PathBuf};
use std::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::prelude::*;

use crate::ipc::IpcError;

/// Where POSIX shared memory lives on Linux.
pub(crate) const SHM_DIR: &str = "/dev/shm";

/// What [`clean_domain`] (or [`clean_dead_nodes`](crate::clean_dead_nodes)) found and did.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct DomainCleanup {
    /// Dead nodes whose resources iceoryx2 removed, as `name (pid N)`.
    pub dead_nodes_removed: Vec<String>,
    /// Dead nodes iceoryx2 could not clean, as `name (pid N): why`. With no node of the
    /// prefix alive, [`clean_domain`] then removes their files by name.
    pub dead_nodes_failed: Vec<String>,
    /// Nodes still alive, as `name (pid N)`: their resources are theirs.
    pub alive_nodes: Vec<String>,
    /// Services found half removed (static file, no dynamic segment) and deleted, by name.
    pub half_removed_services: Vec<String>,
    /// Whether the domain's node-counter segment was removed (only when no node is alive).
    pub segment_removed: bool,
    /// Files and folders removed by name because no process of the prefix was alive.
    pub files_removed: Vec<PathBuf>,
}

impl DomainCleanup {
    /// Whether anything was removed.
    pub fn removed_anything(&self) -> bool {
        !(self.dead_nodes_removed.is_empty()
            && self.half_removed_services.is_empty()
            && self.files_removed.is_empty())
            || self.segment_removed
    }
}

fn list_error(what: &str, e: impl std::fmt::Debug) -> IpcError {
    IpcError::Node {
        node: format!("({what})"),
        reason: format!("{e:?}"),
    }
}

pub(crate) fn root_dir(config: &Config) -> PathBuf {
    PathBuf::from(String::from_utf8_lossy(config.global.root_path().as_bytes()).into_owned())
}

pub(crate) fn prefix_of(config: &Config) -> String {
    String::from_utf8_lossy(config.global.prefix.as_bytes()).into_owned()
}

/// The alive nodes of the prefix, as `name (pid N)`.
pub fn alive_nodes(config: &Config) -> Result<Vec<String>, IpcError> {
    let mut alive = Vec::new();
    Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Alive(view) = state {
            alive.push(crate::ipc::node_label(&view));
        }
        CallbackProgression::Continue
    })
    .map_err(|e| list_error("listing nodes", e))?;
    Ok(alive)
}

/// Services whose static file is there but whose dynamic segment is not: (name, hash).
fn services_without_dynamic_config(config: &Config) -> Result<Vec<(String, String)>, IpcError> {
    let mut found = Vec::new();
    ipc::Service::list(config, |details| {
        if details.dynamic_details.is_none() {
            found.push((
                details.static_details.name().as_str().to_string(),
                details.static_details.service_hash().as_str().to_string(),
            ));
        }
        CallbackProgression::Continue
    })
    .map_err(|e| list_error("listing services", e))?;
    Ok(found)
}

/// Whether `stem` (a file name less the prefix and everything from its first `.`) is one
/// iceoryx2 0.10 makes: a node or port id (decimal), a service hash (SHA-1, 40 hex digits),
/// `node`, or a hash followed by one or two ids, or by `node` (the domain's segment).
fn is_iceoryx2_stem(stem: &str) -> bool {
    let id = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    let hash = |s: &str| s.len() == 40 && s.bytes().all(|b| b.is_ascii_hexdigit());
    let parts: Vec<&str> = stem.split('_').collect();
    match parts.as_slice() {
        [one] => id(one) || hash(one) || *one == "node",
        [h, rest] => hash(h) && (id(rest) || *rest == "node"),
        [h, a, b] => hash(h) && id(a) && id(b),
        _ => false,
    }
}

/// Whether the file `name` belongs to `prefix` (and to no longer prefix that starts like it).
fn belongs_to_prefix(name: &str, prefix: &str) -> bool {
    let Some(rest) = name.strip_prefix(prefix) else {
        return false;
    };
    let stem = rest.split('.').next().unwrap_or("");
    rest.len() > stem.len() && is_iceoryx2_stem(stem)
}

/// Every file of `prefix` under the iceoryx2 root (recursively) and in shared memory.
fn files_of_prefix(root: &Path, prefix: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut dirs = vec![root.to_path_buf(), PathBuf::from(SHM_DIR)];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            let Ok(kind) = entry.file_type() else {
                continue;
            };
            // The shared-memory folder is flat; only iceoryx2's root has sub-folders.
            if kind.is_dir() && dir.starts_with(root) {
                dirs.push(path);
            } else if !kind.is_dir()
                && belongs_to_prefix(&entry.file_name().to_string_lossy(), prefix)
            {
                found.push(path);
            }
        }
    }
    found
}

/// Every file of `config`'s prefix that exists now (iceoryx2's root and shared memory): after
/// a stack stopped, and after any kill once the next start cleaned, this should be empty.
pub fn prefix_files(config: &Config) -> Vec<PathBuf> {
    files_of_prefix(&root_dir(config), &prefix_of(config))
}

/// Removes what dead runs left under `config`'s prefix, so that the next stack starts clean,
/// and returns what it found:
/// - the resources of dead nodes, through iceoryx2;
/// - services half removed (their static file without a dynamic segment for longer than a
///   creation takes), which would otherwise fail every later open with `HangsInCreation`;
/// - when no node of the prefix is alive, every remaining file of the prefix and the node
///   folders that held them (the node-counter segment included), since nothing uses them.
///
/// Safe while other processes of the prefix run: their files are left alone, and a service
/// one of them is creating at this instant has its dynamic segment within microseconds.
pub fn clean_domain(config: &Config) -> Result<DomainCleanup, IpcError> {
    let mut out = crate::ipc::clean_dead_nodes(config)?;
    // Listed again on purpose: removing dead nodes takes a while, and the sweep below deletes
    // every file of the prefix when this list is empty, so it must be the freshest view (with
    // the first listing's list instead, supervisor_killed.rs failed: a node that came up
    // meanwhile lost its files).
    out.alive_nodes = alive_nodes(config)?;
    let root = root_dir(config);
    let prefix = prefix_of(config);

    if out.alive_nodes.is_empty() {
        let half = services_without_dynamic_config(config)?;
        out.half_removed_services = half.into_iter().map(|(name, _)| name).collect();
        // SAFETY: no node of this domain is alive, which is the function's precondition; a
        // node created concurrently would recreate the segment on its own.
        out.segment_removed =
            unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(config) }
                .unwrap_or(false);
        remove_all_files(&root, &prefix, &mut out.files_removed);
        // A node created meanwhile makes its files anew; one that began before the listing
        // shows as alive on the next call.
        return Ok(out);
    }

    // Others are alive: only services that stay without a dynamic segment are stale.
    let first = services_without_dynamic_config(config)?;
    if first.is_empty() {
        return Ok(out);
    }
    std::thread::sleep(Duration::from_millis(200));
    let again = services_without_dynamic_config(config)?;
    for (name, hash) in first.into_iter().filter(|s| again.contains(s)) {
        let static_file = root
            .join(String::from_utf8_lossy(config.global.service.directory.as_bytes()).as_ref())
            .join(format!(
                "{prefix}{hash}{}",
                String::from_utf8_lossy(
                    config
                        .global
                        .service
                        .static_config_storage_suffix
                        .as_bytes()
                )
            ));
        match std::fs::remove_file(&static_file) {
            Ok(()) => {
                let type_definition = static_file.with_extension(
                    String::from_utf8_lossy(
                        config.global.service.type_definition_suffix.as_bytes(),
                    )
                    .trim_start_matches('.'),
                );
                let _ = std::fs::remove_file(type_definition);
                out.half_removed_services.push(name);
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(IpcError::Service {
                    topic: name,
                    reason: format!(
                        "half removed, and its file {} cannot be deleted: {e}",
                        static_file.display()
                    ),
                })
            }
        }
    }
    Ok(out)
}

fn remove_all_files(root: &Path, prefix: &str, removed: &mut Vec<PathBuf>) {
    let mut emptied = Vec::new();
    for file in files_of_prefix(root, prefix) {
        if std::fs::remove_file(&file).is_ok() {
            if let Some(parent) = file.parent() {
                if parent != root && !emptied.iter().any(|d: &PathBuf| d == parent) {
                    emptied.push(parent.to_path_buf());
                }
            }
            removed.push(file);
        }
    }
    // Node folders are named by node id only: remove the ones that held our files and are
    // now empty (remove_dir fails on a folder that is not).
    let nodes = root.join("nodes");
    for dir in emptied {
        if dir.parent() == Some(nodes.as_path()) && std::fs::remove_dir(&dir).is_ok() {
            removed.push(dir);
        }
    }
    // iceoryx2's own dead-node cleanup can leave a node's folder empty. Empty, it names no
    // prefix; one untouched for a while is no node being created either.
    let Ok(entries) = std::fs::read_dir(&nodes) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let idle = entry
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > EMPTY_NODE_FOLDER_AGE);
        let is_node_id = entry
            .file_name()
            .to_str()
            .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
        if is_node_id && idle && std::fs::remove_dir(&path).is_ok() {
            removed.push(path);
        }
    }
}

/// How long an empty node folder must have been left alone before it counts as debris.
const EMPTY_NODE_FOLDER_AGE: Duration = Duration::from_secs(10);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_names_iceoryx2_makes_for_this_prefix_are_ours() {
        let p = "seeing_eye_";
        let hash = "a16c739dc81f194971d76aed1e2fa6746b049abd";
        // As iceoryx2 0.10 names them (seen under /tmp/iceoryx2 and /dev/shm).
        for ours in [
            format!("{p}{hash}.service"),
            format!("{p}{hash}.service_tag"),
            format!("{p}{hash}_79228695165621497937145103891.dynamic"),
            format!("{p}{hash}_237685020194163205223240173075.data"),
            format!("{p}{hash}_158456857716835394858409526804.event_mgmt"),
            format!(
                "{p}{hash}_237685020194163205223240173075_79228695202564636443376879124.connection"
            ),
            format!("{p}{hash}_node.0_10_0.global_mgmt"),
            format!("{p}158456857716787054430262396436.node_monitor"),
            format!("{p}158456857716787054430262396436.node_monitor_owner_lock"),
            format!("{p}158456857716835394858409526804.event"),
            format!("{p}237685020194163205223240173075.port_tag"),
            format!("{p}node.details"),
        ] {
            assert!(belongs_to_prefix(&ours, p), "{ours}");
        }
        for theirs in [
            // Longer prefixes that start like ours.
            format!("{p}b_158456857716787054430262396436.node_monitor"),
            format!("{p}2_158456857716787054430262396436.node_monitor"),
            format!("{p}test_{hash}.service"),
            format!("{p}b_node.details"),
            // Not names iceoryx2 makes.
            format!("{p}158456857716787054430262396436"),
            format!("{p}notes.txt"),
            format!("{p}{}.service", &hash[..39]),
            format!("iox2_{hash}.service"),
        ] {
            assert!(!belongs_to_prefix(&theirs, p), "{theirs}");
        }
    }
}
