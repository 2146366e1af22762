//! `record-bench`: how many LowState-sized messages per second the recorder keeps up with.

use std::io::BufWriter;
use std::time::{Duration, Instant};

use ipc_runtime::{ipc_config, monotonic_ns, Ipc, RateLoop};
use ipc_types::{topics, Layout, LowState};
use record::Recorder;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// The recorder's core alone: raw + JSON twin of each LowState into a zstd MCAP file.
fn core_throughput(n: usize) -> (f64, f64, f64) {
    let path = std::env::temp_dir().join(format!("record-bench-{}.mcap", std::process::id()));
    let mut rec = Recorder::new(BufWriter::new(
        std::fs::File::create(&path).expect("temp file"),
    ))
    .expect("mcap");
    rec.add_topic(topics::LOW_STATE.name, LowState::SCHEMA)
        .expect("topic");
    let mut m = LowState::default();
    let mut batch_us = Vec::new();
    let start = Instant::now();
    for chunk in 0..n / 1000 {
        let t0 = Instant::now();
        for i in 0..1000 {
            m.header.seq = (chunk * 1000 + i) as u64;
            m.q_rad[0] = i as f32;
            rec.record(topics::LOW_STATE.name, m.as_bytes(), monotonic_ns())
                .expect("record");
        }
        batch_us.push(t0.elapsed().as_secs_f64() * 1e6 / 1000.0);
        if chunk % 500 == 499 {
            rec.flush().expect("flush");
        }
    }
    rec.finish().expect("finish");
    let rate = n as f64 / start.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&path);
    batch_us.sort_by(f64::total_cmp);
    (
        rate,
        percentile(&batch_us, 50.0),
        percentile(&batch_us, 99.0),
    )
}

/// Through IPC: a publisher thread at `rate_hz` for `secs`, the recording loop (10 ms
/// cycles, as the `record` binary runs) in this thread. Returns (received, lost).
fn through_ipc(rate_hz: f64, secs: f64) -> (u64, u64) {
    let prefix = format!("se_recbench_{}_{}_", std::process::id(), rate_hz as u64);
    let config = ipc_config(Some(&prefix)).expect("config");
    let ipc = Ipc::with_config("bench-recorder", &config).expect("node");
    let mut sub = ipc
        .subscriber_with_buffer(&topics::LOW_STATE, usize::MAX)
        .expect("subscriber");
    let path = std::env::temp_dir().join(format!("record-bench-ipc-{}.mcap", std::process::id()));
    let mut rec = Recorder::new(BufWriter::new(
        std::fs::File::create(&path).expect("temp file"),
    ))
    .expect("mcap");
    rec.add_topic(topics::LOW_STATE.name, LowState::SCHEMA)
        .expect("topic");
    let cfg2 = config.clone();
    let publisher = std::thread::spawn(move || {
        let ipc = Ipc::with_config("bench-publisher", &cfg2).expect("node");
        let mut p = ipc.publisher(&topics::LOW_STATE).expect("publisher");
        std::thread::sleep(Duration::from_millis(100));
        // Sends in bursts every millisecond to reach high rates without a busy loop.
        let per_ms = (rate_hz / 1000.0).max(1.0) as usize;
        let mut rl = RateLoop::new(rate_hz / per_ms as f64);
        let n = (rate_hz * secs) as usize;
        let mut sent = 0;
        while sent < n {
            rl.tick_with(|d| {
                std::thread::sleep(d);
                true
            });
            for _ in 0..per_ms.min(n - sent) {
                p.send(LowState::default()).expect("send");
                sent += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    });
    let mut received = 0u64;
    let end = Instant::now() + Duration::from_secs_f64(secs + 1.0);
    while Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
        let now = monotonic_ns();
        while let Some(m) = sub.try_recv().expect("receive") {
            rec.record(topics::LOW_STATE.name, m.as_bytes(), now)
                .expect("record");
            received += 1;
        }
    }
    publisher.join().expect("publisher thread");
    let lost = rec
        .summary()
        .get(topics::LOW_STATE.name)
        .map(|s| s.lost)
        .unwrap_or(0);
    rec.finish().expect("finish");
    let _ = std::fs::remove_file(&path);
    drop((sub, ipc));
    let _ = ipc_runtime::clean_domain(&config);
    (received, lost)
}

fn main() {
    println!(
        "record-bench: LowState ({} bytes), raw + JSON twin, zstd chunks",
        LowState::SCHEMA.size
    );
    let (rate, med, p99) = core_throughput(200_000);
    println!("recorder core, one thread: {rate:.0} messages/s  (per message median {med:.2} us, p99 {p99:.2} us over batches of 1000)");
    let mut best = 0.0;
    for r in [1_000.0, 2_000.0, 5_000.0, 10_000.0, 20_000.0] {
        let (received, lost) = through_ipc(r, 2.0);
        println!("through iceoryx2 at {r:>6.0} Hz for 2 s: received {received}, dropped {lost}");
        if lost == 0 && received as f64 >= r * 2.0 {
            best = r;
        }
    }
    println!("record-bench core_msgs_per_s={rate:.0} ipc_zero_drop_hz={best:.0}");
}
