//! A process's working state kept on disk, so that a restarted process (a crash, a `kill -9`,
//! a stall the supervisor ended) picks up where the dead one was: localisation its pose, the
//! guide its place on the route. One file per IPC prefix and name in the temp folder, written
//! atomically and trusted only while fresh. A clean exit keeps it (SIGTERM is also how a
//! stalled process is replaced mid-walk); the supervisor removes a prefix's files when a
//! stack starts and when it stops, so that a new stack never resumes an old one's walk.

use std::path::PathBuf;

const SUFFIX: &str = ".state";

pub struct StateFile {
    pub path: PathBuf,
}

impl StateFile {
    /// The file `name` of the stack under this IPC prefix.
    pub fn for_prefix(prefix: &str, name: &str) -> Self {
        Self {
            path: std::env::temp_dir().join(format!("{prefix}{name}{SUFFIX}")),
        }
    }

    /// The file `name` of the stack this process belongs to (its prefix from the
    /// environment, as every process of the stack reads it).
    pub fn for_this_stack(name: &str) -> Self {
        let prefix =
            std::env::var(crate::IPC_PREFIX_ENV).unwrap_or_else(|_| crate::DEFAULT_PREFIX.into());
        Self::for_prefix(&prefix, name)
    }

    /// Writes `text` (to a temporary file renamed over the old one: never half a state).
    pub fn save(&self, text: &str) -> std::io::Result<()> {
        let mut tmp = self.path.clone().into_os_string();
        tmp.push(".tmp");
        std::fs::write(&tmp, text)?;
        std::fs::rename(&tmp, &self.path)
    }

    /// The text if the file was written within `max_age_s`.
    pub fn load_fresh(&self, max_age_s: f64) -> Option<String> {
        let age = std::fs::metadata(&self.path)
            .ok()?
            .modified()
            .ok()?
            .elapsed()
            .ok()?;
        if age.as_secs_f64() > max_age_s {
            return None;
        }
        std::fs::read_to_string(&self.path).ok()
    }

    pub fn remove(&self) {
        let _ = std::fs::remove_file(&self.path);
    }

    /// Removes every state file of `prefix` (and half-written ones); returns how many.
    pub fn remove_all(prefix: &str) -> usize {
        let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else {
            return 0;
        };
        let mut removed = 0;
        for e in entries.flatten() {
            let name = e.file_name();
            let name = name.to_string_lossy();
            let Some(rest) = name.strip_prefix(prefix) else {
                continue;
            };
            // `<name>.state` or `<name>.state.tmp`, the name without a `_` (so that the files
            // of a longer prefix that starts like ours are not taken for ours).
            let stem = rest.strip_suffix(".tmp").unwrap_or(rest);
            let Some(stem) = stem.strip_suffix(SUFFIX) else {
                continue;
            };
            if !stem.is_empty() && !stem.contains('_') && std::fs::remove_file(e.path()).is_ok() {
                removed += 1;
            }
        }
        removed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saved_text_is_read_back_while_fresh_and_a_prefix_is_cleared_alone() {
        let prefix = format!("sf_test{}_", std::process::id());
        let f = StateFile::for_prefix(&prefix, "guide");
        f.save("phase = 1\n").unwrap();
        assert_eq!(f.load_fresh(5.0).as_deref(), Some("phase = 1\n"));
        std::thread::sleep(std::time::Duration::from_millis(30));
        assert_eq!(f.load_fresh(0.01), None, "too old");
        let other = StateFile::for_prefix(&format!("{prefix}b_"), "guide");
        other.save("x").unwrap();
        StateFile::for_prefix(&prefix, "pose")
            .save("1 2 3")
            .unwrap();
        assert_eq!(StateFile::remove_all(&prefix), 2);
        assert_eq!(f.load_fresh(5.0), None);
        assert_eq!(
            other.load_fresh(5.0).as_deref(),
            Some("x"),
            "a longer prefix's file"
        );
        other.remove();
        assert_eq!(other.load_fresh(5.0), None);
    }
}
