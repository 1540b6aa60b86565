//! Recorder throughput (MB/s and messages/s) for small (5 floats) and large (1 MiB) `sensors`
//! messages, beside the `mcap` crate writing the same messages in-process with no bus.
//!
//! - `bare_mcap`: `mcap::Writer` (same options: ros2 profile, zstd, 1 MiB chunks, zstd on the
//!   writing thread), each message CDR-encoded then written.
//! - `session_writer`: engram's `SessionWriter`, no bus (adds the timed chunk flush).
//! - `recorder_bus`: `run_recorder` in its own thread receiving from a publisher on the iceoryx2
//!   bus; the publisher stays at most half a subscriber buffer ahead of the recorder so nothing
//!   is dropped. Timed from the first send to the finished file (so it includes the default
//!   20 ms reorder window once, at the end). `recorder_bus_arrival_order`: the same with
//!   `reorder_window = 0`.
//!
//! `cargo bench -p engram-recorder --bench throughput`

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use engram_bus::schema::{self, Channel};
use engram_bus::{topics, Bus, BusOptions, SensorHeader};
use engram_recorder::{run_recorder, RecorderOptions, SessionOptions, SessionWriter};

struct Case {
    name: &'static str,
    floats: usize,
    count: u64,
    bus: BusOptions,
}

/// Deterministic sensor-like values with noise in the low bits (compresses like real data:
/// poorly).
fn payload(floats: usize, seq: u64) -> Vec<f32> {
    let mut x = seq.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..floats)
        .map(|i| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (i as f32 * 0.001).sin() + (x >> 40) as f32 / (1u64 << 24) as f32 * 0.01
        })
        .collect()
}

fn header(seq: u64, floats: usize) -> SensorHeader {
    SensorHeader {
        seq,
        stamp_ns: seq * 1_000_000,
        episode: 0,
        len: floats as u32,
    }
}

fn bytes_per_message(floats: usize) -> u64 {
    (4 + 24 + 4 * floats) as u64
}

fn bare_mcap(path: &Path, case: &Case, data: &[Vec<f32>]) -> Duration {
    let start = Instant::now();
    let file = std::io::BufWriter::with_capacity(256 * 1024, std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(1024 * 1024))
        .compression_threads(0)
        .create(file)
        .unwrap();
    let ch = Channel::Sensors;
    let schema_id = w
        .add_schema(ch.schema_name(), "ros2msg", ch.schema_text().as_bytes())
        .unwrap();
    let channel_id = w
        .add_channel(schema_id, ch.mcap_topic(), "cdr", &Default::default())
        .unwrap();
    let mut buf = Vec::new();
    for seq in 0..case.count {
        let values = &data[seq as usize % data.len()];
        buf.clear();
        schema::encode(&header(seq, case.floats), values, &mut buf).unwrap();
        let h = mcap::records::MessageHeader {
            channel_id,
            sequence: seq as u32,
            log_time: seq * 1_000_000,
            publish_time: seq * 1_000_000,
        };
        w.write_to_known_channel(&h, &buf).unwrap();
    }
    w.finish().unwrap();
    start.elapsed()
}

fn session_writer(path: &Path, case: &Case, data: &[Vec<f32>]) -> Duration {
    let start = Instant::now();
    let options = SessionOptions::default().with_channels(vec![Channel::Sensors]);
    let mut w = SessionWriter::create(path, options).unwrap();
    for seq in 0..case.count {
        let values = &data[seq as usize % data.len()];
        w.write_sensors(&header(seq, case.floats), values).unwrap();
    }
    w.finish(None).unwrap();
    start.elapsed()
}

fn recorder_bus(
    path: &Path,
    case: &Case,
    data: &[Vec<f32>],
    run: u64,
    reorder: Duration,
) -> Duration {
    let pipeline = format!("bench{}x{run}", std::process::id());
    let received = Arc::new(AtomicU64::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel();
    let tx = Mutex::new(tx);
    let mut options = RecorderOptions::new(&pipeline, path);
    options.channels = vec![Channel::Sensors];
    options.bus = case.bus.clone();
    options.reorder_window = reorder;
    options.received = Some(received.clone());
    options.stop = Some(stop.clone());
    options.on_ready = Some(Arc::new(move || {
        let _ = tx.lock().unwrap().send(());
    }));
    let recorder = std::thread::spawn(move || run_recorder(options));
    rx.recv_timeout(Duration::from_secs(30)).unwrap();
    let bus = Bus::with_options(&pipeline, "bench-publisher", case.bus.clone()).unwrap();
    let publisher = bus
        .slice_topic::<SensorHeader>(topics::SENSORS)
        .unwrap()
        .publisher(case.floats)
        .unwrap();
    let ahead = (case.bus.buffer / 2).max(1) as u64;
    let start = Instant::now();
    for seq in 0..case.count {
        while seq - received.load(Ordering::Relaxed) >= ahead {
            // Sleep, not spin: on two cores a spinning publisher takes the recorder's CPU.
            std::thread::sleep(Duration::from_micros(20));
        }
        let values = &data[seq as usize % data.len()];
        publisher.send(&header(seq, case.floats), values).unwrap();
    }
    while received.load(Ordering::Relaxed) < case.count {
        std::thread::sleep(Duration::from_micros(50));
    }
    stop.store(true, Ordering::Relaxed);
    let summary = recorder.join().unwrap().unwrap();
    let took = start.elapsed();
    assert_eq!(summary.total_messages(), case.count);
    assert_eq!(summary.missing(), 0);
    took
}

fn bench(c: &mut Criterion) {
    let cases = [
        Case {
            name: "small_5_floats",
            floats: 5,
            count: 300_000,
            // A deeper buffer than the default 256 lets the publisher run further ahead, so the
            // bench's flow control (half a buffer) costs fewer sleeps and wake-ups.
            bus: BusOptions {
                buffer: 4096,
                max_subscribers: 2,
                max_publishers: 1,
                ..BusOptions::default()
            },
        },
        Case {
            name: "large_1MiB",
            floats: 262_144,
            count: 160,
            bus: BusOptions {
                buffer: 8,
                max_subscribers: 2,
                max_publishers: 1,
                ..BusOptions::default()
            },
        },
    ];
    let mut run = 0u64;
    // The sessions written, removed with it at the end (also when a run panics).
    let dir = tempfile::TempDir::with_prefix("engram-bench-").unwrap();
    for case in &cases {
        let data: Vec<Vec<f32>> = (0..16).map(|s| payload(case.floats, s)).collect();
        let mut group = c.benchmark_group(case.name);
        group.throughput(Throughput::Bytes(
            bytes_per_message(case.floats) * case.count,
        ));
        group.sample_size(10);
        group.warm_up_time(Duration::from_secs(1));
        group.measurement_time(Duration::from_secs(8));
        let path = dir.path().join(format!("{}.mcap", case.name));
        group.bench_function("bare_mcap", |b| {
            b.iter_custom(|iters| (0..iters).map(|_| bare_mcap(&path, case, &data)).sum())
        });
        group.bench_function("session_writer", |b| {
            b.iter_custom(|iters| (0..iters).map(|_| session_writer(&path, case, &data)).sum())
        });
        for (name, reorder) in [
            ("recorder_bus", Duration::from_millis(20)),
            ("recorder_bus_arrival_order", Duration::ZERO),
        ] {
            group.bench_function(name, |b| {
                b.iter_custom(|iters| {
                    (0..iters)
                        .map(|_| {
                            run += 1;
                            recorder_bus(&path, case, &data, run, reorder)
                        })
                        .sum()
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
