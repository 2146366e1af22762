//! The recorder on a running stack: every sequence number published is in the file; a
//! recorder killed with SIGKILL leaves a file that reads up to its last flush; replay puts
//! the payloads back on the topic byte for byte, in order.

use std::process::{Command, Stdio};
use std::time::Duration;

use ipc_runtime::{ipc_config, Ipc};
use ipc_types::{topics, Layout, LowState};
use stack_tests::*;

fn raw_messages(bytes: &[u8], topic: &str) -> Vec<(u32, Vec<u8>)> {
    let stream =
        mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
            .unwrap();
    stream
        .map_while(Result::ok)
        .filter(|m| m.channel.topic == topic && m.channel.message_encoding == "seeing_eye.raw")
        .map(|m| (m.sequence, m.data.into_owned()))
        .collect()
}

/// A `record` process writing into `out` under `prefix`.
fn spawn_recorder(out: &std::path::Path, prefix: &str, extra: &[&str]) -> std::process::Child {
    Command::new(bin("record"))
        .arg("--output")
        .arg(out)
        .args(extra)
        .env(ipc_runtime::IPC_PREFIX_ENV, prefix)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn the_file(dir: &std::path::Path) -> std::path::PathBuf {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 1, "{files:?}");
    files.remove(0)
}

/// Publishes `n` LowStates at 500 Hz from this process; returns what was sent.
fn publish_low_states(ipc: &Ipc, n: u64) -> Vec<LowState> {
    let mut p = ipc.publisher(&topics::LOW_STATE).unwrap();
    let mut sent = Vec::new();
    let mut rate = ipc_runtime::RateLoop::new(500.0);
    for i in 0..n {
        rate.tick(ipc);
        let mut m = LowState {
            tick_us: i as u32,
            ..Default::default()
        };
        m.q_rad[0] = i as f32 * 0.001;
        p.send(m).unwrap();
        sent.push(m);
    }
    // The header was stamped in send; rebuild what went out from the sequence.
    sent
}

#[test]
fn records_every_message_and_replays_them_byte_for_byte() {
    let dir = TempDir::new("record");
    let out = dir.0.join("recordings");
    let prefix = unique_prefix("record");
    let cfg = dir.write(
        "stack.toml",
        &format!(
            r#"
[[service]]
name = "record"
binary = "record"
args = ["--output", "{}"]

[[service]]
name = "talker"
binary = "publish"
args = ["planner/cmd_vel", "--rate-hz", "100"]
"#,
            out.display()
        ),
    );
    let mut stack = Stack::start(&cfg, &prefix, &dir.0);
    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("test-publisher", &config).unwrap();
    // Wait for the recorder to be up (its health), then publish 1500 LowStates (3 s at 500 Hz).
    let mut health = ipc.subscriber_with_buffer(&topics::HEALTH, 64).unwrap();
    wait_for(Duration::from_secs(30), || {
        let mut up = None;
        while let Some(h) = health.try_recv().unwrap() {
            if h.node.as_str() == "record" || h.node.as_str() == "talker" {
                up = Some(());
            }
        }
        up
    });
    std::thread::sleep(Duration::from_millis(500));
    let n = 1500;
    publish_low_states(&ipc, n);
    std::thread::sleep(Duration::from_millis(300));
    drop((health, ipc));
    assert!(stack.interrupt().success(), "{}", stack.log_text());

    let file = the_file(&out);
    let bytes = std::fs::read(&file).unwrap();
    let recorded = raw_messages(&bytes, "robot/low_state");
    let seqs: Vec<u32> = recorded.iter().map(|(s, _)| *s).collect();
    assert_eq!(
        seqs,
        (0..n as u32).collect::<Vec<_>>(),
        "not every published LowState is in the file"
    );
    for (seq, data) in &recorded {
        let m = LowState::from_bytes(data).unwrap();
        assert_eq!(m.tick_us, *seq, "payload does not match its sequence");
    }
    assert!(
        raw_messages(&bytes, "planner/cmd_vel").len() > 100,
        "the talker's topic was not recorded"
    );
    let info = Command::new(bin("record"))
        .arg("info")
        .arg(&file)
        .output()
        .unwrap();
    let info = String::from_utf8_lossy(&info.stdout);
    assert!(
        info.contains("complete") && info.contains("robot/low_state") && info.contains("1500"),
        "{info}"
    );

    // Replay into a subscriber: the same bytes, in the same order.
    let prefix2 = unique_prefix("replay");
    let config2 = ipc_config(Some(&prefix2)).unwrap();
    let ipc2 = Ipc::with_config("test-subscriber", &config2).unwrap();
    let mut sub = ipc2
        .subscriber_with_buffer(&topics::LOW_STATE, 256)
        .unwrap();
    let mut replay = Command::new(bin("replay"))
        .arg(&file)
        .args(["--topics", "robot/low_state", "--rate", "4"])
        .env(ipc_runtime::IPC_PREFIX_ENV, &prefix2)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut got: Vec<Vec<u8>> = Vec::new();
    wait_for(Duration::from_secs(30), || {
        while let Some(m) = sub.try_recv().unwrap() {
            got.push(m.as_bytes().to_vec());
        }
        (got.len() >= n as usize).then_some(())
    });
    let _ = replay.wait();
    while let Some(m) = sub.try_recv().unwrap() {
        got.push(m.as_bytes().to_vec());
    }
    assert_eq!(
        got.len(),
        recorded.len(),
        "replayed {} of {}",
        got.len(),
        recorded.len()
    );
    assert!(
        got.iter().zip(&recorded).all(|(a, (_, b))| a == b),
        "replayed payloads differ from the recording"
    );
    drop((sub, ipc2));
    let _ = ipc_runtime::clean_domain(&config2);
    assert!(leftover_files(&prefix).is_empty());
}

#[test]
fn a_killed_recorder_leaves_a_file_that_reads_up_to_its_last_flush() {
    let dir = TempDir::new("recordkill");
    let out = dir.0.join("rec");
    let prefix = unique_prefix("recordkill");
    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("test-publisher", &config).unwrap();
    let mut recorder = spawn_recorder(&out, &prefix, &[]);
    std::thread::sleep(Duration::from_millis(1500));
    // 2.5 s of LowStates, then SIGKILL: at most the last second (one flush interval) is lost.
    publish_low_states(&ipc, 1250);
    send_signal(recorder.id(), libc::SIGKILL);
    let _ = recorder.wait();
    let file = the_file(&out);
    let bytes = std::fs::read(&file).unwrap();
    let recorded = raw_messages(&bytes, "robot/low_state");
    eprintln!(
        "killed recorder: {} of 1250 LowStates readable",
        recorded.len()
    );
    assert!(
        recorded.len() >= 1250 - 500 - 100,
        "only {} messages survived",
        recorded.len()
    );
    let seqs: Vec<u32> = recorded.iter().map(|(s, _)| *s).collect();
    assert_eq!(
        seqs,
        (0..seqs.len() as u32).collect::<Vec<_>>(),
        "what survived is not a contiguous prefix"
    );
    let info = Command::new(bin("record"))
        .arg("info")
        .arg(&file)
        .output()
        .unwrap();
    let info = String::from_utf8_lossy(&info.stdout);
    assert!(
        info.contains("incomplete") && info.contains("robot/low_state"),
        "{info}"
    );
    drop(ipc);
    let _ = ipc_runtime::clean_domain(&config);
}

#[test]
fn splitting_by_time_leaves_no_gap_between_files() {
    let dir = TempDir::new("recordsplit");
    let out = dir.0.join("rec");
    let prefix = unique_prefix("recordsplit");
    let config = ipc_config(Some(&prefix)).unwrap();
    let ipc = Ipc::with_config("test-publisher", &config).unwrap();
    let mut recorder = spawn_recorder(
        &out,
        &prefix,
        &["--split-s", "1", "--topics", "robot/low_state"],
    );
    std::thread::sleep(Duration::from_millis(1500));
    let n = 1500; // 3 s at 500 Hz: three or four files
    publish_low_states(&ipc, n);
    std::thread::sleep(Duration::from_millis(300));
    send_signal(recorder.id(), libc::SIGINT);
    assert!(recorder.wait().unwrap().success());
    let mut files: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    files.sort();
    assert!(files.len() >= 3, "{} files", files.len());
    let mut seqs = Vec::new();
    for f in &files {
        seqs.extend(
            raw_messages(&std::fs::read(f).unwrap(), "robot/low_state")
                .into_iter()
                .map(|(s, _)| s),
        );
    }
    assert_eq!(
        seqs,
        (0..n as u32).collect::<Vec<_>>(),
        "a message fell between two files, or twice into them"
    );
    drop(ipc);
    let _ = ipc_runtime::clean_domain(&config);
}
