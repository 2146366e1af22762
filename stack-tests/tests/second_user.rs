//! Nobody else at the controls: a run's shared memory belongs to the user who started it. A
//! second local user's `publish robot/low_cmd` is refused, and told why (the permission, the
//! folder, its owner), and none of the run's files under /dev/shm or the iceoryx2 root is
//! readable or writable by anyone but the owner.
//!
//! Becoming another user needs root: as anyone else the test says so in one line and passes.

use std::os::unix::fs::MetadataExt;
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::time::Duration;

use stack_tests::{bin, unique_prefix};

/// The conventional unprivileged account.
const NOBODY: u32 = 65534;

#[test]
fn a_second_user_cannot_command_the_motors_and_is_told_why() {
    // SAFETY: geteuid cannot fail.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped second_user: becoming a second user needs root");
        return;
    }
    let prefix = unique_prefix("second_user");
    // The owner's run: a node with the motor command topic open, as the locomotion process has.
    std::env::set_var(ipc_runtime::IPC_PREFIX_ENV, &prefix);
    let ipc = ipc_runtime::Ipc::new("second_user_owner").expect("owner node");
    let _cmd = ipc
        .publisher(&ipc_types::topics::LOW_CMD)
        .expect("robot/low_cmd");
    let _state = ipc
        .subscriber(&ipc_types::topics::LOW_STATE)
        .expect("robot/low_state");

    // Every file of the run: the owner's alone.
    let mut files = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2/services", "/tmp/iceoryx2/nodes"] {
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with(&prefix) || dir.ends_with("nodes") {
                    files.push(e.path());
                }
            }
        }
    }
    let ours: Vec<_> = files
        .iter()
        .filter(|p| p.to_string_lossy().contains(&prefix))
        .collect();
    assert!(!ours.is_empty(), "no file of the run found");
    for p in &ours {
        let mode = std::fs::metadata(p).map(|m| m.mode() & 0o777).unwrap_or(0);
        assert_eq!(
            mode & 0o077,
            0,
            "{} is mode {mode:o}: open to others",
            p.display()
        );
    }
    for root in [
        "/tmp/iceoryx2",
        "/tmp/iceoryx2/nodes",
        "/tmp/iceoryx2/services",
    ] {
        let mode = std::fs::metadata(root)
            .map(|m| m.mode() & 0o777)
            .unwrap_or(0);
        assert_eq!(
            mode & 0o002,
            0,
            "{root} is mode {mode:o}: writable by others"
        );
    }

    // The second user tries to command the motors, with a copy of `publish` it can run (the
    // checkout may sit under a folder only its owner can enter, as /root is).
    use std::os::unix::fs::PermissionsExt;
    let exe_dir = std::env::temp_dir().join(format!("{prefix}bin"));
    std::fs::create_dir_all(&exe_dir).unwrap();
    std::fs::set_permissions(&exe_dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    let exe = exe_dir.join("publish");
    std::fs::copy(bin("publish"), &exe).unwrap();
    std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = Command::new(&exe)
        .current_dir("/")
        .args(["robot/low_cmd", "--rate-hz", "50", "-n", "5"])
        .env(ipc_runtime::IPC_PREFIX_ENV, &prefix)
        .uid(NOBODY)
        .gid(NOBODY)
        .stdin(Stdio::null())
        .output()
        .expect("run publish as nobody");
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("publish as uid {NOBODY}: {}", stderr.trim());
    assert!(
        !out.status.success(),
        "a second user published robot/low_cmd"
    );
    assert!(
        stderr.contains("permission denied") && stderr.contains("owner uid 0"),
        "the refusal does not say why: {stderr}"
    );
    let _ = std::fs::remove_dir_all(&exe_dir);
    drop((_cmd, _state, ipc));
    std::thread::sleep(Duration::from_millis(50));
    // Nothing of the run stays behind (the node counter segment outlives nodes).
    let config = ipc_runtime::ipc_config(Some(&prefix)).unwrap();
    ipc_runtime::clean_domain(&config).unwrap();
    let left = stack_tests::leftover_files(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}");
}
