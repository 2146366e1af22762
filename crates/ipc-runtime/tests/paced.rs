//! The control loop's subscriber (the paced wake-up) receives every sample of a 500 Hz
//! publisher in another thread, in order, each returned by `wait` rather than found late by
//! the next one; and it switches between the event and polling as its epochs say, without
//! losing a sample at a switch.

use std::time::Duration;

use ipc_runtime::{ipc_config, Ipc, RateLoop};
use ipc_types::{topics, LowState};

mod common;
use common::{leftover_files, unique_prefix};

#[test]
fn the_control_subscriber_takes_every_sample_of_a_fixed_rate_stream() {
    const SAMPLES: u32 = 1200; // 2.4 s at 500 Hz: more than one event epoch and one paced
    let prefix = unique_prefix("paced");
    let config = ipc_config(Some(&prefix)).unwrap();
    let b = Ipc::with_config("control-loop", &config).unwrap();
    let mut sub = b.control_subscriber(&topics::LOW_STATE).unwrap();
    let publisher_config = config.clone();
    let publisher = std::thread::spawn(move || {
        let a = Ipc::with_config("robot", &publisher_config).unwrap();
        let mut publ = a.publisher(&topics::LOW_STATE).unwrap();
        // Let the subscriber's connection settle before the first sample.
        std::thread::sleep(Duration::from_millis(100));
        let mut rate = RateLoop::new(500.0);
        for i in 0..SAMPLES {
            rate.tick_with(|d| {
                std::thread::sleep(d);
                true
            });
            publ.send(LowState {
                tick_us: i,
                ..Default::default()
            })
            .unwrap();
        }
    });
    let mut got: Vec<u32> = Vec::new();
    let mut backlog = 0;
    let mut idle_waits = 0;
    while got.len() < SAMPLES as usize && idle_waits < 20 {
        if !sub.wait(Duration::from_millis(100)).unwrap() {
            idle_waits += 1;
            continue;
        }
        let mut taken = 0;
        while let Some(m) = sub.try_recv().unwrap() {
            got.push(m.tick_us);
            taken += 1;
        }
        if taken > 1 {
            backlog += taken - 1;
        }
    }
    publisher.join().unwrap();
    assert_eq!(got.len(), SAMPLES as usize, "samples received");
    assert!(
        got.windows(2).all(|w| w[1] == w[0] + 1),
        "out of order or lost"
    );
    assert_eq!(sub.lost(), 0);
    // A wait that returned without its sample would show as two samples taken at once.
    // Scheduling on a loaded machine can still bunch a few; most must come one per wait.
    assert!(
        backlog < SAMPLES as usize / 10,
        "{backlog} samples were taken behind another: waits returned late"
    );
    let stats = sub.wake_stats().expect("the paced wake-up");
    assert!(
        stats.paced_trials >= 1,
        "no paced epoch was tried: {stats:?}"
    );
    drop(sub);
    drop(b);
    let _ = ipc_runtime::clean_domain(&config);
    let left = leftover_files(&prefix);
    assert!(left.is_empty(), "left in shared memory: {left:?}");
}
