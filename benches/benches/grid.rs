//! Certainty-grid benchmarks: one HIMM update per iteration (a reading with an echo at 3 m
//! on a 20 m x 20 m grid of 0.1 m cells), at a few bearings: along the acoustic axis
//! (`axis`), over the unweighted arc (`conical`, 27.5 degree half-angle) and with the
//! beam-aware cone update (`beam`, `grid.update = "cone"`) and with the Bayesian update
//! (`bayes`, `grid.update = "bayes"`, the sonars' default; every reading a new viewpoint, 2 s
//! after the last, so none is skipped as redundant). Throughput is readings per second; the
//! variants run side by side in one run, so their ratios are the figures to quote.

// Benches run on std; criterion's builder methods return `&mut Self` for chaining.
#![allow(clippy::std_instead_of_core, unused_results)]

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use vff_core::Vec2;
use vff_core::grid::{
    BayesUpdate, CertaintyGrid, ConeUpdate, ConicalUpdate, GridConfig, GridUpdate,
};

const BEARINGS_DEG: [f64; 5] = [0.0, 30.0, 45.0, 100.0, -135.0];
const RANGE: f64 = 3.0;
const MAX_RANGE: f64 = 6.0;

fn grid(conical: Option<ConicalUpdate>, update: GridUpdate) -> CertaintyGrid {
    let cfg = GridConfig {
        cell_size: 0.1,
        width: 200,
        height: 200,
        origin: Vec2::new(-10.0, -10.0),
        conical,
        update,
        ..GridConfig::default()
    };
    match CertaintyGrid::new(cfg) {
        Ok(g) => g,
        Err(e) => panic!("bench grid: {e}"),
    }
}

fn himm_update(c: &mut Criterion) {
    let origin = Vec2::new(0.03, -0.02);
    let mut group = c.benchmark_group("himm_update");
    group.throughput(Throughput::Elements(1));
    let variants = [
        ("axis", None, GridUpdate::Axis),
        ("conical", Some(ConicalUpdate::default()), GridUpdate::Axis),
        ("beam", None, GridUpdate::Cone(ConeUpdate::default())),
        ("bayes", None, GridUpdate::Bayes(BayesUpdate::default())),
    ];
    for (name, conical, update) in variants {
        for deg in BEARINGS_DEG {
            let mut g = grid(conical, update);
            let bearing = deg.to_radians();
            let mut t = 0.0;
            group.bench_with_input(BenchmarkId::new(name, deg), &bearing, |b, &br| {
                b.iter(|| {
                    t += 2.0;
                    g.update_reading(
                        black_box(origin),
                        black_box(br),
                        black_box(Some(RANGE)),
                        MAX_RANGE,
                        t,
                    );
                });
                black_box(g.cells());
            });
        }
        let mut g = grid(conical, update);
        let mut t = 0.0;
        group.bench_function(BenchmarkId::new(format!("{name}_no_echo"), 30.0), |b| {
            b.iter(|| {
                t += 2.0;
                g.update_reading(
                    black_box(origin),
                    black_box(30f64.to_radians()),
                    black_box(None),
                    RANGE,
                    t,
                );
            });
            black_box(g.cells());
        });
    }
    group.finish();
}

criterion_group!(benches, himm_update);
criterion_main!(benches);
