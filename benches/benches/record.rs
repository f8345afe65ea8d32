//! Run-log recording overhead: the same simulated run with `NoObserver` and with a
//! `Recorder` writing an MCAP log into memory, side by side in one group so the cost of
//! recording reads as the ratio of the two. Two runs: a small scene (one post, ideal 12-ray
//! sensor, 8 m x 8 m grid) and the built-in `paper-fig2b` scenario at the default recording
//! rates. `recorder` writes on the recorder's writer thread (the default), `recorder_inline`
//! does the same work on the simulator's thread, and `recorder_raw` writes uncompressed
//! chunks, which splits the cost into building the protobuf messages and compressing them. The log size of each run is printed once before it is
//! measured.

// Benches run on std; criterion's builder methods return `&mut Self` for chaining.
#![allow(clippy::std_instead_of_core, unused_results)]

use std::hint::black_box;
use std::io::Cursor;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use vff_core::grid::GridConfig;
use vff_core::navigator::NavigatorConfig;
use vff_core::scenario::Scenario;
use vff_core::sim::{NoObserver, RobotConfig, SensorKind, Setup, SimConfig, run};
use vff_core::sonar::SonarModel;
use vff_core::world::{Obstacle, Shape, World};
use vff_core::{Pose2, Vec2};
use vff_io::record::{Compression, RecordOptions, Recorder, summarize};

/// The small scene of the recorder's tests: a post between the start and the target.
fn small() -> Setup {
    let mut navigator = NavigatorConfig {
        grid: GridConfig {
            width: 80,
            height: 80,
            origin: Vec2::new(-4.0, -4.0),
            ..GridConfig::default()
        },
        ..NavigatorConfig::default()
    };
    navigator.vff.fcr = 0.003;
    navigator.controller.v_max = 0.15;
    let post = Shape::circle(Vec2::new(-0.5, 0.5), 0.15).expect("valid circle");
    Setup {
        world: World::new(vec![Obstacle::fixed(post)]).expect("valid world"),
        robot: RobotConfig {
            start: Pose2::new(0.0, 0.0, 0.0),
            radius: 0.1,
        },
        target: Vec2::new(-1.0, 1.0),
        navigator,
        sensor: SensorKind::Ideal { count: 12 },
        sonar: SonarModel::default(),
        sim: SimConfig {
            t_max: 60.0,
            ..SimConfig::default()
        },
    }
}

/// The built-in `paper-fig2b` scenario and its text.
fn fig2b() -> (Setup, String) {
    let scenario = Scenario::builtin("paper-fig2b")
        .expect("paper-fig2b is built in")
        .expect("paper-fig2b parses");
    let text = scenario.to_toml_string().expect("paper-fig2b prints");
    (scenario.to_setup().expect("paper-fig2b builds"), text)
}

/// One recorded run into memory: the log bytes.
fn record(setup: &Setup, options: &RecordOptions) -> Vec<u8> {
    let mut recorder = Recorder::new(
        Cursor::new(Vec::with_capacity(1 << 20)),
        setup,
        options.clone(),
    )
    .expect("recorder starts");
    let result = run(setup, &mut recorder).expect("the run succeeds");
    black_box(result);
    recorder.finish().expect("the log finishes").into_inner()
}

fn bench_record(c: &mut Criterion) {
    let (fig, text) = fig2b();
    let cases = [
        ("small", small(), RecordOptions::default()),
        (
            "paper-fig2b",
            fig,
            RecordOptions {
                scenario_toml: Some(text),
                ..RecordOptions::default()
            },
        ),
    ];
    let mut group = c.benchmark_group("record");
    group.sample_size(20);
    for (name, setup, options) in &cases {
        let log = record(setup, options);
        let summary = summarize(&log).expect("the log reads back");
        println!(
            "record/{name}: log {} bytes, {} messages over {:.2} s of run",
            log.len(),
            summary.message_count,
            summary.duration()
        );
        group.bench_function(BenchmarkId::new("no_observer", name), |b| {
            b.iter(|| run(black_box(setup), &mut NoObserver).expect("the run succeeds"))
        });
        group.bench_function(BenchmarkId::new("recorder", name), |b| {
            b.iter(|| record(black_box(setup), options))
        });
        let inline = RecordOptions {
            background: false,
            ..options.clone()
        };
        group.bench_function(BenchmarkId::new("recorder_inline", name), |b| {
            b.iter(|| record(black_box(setup), &inline))
        });
        let raw = RecordOptions {
            compression: Compression::None,
            ..options.clone()
        };
        group.bench_function(BenchmarkId::new("recorder_raw", name), |b| {
            b.iter(|| record(black_box(setup), &raw))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_record);
criterion_main!(benches);
