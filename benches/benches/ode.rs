//! RK23 benchmarks on the unicycle under a constant command `(v, omega)`.
//!
//! - `ode_rk23_unicycle/*`: integrator throughput in accepted steps per second (criterion's
//!   `elem/s`), for the adaptive stepper at the default and at tight tolerances, for
//!   fixed steps, and for the simulator's pattern of `advance_to` every 50 ms control period.
//! - `ode_solve/unicycle_20s_default_tol`: one whole `solve` over a 20 s arc (result vectors
//!   and dense output included).

// Benches run on std; criterion's builder methods return `&mut Self` for chaining.
#![allow(clippy::std_instead_of_core, unused_results)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use vff_core::math::sin_cos;
use vff_core::ode::{Advance, OdeOptions, OdeSystem, Rk23, StepStatus, solve};

/// Unicycle `[x, y, theta]' = [v cos theta, v sin theta, omega]`, m/s and rad/s.
struct Unicycle {
    v: f64,
    omega: f64,
}

impl OdeSystem<3> for Unicycle {
    #[inline]
    fn rhs(&mut self, _t: f64, y: &[f64; 3], dydt: &mut [f64; 3]) {
        let (s, c) = sin_cos(y[2]);
        *dydt = [self.v * c, self.v * s, self.omega];
    }
}

/// Length of the simulated arc, s.
const ARC_SECONDS: f64 = 20.0;
/// Control period of the simulator's `advance_to` pattern, s.
const CONTROL_PERIOD: f64 = 0.05;
/// Number of steps in the fixed-step benchmark.
const FIXED_STEPS: u64 = 1000;

fn robot() -> Unicycle {
    Unicycle { v: 0.5, omega: 0.3 }
}

const START: [f64; 3] = [0.0, 0.0, 0.1];

/// Integrate the arc with `step` until the bound; returns the stepper for inspection.
fn run_steps(rk: &mut Rk23<3>, sys: &mut Unicycle) {
    rk.reset(sys, 0.0, START, ARC_SECONDS).expect("valid start");
    while rk.step(sys).expect("smooth problem") == StepStatus::Running {}
}

/// Integrate the arc in control periods with `advance_to`.
fn run_periods(rk: &mut Rk23<3>, sys: &mut Unicycle) {
    rk.reset(sys, 0.0, START, 0.0).expect("valid start");
    let periods = (ARC_SECONDS / CONTROL_PERIOD).round() as u32;
    for k in 1..=periods {
        let t_end = f64::from(k) * CONTROL_PERIOD;
        let r = rk.advance_to(sys, t_end, &mut []).expect("smooth problem");
        debug_assert_eq!(r, Advance::Reached);
    }
}

fn bench_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("ode_rk23_unicycle");
    for (name, opts) in [
        ("adaptive_default_tol", OdeOptions::default()),
        ("adaptive_tol_1e-6", OdeOptions::with_tolerances(1e-6, 1e-9)),
    ] {
        let mut sys = robot();
        let mut rk = Rk23::new(opts).expect("valid options");
        run_steps(&mut rk, &mut sys);
        group.throughput(Throughput::Elements(rk.stats().naccept));
        group.bench_function(name, |b| {
            b.iter(|| {
                run_steps(&mut rk, black_box(&mut sys));
                black_box(*rk.y())
            })
        });
    }

    let mut sys = robot();
    let mut rk = Rk23::new(OdeOptions::default()).expect("valid options");
    run_periods(&mut rk, &mut sys);
    group.throughput(Throughput::Elements(rk.stats().naccept));
    group.bench_function("advance_to_50ms_periods_default_tol", |b| {
        b.iter(|| {
            run_periods(&mut rk, black_box(&mut sys));
            black_box(*rk.y())
        })
    });

    let mut sys = robot();
    let mut rk = Rk23::new(OdeOptions::default()).expect("valid options");
    group.throughput(Throughput::Elements(FIXED_STEPS));
    group.bench_function("fixed_step_10ms", |b| {
        b.iter(|| {
            rk.reset(&mut sys, 0.0, START, f64::INFINITY)
                .expect("valid start");
            for _ in 0..FIXED_STEPS {
                let _norm = rk
                    .step_fixed(black_box(&mut sys), black_box(0.01))
                    .expect("smooth problem");
            }
            black_box(*rk.y())
        })
    });
    group.finish();
}

fn bench_solve(c: &mut Criterion) {
    let mut group = c.benchmark_group("ode_solve");
    let mut sys = robot();
    group.bench_function("unicycle_20s_default_tol", |b| {
        b.iter(|| {
            let sol = solve(
                black_box(&mut sys),
                (0.0, ARC_SECONDS),
                black_box(START),
                OdeOptions::default(),
                &mut [],
                None,
            )
            .expect("smooth problem");
            black_box(sol)
        })
    });
    group.finish();
}

criterion_group!(benches, bench_steps, bench_solve);
criterion_main!(benches);
