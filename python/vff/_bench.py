"""Benchmark suites from Python: :func:`bench` and :func:`bench_summary`.

:func:`bench` runs the suites of ``vff bench`` (``barn``, ``tb3``, ``generated``,
``classic``) and returns the rows of its ``runs.csv`` as a :class:`pandas.DataFrame`; the
runs go through the same Rust pool, with the GIL released. With an ``executor`` (any
:class:`concurrent.futures.Executor` or a ``dask.distributed.Client``) the worlds are split
into tasks that each run a slice of one suite and return plain columns, so a cluster can run
the benchmark; the rows are identical either way.

:func:`bench_summary` turns the rows into the table of ``summary.csv``: per suite and
configuration, the outcome rates with their 95 % Wilson intervals, the mean scores and the
median time to the goal.

Units are SI: seconds, metres.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import Executor
from typing import Any, Union

import numpy as np
import pandas as pd

from . import _native
from ._analysis import _Submitter, _check_count, _check_executor, _worker_count

__all__ = ["bench", "bench_summary", "OUTCOMES", "RUN_COLUMNS"]

#: The outcomes a run can end with (``error``: it could not be set up), in table order.
OUTCOMES = ("reached", "collided", "timeout", "stuck")

#: The columns of :func:`bench`'s frame: those of ``vff bench``'s ``runs.csv``.
RUN_COLUMNS = (
    "suite",
    "world",
    "configuration",
    "seed",
    "outcome",
    "expected",
    "time",
    "time_to_goal",
    "path_length",
    "reference_length",
    "path_ratio",
    "min_clearance",
    "zigzag_index",
    "score",
    "score_vmax",
    "v_max",
    "readings_per_second",
    "final_distance",
    "error",
    "map_precision",
    "map_recall",
    "false_blocking",
)

#: The two-sided 95 % normal quantile.
_Z95 = 1.959963984540054

Value = Union[str, int, float, bool, Sequence[Any]]


def _toml_text(value: Any, *, inner: bool = False) -> str:
    """A Python value as the text ``vff bench --set`` takes (a TOML value)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"a benchmark override must be a finite number, got {v}")
        return repr(v)
    if isinstance(value, str):
        # A bare word is taken as a string where the key takes one; inside an array it
        # must be quoted.
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"' if inner else value
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_text(v, inner=True) for v in value) + "]"
    raise TypeError(
        f"a benchmark override must be a number, bool, str or a list of them, got "
        f"{type(value).__name__}"
    )


def _suites(suites: str | Iterable[str]) -> list[str]:
    names = [suites] if isinstance(suites, str) else list(suites)
    if not names:
        raise ValueError("no suite given; the suites are barn, tb3, generated, classic")
    for s in names:
        if not isinstance(s, str):
            raise TypeError(f"suites must be names (str), got {type(s).__name__}")
    return names


def _pairs(what: str, d: Mapping[str, Any] | None) -> list[tuple[str, str]]:
    if d is None:
        return []
    if not isinstance(d, Mapping):
        raise TypeError(f"{what} must be a dict of dotted keys to values, got {type(d).__name__}")
    return [(str(k), _toml_text(v)) for k, v in d.items()]


def _matrix(m: Mapping[str, Iterable[Any]] | None) -> list[tuple[str, list[str]]]:
    if m is None:
        return []
    if not isinstance(m, Mapping):
        raise TypeError(f"matrix must be a dict of dotted keys to lists, got {type(m).__name__}")
    out = []
    for k, values in m.items():
        if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
            raise TypeError(f"matrix[{k!r}] must be a list of values, got {values!r}")
        texts = [_toml_text(v) for v in values]
        if not texts:
            raise ValueError(f"matrix[{k!r}] is empty")
        out.append((str(k), texts))
    return out


def _frame(columns: Mapping[str, Any]) -> pd.DataFrame:
    df = pd.DataFrame({c: columns[c] for c in RUN_COLUMNS})
    df["seed"] = df["seed"].astype("int64")
    return df


def _task(
    suite: str,
    worlds: str,
    overrides: list[tuple[str, str]],
    matrix: list[tuple[str, list[str]]],
    repeats: int,
    seed: int,
) -> dict[str, list[Any]]:
    """Executor task: one slice of one suite, on one thread; plain columns come back."""
    from vff import _native as native

    cols = native._bench([suite], overrides, matrix, repeats, seed, 1, worlds)
    return {k: list(v) for k, v in cols.items()}


def bench(
    suites: str | Iterable[str],
    matrix: Mapping[str, Iterable[Value]] | None = None,
    overrides: Mapping[str, Value] | None = None,
    *,
    repeats: int = 1,
    seed: int = 0,
    threads: int | None = None,
    executor: Executor | _Submitter | None = None,
    worlds: str | None = None,
) -> pd.DataFrame:
    """Run benchmark suites; one row per run, as in ``vff bench``'s ``runs.csv``.

    Parameters
    ----------
    suites:
        ``"barn"``, ``"tb3"``, ``"generated"`` (or ``"generated:count=20,seed=7"``),
        ``"classic"``, or a list of them.
    matrix:
        Dotted scenario keys to lists of values, e.g.
        ``{"sensor.kind": ["rotating", "ring", "ideal"]}``; every combination is a
        configuration (the last key varies fastest).
    overrides:
        Dotted scenario keys to values applied to every run, e.g.
        ``{"controller.v_max": 0.2}``.
    repeats:
        Runs per world and configuration; repeat ``r`` uses ``sim.seed = seed + r``.
    seed:
        The first ``sim.seed``.
    threads:
        Rust threads (default: one per core); ignored with an executor (each task uses one).
    executor:
        ``None`` runs here. Otherwise an object with ``submit`` (a
        :class:`concurrent.futures.Executor`, a ``dask.distributed.Client``): the worlds are
        split into tasks of one suite each.
    worlds:
        Which worlds to run, as ``vff bench --worlds``: ``"0-98,u-trap"``.

    Returns
    -------
    pandas.DataFrame
        The columns of :data:`RUN_COLUMNS`: suite, world, configuration, seed, outcome
        (``reached``, ``collided``, ``timeout``, ``stuck`` or ``error``), expected, time (s),
        time_to_goal (s, NaN unless reached), path_length and reference_length (m),
        path_ratio, min_clearance (m), zigzag_index (1/m), score and score_vmax (BARN's
        score with t_opt at 2 m/s and at ``v_max``), v_max (m/s), readings_per_second,
        final_distance (m), error, and the map's figures over the area the readings covered
        (NaN where undefined): map_precision (of the final map's marked cells, the fraction
        within one cell size of an obstacle surface), map_recall (of the truly occupied cells,
        the fraction with a marked cell within one cell) and false_blocking (once a second,
        the fraction of the reference path's corridor within 2 m of the robot that the map
        marked occupied). The rows do not depend on ``threads`` or ``executor``.

    Bad suites, keys or values raise ``ValueError`` or :class:`vff.ScenarioError` before
    anything runs; Ctrl-C stops the runs and raises ``KeyboardInterrupt``.
    """
    names = _suites(suites)
    sets = _pairs("overrides", overrides)
    mat = _matrix(matrix)
    reps = _check_count("repeats", repeats)
    assert reps is not None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    n_threads = _check_count("threads", threads, optional=True)
    _check_executor(executor)
    if executor is None:
        cols = _native._bench(names, sets, mat, reps, int(seed), n_threads, worlds)
        return _frame(cols)
    # Plan here: a bad suite, key or value fails before any task is sent.
    selected = _native._bench_plan(names, sets, mat, reps, int(seed), worlds)
    tasks: list[tuple[str, str]] = []
    per_task = max(1, _worker_count(executor))
    for suite, chosen in zip(names, selected):
        size = max(1, math.ceil(len(chosen) / (4 * per_task)))
        for i in range(0, len(chosen), size):
            tasks.append((suite, ",".join(chosen[i : i + size])))
    if not tasks:
        raise ValueError(f"worlds={worlds!r} selects no world of {', '.join(names)}")
    futures = [executor.submit(_task, s, w, sets, mat, reps, int(seed)) for s, w in tasks]
    parts = []
    try:
        for f in futures:
            parts.append(_frame(f.result()))
    except BaseException:
        for f in futures:
            cancel = getattr(f, "cancel", None)
            if callable(cancel):
                cancel()
        raise
    return pd.concat(parts, ignore_index=True)


def _wilson(k: int, n: int) -> tuple[float, float, float]:
    """``(rate, low, high)``: ``k`` in ``n`` with its 95 % Wilson score interval."""
    if n == 0:
        return (math.nan, math.nan, math.nan)
    p = k / n
    z2 = _Z95 * _Z95
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = _Z95 / denom * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n))
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k >= n else min(1.0, centre + half)
    return (p, low, high)


def bench_summary(df: pd.DataFrame) -> pd.DataFrame:
    """The summary of :func:`bench`'s rows, as ``vff bench``'s ``summary.csv``.

    One row per suite and configuration (in the order they first appear): ``runs`` (runs
    made; errors excluded), ``errors``, each outcome rate of :data:`OUTCOMES` with
    ``_low`` and ``_high`` (the 95 % Wilson interval), ``as_expected`` with its interval
    (the classic suite; NaN elsewhere), ``mean_score``, ``mean_score_vmax``,
    ``median_time_to_goal`` (s, of the runs that reached), ``mean_readings_per_second``,
    and ``mean_map_precision``, ``mean_map_recall`` and ``mean_false_blocking`` (over the
    runs where they are not NaN; NaN without any, or when the rows lack the column).
    """
    missing = [c for c in ("suite", "configuration", "outcome") if c not in df.columns]
    if missing:
        raise ValueError(f"bench_summary needs the rows of vff.bench; missing columns {missing}")
    out = []
    for (suite, config), g in df.groupby(["suite", "configuration"], sort=False):
        made = g[g["outcome"] != "error"]
        n = len(made)
        row: dict[str, Any] = {
            "suite": suite,
            "configuration": config,
            "runs": n,
            "errors": len(g) - n,
        }
        for o in OUTCOMES:
            rate, low, high = _wilson(int((made["outcome"] == o).sum()), n)
            row[o], row[f"{o}_low"], row[f"{o}_high"] = rate, low, high
        exp = made[made["expected"].notna()] if "expected" in made else made.iloc[0:0]
        hits = int((exp["outcome"] == exp["expected"]).sum()) if len(exp) else 0
        rate, low, high = _wilson(hits, len(exp)) if len(exp) else (math.nan,) * 3
        row["as_expected"], row["as_expected_low"], row["as_expected_high"] = rate, low, high
        row["mean_score"] = float(made["score"].mean()) if n else math.nan
        row["mean_score_vmax"] = float(made["score_vmax"].mean()) if n else math.nan
        reached = made[made["outcome"] == "reached"]["time_to_goal"]
        row["median_time_to_goal"] = float(reached.median()) if len(reached) else math.nan
        row["mean_readings_per_second"] = (
            float(made["readings_per_second"].mean()) if n else math.nan
        )
        for col in ("map_precision", "map_recall", "false_blocking"):
            values = made[col].dropna() if col in made.columns else pd.Series(dtype=float)
            row[f"mean_{col}"] = float(values.mean()) if len(values) else math.nan
        out.append(row)
    return pd.DataFrame(out)
