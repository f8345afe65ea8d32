"""Parameter sweeps and tuning on top of :func:`vff.run_many`.

:func:`sweep` runs the cartesian product of parameter lists (each applied with
:meth:`vff.Scenario.with_overrides`) and returns one table row per run. It runs locally in
batches through :func:`vff.run_many` (parallel in Rust), or on any
:class:`concurrent.futures.Executor`, in particular a ``dask.distributed.Client``: then it
submits *batches* of runs, each task receiving its scenarios as TOML text and returning
plain row dictionaries, so the tasks pickle cheaply and nothing native crosses the wire.

:func:`tune` searches parameters (by default for the smoothest path that still reaches
the target) with a seeded Latin-hypercube design followed by a coordinate search with a
shrinking step; it is deterministic for a given seed.

Units are SI throughout: metres, seconds, radians.
"""

from __future__ import annotations

import importlib
import itertools
import math
import os
import queue
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, Union, cast

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from . import RunResult, Scenario

__all__ = ["sweep", "tune", "TuneResult", "UNREACHED_PENALTY"]

#: Added (with the final distance to the target, m) to the objective of a run that does not
#: reach its target, so that any reaching parameter set beats any failing one.
UNREACHED_PENALTY = 1000.0

#: Columns every run row carries after the parameters, in this order.
_RUN_COLUMNS = ("scenario", "repeat", "seed", "outcome", "outcome_time")

#: Objective names of :func:`tune` and the metric each averages.
_OBJECTIVES = {
    "zigzag": "zigzag_index",
    "time": "time_to_goal",
    "path_ratio": "path_ratio",
}

#: Target number of batches per worker when an executor is given.
_BATCHES_PER_WORKER = 4

#: Non-terminal progress output is written at most this often, s.
_PLAIN_PROGRESS_INTERVAL = 5.0

Row = dict[str, Any]
Objective = Union[str, Callable[[pd.DataFrame], float]]


class _Submitter(Protocol):
    """What :func:`sweep` needs of an executor: ``submit`` returning a future."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Any: ...


# -------------------------------------------------------------------------------------------
# Rows and batches
# -------------------------------------------------------------------------------------------


def _result_row(res: RunResult) -> Row:
    """The outcome and every metric of one run, as plain Python values."""
    row: Row = {
        "outcome": str(res.outcome),
        "outcome_time": float(res.outcome_time),
    }
    # Every value of the Metrics TypedDict is a float.
    metrics = cast("dict[str, float]", res.metrics)
    for name, value in metrics.items():
        row[str(name)] = float(value)
    return row


def _portable(sc: Scenario) -> tuple[str, str]:
    """``(file name, TOML text)`` of a scenario for a task that may run elsewhere.

    A ROS map (``world.map``) written relative to the scenario's file is made absolute (by
    the native loader's path rule), so the text still finds it from another working
    directory (the map must be readable at the same path where the task runs). A built-in
    map (``builtin:NAME``) travels as it is.
    """
    return f"{_name(sc, 0)}.toml", sc._portable_toml()


def _run_toml_batch(payload: list[tuple[str, str]]) -> list[Row]:
    """Executor task: run scenarios given as ``(name, toml_text)`` pairs, one Rust thread.

    Returns plain row dictionaries (outcome, outcome time, metrics), never native objects,
    so the result pickles anywhere. The executor provides the parallelism.
    """
    import vff

    scenarios = [vff.Scenario.from_toml_str(text, name=name) for name, text in payload]
    return [_result_row(r) for r in vff.run_many(scenarios, threads=1)]


@dataclass(frozen=True)
class _Job:
    """One run to make: the scenario and the columns its row starts with."""

    scenario: Scenario
    meta: Row


def _plain(value: Any) -> Any:
    """A numpy scalar as the Python scalar it holds; anything else unchanged."""
    if isinstance(value, np.generic):
        return value.item()
    return value


def _values(key: str, values: Any) -> list[Any]:
    """The list of values swept for ``key``, checked."""
    if (
        isinstance(values, (str, bytes))
        or isinstance(values, Mapping)
        or not isinstance(values, Iterable)
    ):
        raise TypeError(
            f"grid[{key!r}] must be a list of values to sweep, got {type(values).__name__} "
            f"{values!r}"
        )
    out = [_plain(v) for v in values]
    if not out:
        raise ValueError(f"grid[{key!r}] is empty: give at least one value")
    return out


def _lookup(d: Mapping[str, Any], dotted: str) -> Any:
    """The value at a dotted key path of a nested mapping, or ``None``."""
    node: Any = d
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def _base_seed(sc: Scenario) -> int:
    """``sim.seed`` of a scenario (0, the default, when it does not set one)."""
    seed = _lookup(sc.to_dict(), "sim.seed")
    return int(seed) if isinstance(seed, (int, float)) and not isinstance(seed, bool) else 0


def _scenarios(base: Any, what: str) -> list[Scenario]:
    """``base`` as a non-empty list of scenarios."""
    import vff

    if isinstance(base, vff.Scenario):
        return [base]
    if isinstance(base, Iterable) and not isinstance(base, (str, bytes, Mapping)):
        items = list(base)
        if not items:
            raise ValueError(f"{what}: the list of scenarios is empty")
        for i, sc in enumerate(items):
            if not isinstance(sc, vff.Scenario):
                raise TypeError(
                    f"{what}: item {i} is a {type(sc).__name__}, expected a vff.Scenario"
                )
        return items
    raise TypeError(f"{what}: expected a vff.Scenario or a list of them, got {type(base).__name__}")


def _name(sc: Scenario, index: int) -> str:
    name = sc.name
    return str(name) if name else f"scenario-{index}"


def _check_count(name: str, value: Any, *, optional: bool = False) -> int | None:
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer >= 1, got {value!r}")
    if value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value}")
    return int(value)


# -------------------------------------------------------------------------------------------
# Progress
# -------------------------------------------------------------------------------------------


class _Progress:
    """Progress over a known number of runs on stderr.

    ``enabled=None`` (automatic): a tqdm bar when tqdm is installed and stderr is a terminal,
    a self-overwriting line on a terminal without tqdm, and otherwise a plain line at most
    every few seconds plus a final one. ``True`` always shows progress, ``False`` never.
    """

    def __init__(self, total: int, desc: str, enabled: bool | None) -> None:
        self.total = total
        self.desc = desc
        self.done = 0
        self.started = time.monotonic()
        self.last_print = self.started
        self.enabled = enabled is not False
        self.tty = bool(getattr(sys.stderr, "isatty", lambda: False)())
        self.bar: Any = None
        if self.enabled and (self.tty or enabled is True):
            try:
                tqdm = importlib.import_module("tqdm.auto").tqdm
            except ImportError:
                pass
            else:
                self.bar = tqdm(total=total, desc=desc, unit="run", file=sys.stderr)

    def update(self, n: int) -> None:
        self.done += n
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(n)
            return
        now = time.monotonic()
        if self.tty:
            sys.stderr.write(f"\r{self.desc}: {self.done}/{self.total} runs")
            sys.stderr.flush()
        elif now - self.last_print >= _PLAIN_PROGRESS_INTERVAL and self.done < self.total:
            self.last_print = now
            sys.stderr.write(f"{self.desc}: {self.done}/{self.total} runs\n")
            sys.stderr.flush()

    def close(self, ok: bool) -> None:
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.close()
            return
        elapsed = time.monotonic() - self.started
        state = "done" if ok else "stopped"
        end = f"{self.desc}: {self.done}/{self.total} runs {state} in {elapsed:.1f} s\n"
        sys.stderr.write(("\r" + end) if self.tty else end)
        sys.stderr.flush()


# -------------------------------------------------------------------------------------------
# Execution
# -------------------------------------------------------------------------------------------


def _worker_count(executor: Any) -> int:
    """How many tasks ``executor`` runs at once: a Dask client's total threads, a standard
    pool's ``max_workers``, or the CPU count."""
    nthreads = getattr(executor, "nthreads", None)
    if callable(nthreads):
        try:
            counts = nthreads()
        except Exception:  # a client that cannot reach its scheduler: fall back below
            counts = None
        if isinstance(counts, Mapping) and counts:
            return max(1, sum(int(c) for c in counts.values()))
    workers = getattr(executor, "_max_workers", None)
    if isinstance(workers, int) and workers > 0:
        return workers
    return os.cpu_count() or 1


def _batches(items: Sequence[_Job], size: int) -> list[Sequence[_Job]]:
    return [items[i : i + size] for i in range(0, len(items), size)]


def _cancel(futures: Iterable[Any]) -> None:
    for f in futures:
        try:
            f.cancel()
        except Exception:  # a future that cannot be cancelled any more: nothing to undo
            pass


def _run_local(jobs: Sequence[_Job], batch_size: int | None, progress: _Progress) -> list[Row]:
    import vff

    threads = os.cpu_count() or 1
    size = batch_size or max(2 * threads, math.ceil(len(jobs) / 20))
    rows: list[Row] = []
    for batch in _batches(jobs, size):
        results = vff.run_many([j.scenario for j in batch])
        rows.extend({**j.meta, **_result_row(r)} for j, r in zip(batch, results))
        progress.update(len(batch))
    return rows


def _run_executor(
    jobs: Sequence[_Job],
    executor: _Submitter,
    batch_size: int | None,
    progress: _Progress,
) -> list[Row]:
    size = batch_size or max(
        1, math.ceil(len(jobs) / (_BATCHES_PER_WORKER * _worker_count(executor)))
    )
    batches = _batches(jobs, size)
    payloads = [[_portable(j.scenario) for j in batch] for batch in batches]
    done: queue.Queue[int] = queue.Queue()
    futures: list[Any] = []
    try:
        for index, payload in enumerate(payloads):
            fut = executor.submit(_run_toml_batch, payload)
            futures.append(fut)
            fut.add_done_callback(lambda _f, i=index: done.put(i))
        results: list[list[Row] | None] = [None] * len(batches)
        remaining = len(batches)
        while remaining:
            try:
                index = done.get(timeout=0.2)
            except queue.Empty:
                continue  # waking up regularly keeps Ctrl-C prompt
            rows = futures[index].result()
            if not isinstance(rows, list) or len(rows) != len(batches[index]):
                raise RuntimeError(
                    f"an executor task returned {type(rows).__name__} for a batch of "
                    f"{len(batches[index])} runs; expected one row per run"
                )
            results[index] = rows
            remaining -= 1
            progress.update(len(batches[index]))
    except BaseException:
        _cancel(futures)
        raise
    out: list[Row] = []
    for batch, rows in zip(batches, results):
        assert rows is not None
        out.extend({**j.meta, **r} for j, r in zip(batch, rows))
    return out


def _execute(
    jobs: Sequence[_Job],
    executor: Executor | _Submitter | None,
    batch_size: int | None,
    progress: bool | None,
    desc: str,
) -> list[Row]:
    bar = _Progress(len(jobs), desc, progress)
    ok = False
    try:
        if executor is None:
            rows = _run_local(jobs, batch_size, bar)
        else:
            rows = _run_executor(jobs, executor, batch_size, bar)
        ok = True
        return rows
    finally:
        bar.close(ok)


def _check_executor(executor: Any) -> None:
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise TypeError(
            "executor must have a submit() method (a concurrent.futures.Executor or a "
            f"dask.distributed.Client), got {type(executor).__name__}"
        )


def _frame(rows: list[Row], params: Sequence[str]) -> pd.DataFrame:
    df = pd.DataFrame(rows)
    if df.empty:
        return pd.DataFrame(columns=[*params, *_RUN_COLUMNS])
    return df


# -------------------------------------------------------------------------------------------
# sweep
# -------------------------------------------------------------------------------------------


def sweep(
    base: Scenario | Sequence[Scenario],
    grid: Mapping[str, Iterable[Any]],
    *,
    repeats: int = 1,
    executor: Executor | _Submitter | None = None,
    batch_size: int | None = None,
    progress: bool | None = None,
) -> pd.DataFrame:
    """Run every combination of parameter values and return one row per run.

    Parameters
    ----------
    base:
        The scenario the overrides apply to, or a list of scenarios (each gets every
        combination).
    grid:
        Dotted TOML key paths to lists of values, e.g.
        ``{"controller.k1": [0.5, 1, 2], "controller.k2": [1, 3, 5]}``. The runs are the
        cartesian product, the last key varying fastest.
    repeats:
        Runs per combination. Repeat ``r`` sets ``sim.seed`` to the base seed plus ``r``
        (the base seed is the scenario's ``sim.seed``, or the swept ``sim.seed`` value), so
        sensor noise differs between repeats and every run can be reproduced.
    executor:
        ``None`` runs locally with :func:`vff.run_many` in batches. Otherwise any object
        with ``submit`` (a :class:`concurrent.futures.Executor`, a
        ``dask.distributed.Client``): batches are submitted as tasks that receive the
        scenarios as TOML text and return plain rows.
    batch_size:
        Runs per batch. Default: about four batches per executor worker; locally, batches
        of at least twice the CPU count (at most ~20 batches).
    progress:
        ``None``: a progress bar on a terminal (tqdm if installed), a plain line otherwise;
        ``False``: silent; ``True``: always.

    Returns
    -------
    pandas.DataFrame
        One row per run, in input order: the parameter columns (named by their dotted
        keys), ``scenario`` (its name), ``repeat``, ``seed``, ``outcome``
        (``"reached"``, ``"collided"``, ``"timeout"`` or ``"stuck"``), ``outcome_time`` (s)
        and every metric of :attr:`vff.RunResult.metrics`.

    Ctrl-C stops the sweep and cancels the tasks not yet started.
    """
    scenarios = _scenarios(base, "sweep")
    if not isinstance(grid, Mapping):
        raise TypeError(
            f"grid must be a dict of dotted keys to lists of values, got {type(grid).__name__}"
        )
    reps = _check_count("repeats", repeats)
    assert reps is not None
    size = _check_count("batch_size", batch_size, optional=True)
    _check_executor(executor)
    keys = list(grid)
    for k in keys:
        if not isinstance(k, str) or not k:
            raise TypeError(f"grid keys must be dotted key paths (str), got {k!r}")
    value_lists = [_values(k, grid[k]) for k in keys]
    jobs: list[_Job] = []
    for index, sc in enumerate(scenarios):
        name = _name(sc, index)
        seed0 = _base_seed(sc)
        for combo in itertools.product(*value_lists):
            overrides = dict(zip(keys, combo))
            swept = overrides.get("sim.seed")
            start = int(swept) if swept is not None else seed0
            for r in range(reps):
                seed = start + r
                sc_run = sc.with_overrides({**overrides, "sim.seed": seed})
                meta: Row = {**overrides, "scenario": name, "repeat": r, "seed": seed}
                jobs.append(_Job(sc_run, meta))
    rows = _execute(jobs, executor, size, progress, "vff.sweep")
    return _frame(rows, keys)


# -------------------------------------------------------------------------------------------
# tune
# -------------------------------------------------------------------------------------------


@dataclass
class TuneResult:
    """What :func:`tune` found.

    Attributes
    ----------
    best:
        The best parameter set found (dotted key -> value).
    best_score:
        Its objective value (lower is better).
    table:
        Every parameter set tried: ``evaluation``, ``phase`` (``"base"``, ``"initial"`` or
        ``"refine"``), the parameters, ``score``, ``reached`` (fraction of its runs that
        reached the target), ``runs`` and, for a named objective, the mean of its metric.
    runs:
        Every run made, one row each as in :func:`sweep`, with its ``evaluation`` number.
    objective:
        The objective's name (``"zigzag"``, ``"time"``, ``"path_ratio"`` or the
        callable's name).
    """

    best: dict[str, float]
    best_score: float
    table: pd.DataFrame
    runs: pd.DataFrame = field(repr=False)
    objective: str

    def apply(self, scenario: Scenario) -> Scenario:
        """``scenario`` with the best parameters applied."""
        return scenario.with_overrides(dict(self.best))

    def __repr__(self) -> str:
        n = len(self.table)
        scen = self.runs["scenario"].nunique() if "scenario" in self.runs else 0
        lines = [
            f"TuneResult(objective={self.objective!r}, {n} parameter sets tried over "
            f"{scen} scenario(s), best score {self.best_score:.6g})"
        ]
        width = max((len(k) for k in self.best), default=0)
        for k, v in self.best.items():
            lines.append(f"  {k:<{width}} = {v:.6g}")
        return "\n".join(lines)


def _score_named(rows: pd.DataFrame, metric: str) -> float:
    """Mean of ``metric`` over the runs; an unreached run (or one without the metric)
    counts as :data:`UNREACHED_PENALTY` plus its final distance (m)."""
    values = rows[metric].to_numpy(dtype=float)
    reached = (rows["outcome"] == "reached").to_numpy()
    final = rows["final_distance"].to_numpy(dtype=float) if "final_distance" in rows else 0.0
    final = np.nan_to_num(final, nan=0.0, posinf=0.0)
    ok = reached & np.isfinite(values)
    per_run = np.where(ok, values, UNREACHED_PENALTY + final)
    return float(np.mean(per_run))


def _check_bounds(bounds: Any) -> dict[str, tuple[float, float, bool]]:
    if not isinstance(bounds, Mapping) or not bounds:
        raise TypeError(
            "bounds must be a non-empty dict of dotted keys to (low, high), e.g. "
            '{"controller.k1": (0.2, 5.0)}'
        )
    out: dict[str, tuple[float, float, bool]] = {}
    for key, b in bounds.items():
        if not isinstance(key, str) or not key:
            raise TypeError(f"bounds keys must be dotted key paths (str), got {key!r}")
        if isinstance(b, (str, bytes)) or not isinstance(b, Sequence) or len(b) != 2:
            raise TypeError(f"bounds[{key!r}] must be a (low, high) pair, got {b!r}")
        lo, hi = (_plain(v) for v in b)
        for v in (lo, hi):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise TypeError(f"bounds[{key!r}] = {b!r}: expected two numbers")
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
            raise ValueError(
                f"bounds[{key!r}] = ({lo}, {hi}): expected finite numbers with low <= high"
            )
        integer = isinstance(lo, int) and isinstance(hi, int)
        out[key] = (float(lo), float(hi), integer)
    return out


def _objective_fn(objective: Objective) -> tuple[str, Callable[[pd.DataFrame], float], str | None]:
    if isinstance(objective, str):
        if objective not in _OBJECTIVES:
            raise ValueError(
                f"objective = {objective!r}: expected one of "
                f"{', '.join(repr(k) for k in _OBJECTIVES)} or a callable(rows) -> float"
            )
        metric = _OBJECTIVES[objective]
        return objective, lambda rows: _score_named(rows, metric), metric
    if callable(objective):
        name = getattr(objective, "__name__", type(objective).__name__)
        return str(name), objective, None
    raise TypeError(
        f"objective must be a name or a callable(rows DataFrame) -> float, got "
        f"{type(objective).__name__}"
    )


def tune(
    base_or_list: Scenario | Sequence[Scenario],
    bounds: Mapping[str, tuple[float, float]],
    objective: Objective = "zigzag",
    *,
    budget: int = 40,
    seed: int = 0,
    repeats: int = 1,
    executor: Executor | _Submitter | None = None,
    batch_size: int | None = None,
    progress: bool | None = False,
) -> TuneResult:
    """Search parameters for the best objective over a set of scenarios.

    This answers the seed's open question ("a rough weightage will be estimated from the
    model"): e.g. search ``controller.k1``, ``controller.k2`` and
    ``schedule.extrapolated_weight`` for the smoothest path that still reaches the target.

    Parameters
    ----------
    base_or_list:
        One scenario or a list of them; every parameter set is run on all of them.
    bounds:
        Dotted key -> ``(low, high)``. Two ints make an integer parameter.
    objective:
        Lower is better. ``"zigzag"``: the mean zigzag index (turn-rate sign reversals
        per metre, 1/m); ``"time"``: the mean time to goal (s); ``"path_ratio"``: the mean
        path ratio. For each, a run that does not reach its target counts as
        :data:`UNREACHED_PENALTY` plus its final distance (m), so reaching comes first.
        Or a callable taking the runs of one parameter set (a DataFrame as from
        :func:`sweep`) and returning a float (NaN counts as infinitely bad).
    budget:
        Parameter sets to try in all (each costs ``len(scenarios) * repeats`` runs).
    seed:
        Seed of the search; the same seed gives the same search and result.
    repeats, executor, batch_size, progress:
        As in :func:`sweep` (progress is off by default).

    Method: the base scenario's own values (when it sets them and they lie within the
    bounds), then a seeded Latin-hypercube design of about half the budget, then a
    coordinate search about the best point: each round tries one step up and down along
    every parameter (run as one parallel batch), moves to the best improvement, and halves
    the step when nothing improves.
    """
    scenarios = _scenarios(base_or_list, "tune")
    spec = _check_bounds(bounds)
    evals_budget = _check_count("budget", budget)
    assert evals_budget is not None
    reps = _check_count("repeats", repeats)
    assert reps is not None
    size = _check_count("batch_size", batch_size, optional=True)
    _check_executor(executor)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an integer, got {seed!r}")
    obj_name, score_fn, metric = _objective_fn(objective)
    keys = list(spec)
    lo = np.array([spec[k][0] for k in keys])
    hi = np.array([spec[k][1] for k in keys])
    integer = np.array([spec[k][2] for k in keys])
    rng = np.random.default_rng(int(seed))

    def snap(x: np.ndarray) -> np.ndarray:
        y = np.clip(x, lo, hi)
        snapped: np.ndarray = np.where(integer, np.round(y), y)
        return snapped

    def params_of(x: np.ndarray) -> dict[str, float]:
        return {
            k: (int(v) if is_int else float(v))
            for k, v, is_int in zip(keys, x.tolist(), integer.tolist())
        }

    seen: dict[tuple[float, ...], float] = {}
    table_rows: list[Row] = []
    run_frames: list[pd.DataFrame] = []
    best_x: np.ndarray | None = None
    best_score = math.inf

    def evaluate(points: list[np.ndarray], phase: str) -> list[float]:
        nonlocal best_x, best_score
        fresh: list[np.ndarray] = []
        for p in points:
            key = tuple(np.round(p, 12).tolist())
            if key not in seen and not any(np.array_equal(p, q) for q in fresh):
                fresh.append(p)
        room = evals_budget - len(table_rows)
        fresh = fresh[: max(room, 0)]
        if not fresh:
            return []
        first = len(table_rows)
        jobs: list[_Job] = []
        for offset, p in enumerate(fresh):
            params = params_of(p)
            for index, sc in enumerate(scenarios):
                name = _name(sc, index)
                seed0 = _base_seed(sc)
                for r in range(reps):
                    meta: Row = {
                        "evaluation": first + offset,
                        **params,
                        "scenario": name,
                        "repeat": r,
                        "seed": seed0 + r,
                    }
                    jobs.append(_Job(sc.with_overrides({**params, "sim.seed": seed0 + r}), meta))
        runs = pd.DataFrame(_execute(jobs, executor, size, progress, "vff.tune"))
        run_frames.append(runs)
        scores: list[float] = []
        for offset, p in enumerate(fresh):
            ev = first + offset
            mine = runs[runs["evaluation"] == ev].reset_index(drop=True)
            raw = score_fn(mine)
            try:
                s = float(raw)
            except (TypeError, ValueError) as e:
                raise TypeError(
                    f"the objective returned {type(raw).__name__} {raw!r}; expected a float"
                ) from e
            if math.isnan(s):
                s = math.inf
            row: Row = {"evaluation": ev, "phase": phase, **params_of(p), "score": s}
            row["reached"] = float((mine["outcome"] == "reached").mean())
            row["runs"] = len(mine)
            if metric is not None:
                row[metric] = float(mine[metric].mean())
            table_rows.append(row)
            seen[tuple(np.round(p, 12).tolist())] = s
            scores.append(s)
            if s < best_score:
                best_score, best_x = s, p.copy()
        return scores

    # 1. The base scenario's own values, when it sets every key within the bounds.
    base_vals = [_lookup(scenarios[0].to_dict(), k) for k in keys]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in base_vals):
        x0 = np.array(base_vals, dtype=float)
        if np.all((x0 >= lo) & (x0 <= hi)):
            evaluate([snap(x0)], "base")

    # 2. A Latin-hypercube design over about half the budget.
    d = len(keys)
    n_init = max(1, min(evals_budget - len(table_rows), max(d + 1, evals_budget // 2)))
    strata = np.stack([rng.permutation(n_init) for _ in range(d)], axis=1)
    u = (strata + rng.random((n_init, d))) / n_init
    evaluate([snap(lo + ui * (hi - lo)) for ui in u], "initial")

    # 3. Coordinate search with a shrinking step.
    span = hi - lo
    step = 0.25 * span
    min_step = 1e-3 * span
    while len(table_rows) < evals_budget and best_x is not None:
        active = (step > min_step) & (span > 0)
        if integer.any():
            active &= ~integer | (step >= 0.5)
        if not active.any():
            break
        candidates: list[np.ndarray] = []
        for j in np.flatnonzero(active):
            for sign in (1.0, -1.0):
                c = best_x.copy()
                c[j] = best_x[j] + sign * (max(step[j], 1.0) if integer[j] else step[j])
                c = snap(c)
                if not np.array_equal(c, best_x) and tuple(np.round(c, 12).tolist()) not in seen:
                    candidates.append(c)
        before = best_score
        if candidates:
            evaluate(candidates, "refine")
        if not best_score < before:
            step = step * 0.5

    assert best_x is not None
    table = pd.DataFrame(table_rows)
    runs = pd.concat(run_frames, ignore_index=True) if run_frames else pd.DataFrame()
    return TuneResult(
        best=params_of(best_x),
        best_score=best_score,
        table=table,
        runs=runs,
        objective=obj_name,
    )
