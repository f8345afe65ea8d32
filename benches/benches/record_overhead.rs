//! What recording costs a long run: a BARN world (world 6 with the rotating sonar: it times
//! out after 100 s simulated) without an observer and with a `Recorder` writing its MCAP log
//! to a file, interleaved round by round (plain, recorded, plain, recorded, ...) so the
//! machine's load changes hit both alike. Prints each side's median wall time, the ratio of
//! the medians (the budget: at most 1.2), the median of the per-round ratios, the
//! log's size and messages, and the cost per message: (recorded - plain) / messages. The
//! recorded run is also timed in its parts: creating the log, the run, finishing the log.
//!
//! `cargo bench -p vff-benches --bench record_overhead` (`ROUNDS=N` to change the 15 rounds,
//! `POSE_PERIOD=S` to write `/robot/pose` every S seconds instead of at every update,
//! `OVERWRITE=1` to overwrite one file in every round instead of writing a new one,
//! `INLINE=1` to write the log on the simulator's thread).

// Benches run on std.
#![allow(clippy::std_instead_of_core, unused_results)]

use std::hint::black_box;
use std::time::Instant;

use vff_core::sim::{NoObserver, Setup, run};
use vff_io::bench::barn;
use vff_io::record::{RecordOptions, Recorder, summarize};

fn setup() -> (Setup, String) {
    let worlds = barn::worlds().expect("the BARN worlds load");
    let mut scenario = barn::scenario(&worlds[6]);
    scenario
        .set_override("sensor.kind", "\"rotating\"")
        .expect("a valid override");
    let text = scenario.to_toml_string().expect("the scenario prints");
    (scenario.to_setup().expect("barn-6 builds"), text)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let rounds: usize = std::env::var("ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(15);
    let (setup, text) = setup();
    let dir = tempfile_dir();
    // Each recorded run writes a new file: overwriting the last one would add the file
    // system's cost of freeing its blocks (`OVERWRITE=1` measures that way).
    let overwrite = std::env::var("OVERWRITE").is_ok_and(|v| v == "1");
    let round = std::cell::Cell::new(0_usize);
    let path = |i: usize| dir.join(format!("barn-6-{}.mcap", if overwrite { 0 } else { i }));
    // `POSE_PERIOD=0.1` (s) writes /robot/pose at 10 Hz instead of at every control update.
    let pose_period = std::env::var("POSE_PERIOD")
        .ok()
        .and_then(|p| p.parse().ok())
        .unwrap_or(RecordOptions::default().pose_period);
    // `INLINE=1` encodes and writes on the simulator's thread (`background: false`): then the
    // per-message figure is the whole cost of a message, not only what the run waits for.
    let inline = std::env::var("INLINE").is_ok_and(|v| v == "1");
    let options = RecordOptions {
        scenario_toml: Some(text),
        pose_period,
        background: !inline,
        ..RecordOptions::default()
    };
    let plain_run = || {
        let t = Instant::now();
        black_box(run(black_box(&setup), &mut NoObserver).expect("the run succeeds"));
        t.elapsed().as_secs_f64()
    };
    // The recorded run's wall time, and its parts: creating the log, the run, finishing.
    let recorded_run = || {
        let i = round.replace(round.get() + 1);
        let t = Instant::now();
        let mut rec =
            Recorder::create(path(i), &setup, options.clone()).expect("the log is created");
        let created = t.elapsed().as_secs_f64();
        black_box(run(black_box(&setup), &mut rec).expect("the run succeeds"));
        let ran = t.elapsed().as_secs_f64();
        rec.finish().expect("the log finishes");
        let total = t.elapsed().as_secs_f64();
        (total, [created, ran - created, total - ran])
    };
    // Warm up both (caches, the writer thread pool, the file).
    let _ = plain_run();
    let _ = recorded_run();
    let (mut plain, mut recorded, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
    let mut parts: [Vec<f64>; 3] = Default::default();
    for _ in 0..rounds {
        let a = plain_run();
        let (b, part) = recorded_run();
        plain.push(a);
        recorded.push(b);
        ratios.push(b / a);
        for (all, one) in parts.iter_mut().zip(part) {
            all.push(one);
        }
    }
    let bytes = std::fs::read(path(round.get() - 1)).expect("the log reads");
    let log = summarize(&bytes).expect("the log summarizes");
    let result = run(&setup, &mut NoObserver).expect("the run succeeds");
    let (p, r) = (median(&mut plain), median(&mut recorded));
    println!(
        "record_overhead/barn-6 (rotating sonar): {:.1} s simulated ({}), {} rounds interleaved, {}",
        result.samples.last().map_or(0.0, |s| s.t),
        result.outcome.name(),
        rounds,
        if overwrite {
            "overwriting one file"
        } else {
            "a new file each"
        }
    );
    if inline {
        println!("  (inline: the log written on the simulator's thread)");
    }
    println!("  without a recorder  median {:.2} ms", p * 1e3);
    println!("  recording to a file median {:.2} ms", r * 1e3);
    let [mut create, mut during, mut finish] = parts;
    println!(
        "    of which: creating the log {:.2} ms, the run {:.2} ms, finishing {:.2} ms (medians)",
        median(&mut create) * 1e3,
        median(&mut during) * 1e3,
        median(&mut finish) * 1e3
    );
    println!(
        "  ratio of the medians {:.3} (budget 1.2); median of the round ratios {:.3}",
        r / p,
        median(&mut ratios)
    );
    println!(
        "  log {} bytes, {} messages: {:.2} us per message",
        bytes.len(),
        log.message_count,
        (r - p) * 1e6 / log.message_count.max(1) as f64
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A fresh folder under the system's temporary directory.
fn tempfile_dir() -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("vff-record-overhead-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    dir
}
