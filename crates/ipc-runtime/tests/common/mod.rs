//! What the runtime's tests share.

/// A prefix unique to this test process and tag.
pub fn unique_prefix(tag: &str) -> String {
    format!("se_t{}_{}_", std::process::id(), tag)
}

/// Files under iceoryx2's roots whose names carry `prefix` anywhere (stricter than the
/// runtime's own sweep, which takes only the names iceoryx2 makes).
pub fn leftover_files(prefix: &str) -> Vec<String> {
    let mut found = Vec::new();
    for root in ["/dev/shm", "/tmp/iceoryx2"] {
        let mut stack = vec![std::path::PathBuf::from(root)];
        while let Some(dir) = stack.pop() {
            let Ok(rd) = std::fs::read_dir(&dir) else {
                continue;
            };
            for e in rd.flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p.clone());
                }
                if e.file_name().to_string_lossy().contains(prefix) {
                    found.push(p.display().to_string());
                }
            }
        }
    }
    found
}
