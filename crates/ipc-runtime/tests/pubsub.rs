//! A message published through the runtime arrives, wakes a sleeping subscriber, carries a
//! stamped header, and leaves no shared-memory files behind once the ports are gone.

use std::time::{Duration, Instant};

use ipc_runtime::{ipc_config, Ipc};

use ipc_types::{topics, VelocityCommand};

mod common;
use common::{leftover_files, unique_prefix};

#[test]
fn sent_messages_arrive_in_order_with_headers() {
    let prefix = unique_prefix("order");
    let config = ipc_config(Some(&prefix)).unwrap();
    {
        let a = Ipc::with_config("talker", &config).unwrap();
        let b = Ipc::with_config("listener", &config).unwrap();
        let mut sub = b.subscriber_with_buffer(&topics::CMD_VEL, 64).unwrap();
        let mut publ = a.publisher(&topics::CMD_VEL).unwrap();
        for i in 0..20 {
            publ.send(VelocityCommand {
                vx_m_s: i as f32 * 0.1,
                ..Default::default()
            })
            .unwrap();
        }
        let mut got = Vec::new();
        while let Some(m) = sub.try_recv().unwrap() {
            got.push(m);
        }
        assert_eq!(got.len(), 20);
        for (i, m) in got.iter().enumerate() {
            assert_eq!(m.header.seq, i as u64);
            assert_eq!(m.header.publisher_pid(), std::process::id());
            assert_eq!(m.header.sim_time_ns, -1);
            assert!((m.vx_m_s - i as f32 * 0.1).abs() < 1e-6);
        }
        assert!(got
            .windows(2)
            .all(|w| w[0].header.stamp_ns <= w[1].header.stamp_ns));
        assert_eq!(sub.lost(), 0);
        assert!(
            !leftover_files(&prefix).is_empty(),
            "the test must look where iceoryx2 writes"
        );
    }
    let left = leftover_files(&prefix);
    assert!(
        left.iter().all(|f| f.ends_with(".global_mgmt")),
        "only the domain segment may stay: {left:?}"
    );
    let cleanup = ipc_runtime::clean_domain(&config).unwrap();
    assert!(
        cleanup.alive_nodes.is_empty() && cleanup.segment_removed,
        "{cleanup:?}"
    );
    let left = leftover_files(&prefix);
    assert!(
        left.is_empty(),
        "files left after the domain was cleaned: {left:?}"
    );
}

#[test]
fn a_waiting_subscriber_wakes_on_send_and_times_out_without() {
    let prefix = unique_prefix("wake");
    let config = ipc_config(Some(&prefix)).unwrap();
    let b = Ipc::with_config("listener", &config).unwrap();
    let mut sub = b.subscriber(&topics::GOAL).unwrap();

    let t0 = Instant::now();
    assert!(!sub.wait(Duration::from_millis(50)).unwrap());
    assert!(
        t0.elapsed() >= Duration::from_millis(45),
        "returned before the timeout"
    );

    let sender = std::thread::spawn(move || {
        let config = ipc_config(Some(&prefix)).unwrap();
        let a = Ipc::with_config("talker", &config).unwrap();
        let mut publ = a.publisher(&topics::GOAL).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        publ.send(ipc_types::NavGoal {
            goal_id: 7,
            ..Default::default()
        })
        .unwrap();
        std::thread::sleep(Duration::from_millis(300));
    });
    // Watchdog bound, not a speed claim: the send comes after 100 ms.
    assert!(sub.wait(Duration::from_secs(10)).unwrap());
    assert_eq!(sub.latest().unwrap().map(|g| g.goal_id), Some(7));
    sender.join().unwrap();
    drop((sub, b));
    assert!(ipc_runtime::clean_domain(&config).unwrap().segment_removed);
}

#[test]
fn gaps_in_sequence_are_counted() {
    let prefix = unique_prefix("gaps");
    let config = ipc_config(Some(&prefix)).unwrap();
    let a = Ipc::with_config("talker", &config).unwrap();
    let mut publ = a.publisher(&topics::CMD_VEL).unwrap();
    // A buffer of 4 with safe overflow: 10 sends overwrite the 6 oldest.
    let mut sub = a.subscriber_with_buffer(&topics::CMD_VEL, 4).unwrap();
    for _ in 0..10 {
        publ.send(VelocityCommand::default()).unwrap();
    }
    let mut seqs = Vec::new();
    while let Some(m) = sub.try_recv().unwrap() {
        seqs.push(m.header.seq);
    }
    assert_eq!(seqs, vec![6, 7, 8, 9]);
    publ.send(VelocityCommand::default()).unwrap();
    sub.try_recv().unwrap();
    assert_eq!(sub.lost(), 0, "the first message seen is not a gap");
    // Drop three on the floor by overflowing again.
    for _ in 0..8 {
        publ.send(VelocityCommand::default()).unwrap();
    }
    while sub.try_recv().unwrap().is_some() {}
    assert_eq!(sub.lost(), 4);
    drop((sub, publ, a));
    assert!(ipc_runtime::clean_domain(&config).unwrap().segment_removed);
}
