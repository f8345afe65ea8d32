//! World query benchmarks: the cost of one sonar reading against the number of obstacles.
//!
//! Random worlds of 10, 100, 1000 and 10000 obstacles (alternating circles of radius
//! 0.05..0.5 m and boxes of half extents 0.05..0.5 m at random rotations, uniformly placed in
//! a 50 m x 50 m square, seeded) are queried from 1024 precomputed random origins and
//! bearings inside the square, with the SRF-08's 6 m range:
//!
//! - `world_ray/<n>`: one ray (`World::ray_cast`); throughput 1 ray per iteration.
//! - `world_cone7/<n>`: one reading's cone cast, 7 sub-rays over 55 degrees
//!   (`World::cone_cast`); throughput 7 rays per iteration.
//!
//! - `sonar_reading/<model>/<n>`: one whole simulated SRF-08 reading
//!   (`SonarModel::measure_echoes`, 15 sub-rays) with the acoustic echo model (specular
//!   surfaces, edges, corners, diffuse echo) against the nearest-surface model; throughput 1
//!   reading per iteration.
//!
//! Static obstacles sit in a bounding-volume hierarchy, so the cost per ray should grow
//! roughly with log(n), not n.

// Benches run on std; criterion's builder methods return `&mut Self` for chaining.
#![allow(clippy::std_instead_of_core, unused_results)]

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use vff_core::Vec2;
use vff_core::sonar::{EchoModel, SimRng, SonarModel};
use vff_core::world::{Obstacle, Shape, World};

/// Side of the square the obstacles are scattered in, m.
const SIDE: f64 = 50.0;
/// Sonar range, m.
const RANGE: f64 = 6.0;
/// Number of precomputed queries cycled through.
const QUERIES: usize = 1024;

fn random_world(n: usize, seed: u64) -> World {
    let mut rng = SimRng::new(seed);
    let mut range = |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
    let obstacles = (0..n)
        .map(|i| {
            let c = Vec2::new(range(0.0, SIDE), range(0.0, SIDE));
            let shape = if i % 2 == 0 {
                Shape::circle(c, range(0.05, 0.5))
            } else {
                let half = Vec2::new(range(0.05, 0.5), range(0.05, 0.5));
                Shape::rectangle(c, half, range(-3.2, 3.2))
            };
            Obstacle::fixed(shape.expect("generated shapes are valid"))
        })
        .collect();
    World::new(obstacles).expect("a world of a few obstacles builds")
}

fn random_queries(seed: u64) -> Vec<(Vec2, f64)> {
    let mut rng = SimRng::new(seed);
    (0..QUERIES)
        .map(|_| {
            let o = Vec2::new(rng.next_f64() * SIDE, rng.next_f64() * SIDE);
            (o, (rng.next_f64() * 2.0 - 1.0) * std::f64::consts::PI)
        })
        .collect()
}

fn world_queries(c: &mut Criterion) {
    let queries = random_queries(7);
    let half_beam = 27.5f64.to_radians();
    let sizes = [10usize, 100, 1000, 10_000];
    let worlds: Vec<(usize, World)> = sizes.iter().map(|&n| (n, random_world(n, 1))).collect();

    let mut ray = c.benchmark_group("world_ray");
    ray.throughput(Throughput::Elements(1));
    for (n, world) in &worlds {
        ray.bench_with_input(BenchmarkId::from_parameter(n), world, |b, w| {
            let mut i = 0usize;
            b.iter(|| {
                let (o, a) = queries[i % QUERIES];
                i = i.wrapping_add(1);
                black_box(w.ray_cast(black_box(o), black_box(a), RANGE, 0.0))
            });
        });
    }
    ray.finish();

    let mut cone = c.benchmark_group("world_cone7");
    cone.throughput(Throughput::Elements(7));
    for (n, world) in &worlds {
        cone.bench_with_input(BenchmarkId::from_parameter(n), world, |b, w| {
            let mut i = 0usize;
            b.iter(|| {
                let (o, a) = queries[i % QUERIES];
                i = i.wrapping_add(1);
                black_box(w.cone_cast(black_box(o), black_box(a), half_beam, 7, RANGE, 0.0))
            });
        });
    }
    cone.finish();

    let mut reading = c.benchmark_group("sonar_reading");
    reading.throughput(Throughput::Elements(1));
    for (name, echo_model) in [
        ("acoustic", EchoModel::Acoustic),
        ("nearest", EchoModel::Nearest),
    ] {
        let sonar = SonarModel {
            echo_model,
            ..SonarModel::default()
        };
        for (n, world) in &worlds {
            reading.bench_with_input(BenchmarkId::new(name, n), world, |b, w| {
                let mut i = 0usize;
                let mut rng = SimRng::new(3);
                b.iter(|| {
                    let (o, a) = queries[i % QUERIES];
                    i = i.wrapping_add(1);
                    black_box(sonar.measure_echoes(w, black_box(o), black_box(a), 0.0, &mut rng))
                });
            });
        }
    }
    reading.finish();
}

criterion_group!(benches, world_queries);
criterion_main!(benches);
