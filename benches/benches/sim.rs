//! Closed-loop simulation speed on the built-in `paper-fig2b` scenario.
//!
//! - sampled mode (the robot as built): throughput in control cycles, one per trajectory
//!   sample, so the figure reads as control cycles per second;
//! - continuous mode (the paper's ode23 model): throughput in right-hand-side evaluations
//!   (each one casts the 12 ideal rays and forms the force), so the figure reads as RHS
//!   evaluations per second;
//! - the rotating-sonar robot on `quadrant-ne`, in control cycles.

// Benches run on std; criterion's builder methods return `&mut Self` for chaining.
#![allow(clippy::std_instead_of_core, unused_results)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vff_core::scenario::Scenario;
use vff_core::sim::{NoObserver, Setup, SimMode, run};

fn builtin(name: &str) -> Setup {
    Scenario::builtin(name)
        .expect("built in")
        .expect("parses")
        .to_setup()
        .expect("valid setup")
}

fn closed_loop(c: &mut Criterion) {
    let mut group = c.benchmark_group("sim_paper_fig2b");
    let sampled = builtin("paper-fig2b");
    let cycles = run(&sampled, &mut NoObserver).expect("runs").samples.len();
    group.throughput(Throughput::Elements(cycles as u64));
    group.bench_function("sampled_control_cycles", |b| {
        b.iter(|| run(black_box(&sampled), &mut NoObserver).expect("runs"))
    });

    let mut continuous = builtin("paper-fig2b");
    continuous.sim.mode = SimMode::Continuous;
    let nfev = run(&continuous, &mut NoObserver).expect("runs").stats.nfev;
    group.throughput(Throughput::Elements(nfev));
    group.bench_function("continuous_rhs_evaluations", |b| {
        b.iter(|| run(black_box(&continuous), &mut NoObserver).expect("runs"))
    });
    group.finish();

    let mut group = c.benchmark_group("sim_rotating_quadrant_ne");
    let rotating = builtin("quadrant-ne");
    let cycles = run(&rotating, &mut NoObserver).expect("runs").samples.len();
    group.throughput(Throughput::Elements(cycles as u64));
    group.bench_function("sampled_control_cycles", |b| {
        b.iter(|| run(black_box(&rotating), &mut NoObserver).expect("runs"))
    });
    group.finish();
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
