//! One-hop latency of an engram channel against bare iceoryx2, between two real processes.
//!
//! `cargo bench -p engram-bus --bench hop`
//!
//! The machinery is `engram_bus::hop`. The binary is process A; it re-executes itself
//! (`--hop-echo VARIANT PID`) once per variant to
//! become the echo process B. A sends an [`EpisodeEvent`] (40 bytes) carrying a sequence number
//! on a `ping` topic, B sends it back on `pong`, A measures the round trip; one hop = RTT / 2.
//! The variants run in alternating blocks of round trips (rotating which goes first) so that
//! they share the machine's noise:
//!
//! - `engram spin`: [`Bus`] channels with the default [`BusOptions::spin`] (20 µs);
//! - `engram block`: [`Bus`] channels with `spin = 0` (pure blocking wake-up);
//! - `engram yield`: [`Bus`] channels that yield 500 µs before they block (lockstep's default);
//! - `bare block`: iceoryx2 publish-subscribe + event services by hand, the receiver blocking in
//!   `Listener::timed_wait` then `Subscriber::receive` (the wake-up engram uses, no wrapper);
//! - `bare spin`: the same with the same bounded 20 µs spin on `receive()` before blocking;
//! - `bare drain`: engram's `wait_on` loop redone on bare iceoryx2: a `Listener::try_wait`
//!   drain before every look at the subscriber, also right after a wake-up, to show what that
//!   drain costs.
//!
//! Bare iceoryx2 uses the same QoS as engram (buffers, port counts, discard backpressure) and a
//! config whose prefix is `iox2_hop<pid>_`, so every file of a run can be found and removed.
//!
//! Environment: `HOP_TRIPS` (measured round trips per variant, default 50,000), `HOP_BLOCK`
//! (round trips per block, default 250), `HOP_DECILES` (set: print each variant's deciles),
//! `HOP_PIN` (set: pin A to CPU 0 and every echo process to CPU 1 with `taskset`, which takes
//! the scheduler's placement out of the comparison).

use std::process::{Command, ExitCode};
use std::time::Instant;

use engram_bus::file_prefix;
use engram_bus::hop::{
    bare_prefix, clean_up, echo, interleaved, pipeline, spawn, stats, stop, Res, Stats, Variant,
    ECHO_FLAG, VARIANTS, WARMUP,
};

fn env_usize(key: &str, default: usize) -> usize {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn bench() -> Res<()> {
    let pid = std::process::id();
    let trips = env_usize("HOP_TRIPS", 50_000);
    let per_block = env_usize("HOP_BLOCK", 250).max(1);
    let pin = std::env::var_os("HOP_PIN").is_some();
    if pin {
        let ok = Command::new("taskset")
            .args(["-cp", "0", &pid.to_string()])
            .stdout(std::process::Stdio::null())
            .status()
            .map_err(|e| format!("taskset: {e}"))?;
        if !ok.success() {
            return Err(format!("taskset -cp 0 {pid}: {ok}"));
        }
    }
    let started = Instant::now();

    let exe = std::env::current_exe().map_err(|e| format!("current_exe: {e}"))?;
    let mut runs = Vec::new();
    for v in VARIANTS {
        let cmd = if pin {
            // taskset execs the echo process: same pid, same parent.
            let mut c = Command::new("taskset");
            c.args(["-c", "1"]).arg(&exe);
            c
        } else {
            Command::new(&exe)
        };
        runs.push(spawn(pid, v, cmd)?);
    }
    interleaved(&mut runs, WARMUP, trips, per_block)?;
    let mut failures = Vec::new();
    for run in &mut runs {
        if let Err(e) = stop(run) {
            failures.push(e);
        }
    }
    let elapsed = started.elapsed();

    let st: Vec<Stats> = runs.iter().map(|r| stats(&r.hops_ns)).collect();
    println!(
        "\nOne-hop latency (RTT/2) between two processes, {} round trips per variant in blocks of \
         {per_block}, {WARMUP} warm-up, {:.1} s total{}\n",
        st[0].n,
        elapsed.as_secs_f64(),
        if pin {
            ", A pinned to CPU 0 and B to CPU 1"
        } else {
            ", unpinned"
        }
    );
    println!("| variant | p10 µs | median µs | p90 µs | p99 µs | hops < 3 µs |");
    println!("|---|---:|---:|---:|---:|---:|");
    for (run, s) in runs.iter().zip(&st) {
        println!(
            "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.0} % |",
            run.variant.label(),
            s.p10,
            s.median,
            s.p90,
            s.p99,
            100.0 * s.fast
        );
    }
    if std::env::var_os("HOP_DECILES").is_some() {
        println!();
        for (run, s) in runs.iter().zip(&st) {
            let d: Vec<String> = s.deciles.iter().map(|d| format!("{d:.1}")).collect();
            println!("deciles µs, {}: {}", run.variant.key(), d.join(" "));
        }
    }
    let idx = |v: Variant| VARIANTS.iter().position(|&x| x == v).expect("variant");
    println!("\n| engram / bare, same wake-up | p10 | median | p90 | p99 |");
    println!("|---|---:|---:|---:|---:|");
    for (label, e, b) in [
        (
            "spin 20 µs then block",
            Variant::EngramSpin,
            Variant::BareSpin,
        ),
        ("blocking", Variant::EngramBlock, Variant::BareBlock),
        (
            "engram yield 500 µs vs bare blocking",
            Variant::EngramYield,
            Variant::BareBlock,
        ),
        (
            "blocking, vs bare with engram's drain",
            Variant::EngramBlock,
            Variant::BareDrain,
        ),
    ] {
        let (e, b) = (&st[idx(e)], &st[idx(b)]);
        println!(
            "| {label} | {:.3} | {:.3} | {:.3} | {:.3} |",
            e.p10 / b.p10,
            e.median / b.median,
            e.p90 / b.p90,
            e.p99 / b.p99
        );
    }

    // Drop every port and node before looking at what is left.
    drop(runs);
    let left = clean_up(pid);
    let prefixes = vec![file_prefix(&pipeline(pid)), bare_prefix(pid)];
    let runtime = engram_bus::runtime::runtime_dir();
    if left.is_empty() {
        println!(
            "\nclean exit: no /dev/shm, /tmp/iceoryx2 or {} entries of {prefixes:?} remain",
            runtime.display()
        );
    } else {
        failures.push(format!("left behind: {left:?}"));
    }
    if failures.is_empty() {
        Ok(())
    } else {
        Err(failures.join("; "))
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let result = if args.get(1).map(String::as_str) == Some(ECHO_FLAG) {
        let variant = args.get(2).and_then(|k| Variant::from_key(k));
        let pid = args.get(3).and_then(|p| p.parse().ok());
        match (variant, pid) {
            (Some(v), Some(pid)) => echo(v, pid),
            _ => Err(format!(
                "usage: hop {ECHO_FLAG} VARIANT PID, got {:?}",
                &args[1..]
            )),
        }
    } else {
        bench()
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hop: {e}");
            ExitCode::FAILURE
        }
    }
}
