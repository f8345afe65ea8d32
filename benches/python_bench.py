"""Python-side benchmarks of vff, side by side in one process.

1. ``vff.run`` on paper-fig2b against the straightforward numpy implementation of the same
   sampled loop (``benches/numpy_reference.py``), both timed here (median of several runs),
   reported as a ratio; the two runs' outcomes and paths are compared as a sanity check.
2. The Python overhead of ``vff.run``: against the same run made in Rust without building
   the Python result (``vff._native._bench_run``, when the module has it).
3. ``vff.run_many`` on 2 threads against 1 (the speed-up; the target is at least 1.7x on
   two free cores).

Usage: ``python benches/python_bench.py [--quick]`` (with ``vff`` installed, e.g. in the
virtual environment ``scripts/test`` builds). Timings are wall-clock medians.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy_reference  # noqa: E402
import vff  # noqa: E402


def median_time(fn: Callable[[], Any], repeats: int) -> float:
    """Median wall time of ``fn()`` over ``repeats`` calls (after one warm-up), s."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv: list[str]) -> int:
    quick = "--quick" in argv
    sc = vff.Scenario.builtin("paper-fig2b")
    params = numpy_reference.params_from_dict(sc.to_dict())

    res = vff.run(sc)
    ref = numpy_reference.run(params)
    n = min(len(res.t), len(ref.t))
    gap = float(np.max(np.hypot(res.x[:n] - ref.x[:n], res.y[:n] - ref.y[:n])))
    same_grid = float(np.mean(res.grid == ref.grid)) if res.grid.shape == ref.grid.shape else 0.0
    print("paper-fig2b, sampled, ideal 12-ray sensor")
    print(
        f"  vff.run : {res.outcome} at {res.outcome_time:.2f} s, "
        f"path {res.metrics['path_length']:.3f} m, zigzag {res.metrics['zigzag_index']:.2f} /m"
    )
    print(
        f"  numpy   : {ref.outcome} at {ref.outcome_time:.2f} s, "
        f"path {ref.metrics['path_length']:.3f} m, zigzag {ref.metrics['zigzag_index']:.2f} /m"
    )
    print(
        f"  largest position gap {gap * 1000:.2f} mm; final grids agree in {same_grid:.1%} of cells"
    )

    t_rust = median_time(lambda: vff.run(sc), 5 if quick else 31)
    t_numpy = median_time(lambda: numpy_reference.run(params), 2 if quick else 7)
    print(f"\nvff.run             {t_rust * 1e3:9.3f} ms per run")
    print(f"numpy reference     {t_numpy * 1e3:9.3f} ms per run")
    print(f"ratio               {t_numpy / t_rust:9.1f}x  (numpy / vff)")

    bench = getattr(vff._native, "_bench_run", None)
    if bench is not None:
        # Interleaved batches, best batch of each: the least disturbed estimate on a shared
        # machine (other processes only ever add time).
        reps = 20 if quick else 100
        py_runs, rust_runs = [], []
        for _ in range(5 if quick else 15):
            t0 = time.perf_counter()
            for _ in range(reps):
                vff.run(sc)
            py_runs.append((time.perf_counter() - t0) / reps)
            rust_runs.append(bench(sc, reps) / reps)
        py_best, rust_best = min(py_runs), min(rust_runs)
        print(f"vff.run, best batch {py_best * 1e3:9.3f} ms per run")
        print(f"Rust run alone      {rust_best * 1e3:9.3f} ms per run (no Python result)")
        print(
            f"Python overhead     {(py_best - rust_best) * 1e3:9.3f} ms per run "
            f"({(py_best - rust_best) / rust_best:+.0%} of the Rust run)"
        )

    batch = [
        sc.with_overrides({"controller.k2": float(k2)})
        for k2 in np.linspace(2.0, 9.0, 32 if quick else 128)
    ]
    t1 = median_time(lambda: vff.run_many(batch, threads=1), 3 if quick else 7)
    t2 = median_time(lambda: vff.run_many(batch, threads=2), 3 if quick else 7)
    print(f"\nrun_many, {len(batch)} runs: 1 thread {t1 * 1e3:.1f} ms, 2 threads {t2 * 1e3:.1f} ms")
    print(f"speed-up on 2 threads {t1 / t2:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
