"""vff.sweep and vff.tune: rows, order, batching, executors, determinism."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np
import pandas as pd
import pytest
import vff

GRID = {"controller.k1": [2.0, 7.0], "controller.k2": [3.0, 5.0, 8.0]}


@pytest.fixture(scope="module")
def base() -> vff.Scenario:
    return vff.Scenario.builtin("paper-fig2b")


@pytest.fixture(scope="module")
def local(base: vff.Scenario) -> pd.DataFrame:
    return vff.sweep(base, GRID, progress=False)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return bool(a == b)


class CountingExecutor:
    """A thread pool that counts its submits and the runs each one carries."""

    def __init__(self, workers: int) -> None:
        self._pool = ThreadPoolExecutor(max_workers=workers)
        self._max_workers = workers
        self.sizes: list[int] = []

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        self.sizes.append(len(args[0]))
        return self._pool.submit(fn, *args)

    def shutdown(self) -> None:
        self._pool.shutdown()


def test_sweep_rows_equal_run_many_row_by_row(base: vff.Scenario, local: pd.DataFrame) -> None:
    combos = [(k1, k2) for k1 in GRID["controller.k1"] for k2 in GRID["controller.k2"]]
    results = vff.run_many(
        [base.with_overrides({"controller.k1": k1, "controller.k2": k2}) for k1, k2 in combos]
    )
    assert len(local) == len(combos)
    for (k1, k2), res, (_, row) in zip(combos, results, local.iterrows()):
        assert (row["controller.k1"], row["controller.k2"]) == (k1, k2)
        assert row["outcome"] == res.outcome
        assert row["outcome_time"] == res.outcome_time
        for name, value in res.metrics.items():
            assert _same(float(row[name]), float(value)), name


def test_sweep_columns_are_parameters_then_run_fields_then_metrics(
    base: vff.Scenario, local: pd.DataFrame
) -> None:
    metrics = list(vff.run(base).metrics)
    assert list(local.columns) == [
        "controller.k1",
        "controller.k2",
        "scenario",
        "repeat",
        "seed",
        "outcome",
        "outcome_time",
        *metrics,
    ]
    assert (local["scenario"] == "paper-fig2b").all()
    # The last key varies fastest.
    assert local["controller.k2"].tolist() == [3.0, 5.0, 8.0, 3.0, 5.0, 8.0]


def test_repeats_step_the_seed_and_reproduce() -> None:
    noisy = vff.Scenario.builtin("quadrant-ne").with_overrides(
        {"sensor.noise_std": 0.03, "sim.seed": 10}
    )
    df = vff.sweep(noisy, {"controller.k2": [3.0]}, repeats=3, progress=False)
    assert df["repeat"].tolist() == [0, 1, 2]
    assert df["seed"].tolist() == [10, 11, 12]
    assert df["path_length"].nunique() > 1, "different seeds give different noise"
    again = vff.run(noisy.with_overrides({"sim.seed": 11}))
    assert df.loc[1, "path_length"] == again.metrics["path_length"]


def test_sweep_over_several_scenarios_names_each(base: vff.Scenario) -> None:
    other = vff.Scenario.builtin("paper-fig2a")
    df = vff.sweep([base, other], {"controller.k2": [4.0, 6.0]}, progress=False)
    assert df["scenario"].tolist() == ["paper-fig2b"] * 2 + ["paper-fig2a"] * 2


def test_sweep_on_a_dask_local_cluster_equals_the_local_sweep(
    base: vff.Scenario, local: pd.DataFrame
) -> None:
    from dask import distributed

    cluster = distributed.LocalCluster(  # type: ignore[no-untyped-call, unused-ignore]
        processes=False, n_workers=2, threads_per_worker=1, dashboard_address=None
    )
    with cluster, distributed.Client(cluster) as client:  # type: ignore[no-untyped-call, unused-ignore]
        remote = vff.sweep(base, GRID, executor=client, progress=False)
    pd.testing.assert_frame_equal(remote, local)


def test_an_executor_receives_batches_not_one_task_per_run(
    base: vff.Scenario, local: pd.DataFrame
) -> None:
    ex = CountingExecutor(workers=1)
    try:
        rows = vff.sweep(base, GRID, executor=ex, progress=False)
        # 6 runs, 1 worker, about 4 batches per worker: batches of 2.
        assert ex.sizes == [2, 2, 2]
        ex.sizes.clear()
        vff.sweep(base, GRID, executor=ex, batch_size=4, progress=False)
        assert ex.sizes == [4, 2]
    finally:
        ex.shutdown()
    pd.testing.assert_frame_equal(rows, local)


def test_executor_tasks_take_toml_text_and_return_plain_rows(base: vff.Scenario) -> None:
    from vff._analysis import _portable, _run_toml_batch

    rows = _run_toml_batch([_portable(base)])
    assert len(rows) == 1
    assert all(isinstance(v, (str, float)) for v in rows[0].values())
    assert rows[0]["outcome"] == vff.run(base).outcome


def test_a_portable_task_finds_a_map_written_relative_to_its_file(
    tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    from vff._analysis import _portable

    maps = tmp_path / "maps"
    maps.mkdir()
    # 20 x 20 cells of 0.1 m, free but for one occupied cell.
    pixels = bytearray([254] * 400)
    pixels[10 * 20 + 15] = 0
    (maps / "m.pgm").write_bytes(b"P5\n20 20\n255\n" + bytes(pixels))
    (maps / "m.yaml").write_text("image: m.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\n")
    path = tmp_path / "s.toml"
    path.write_text(
        "[robot]\nstart = [0.5, 0.5, 0.0]\nradius = 0.1\n[target]\nposition = [1.0, 0.5]\n"
        '[sensor]\nkind = "ideal"\n[world]\nmap = "maps/m.yaml"\n'
    )
    sc = vff.Scenario.from_toml(path)
    name, text = _portable(sc)
    assert name == "s.toml"
    assert str(maps / "m.yaml") in text
    # The text runs from another working directory, with the same map.
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    again = vff.Scenario.from_toml_str(text, name=name)
    assert len(again.obstacles()) == len(sc.obstacles())
    assert vff.run(again).outcome == vff.run(sc).outcome


def test_ctrl_c_cancels_the_pending_tasks(base: vff.Scenario) -> None:
    made: list[Future[Any]] = []

    class Stalled:
        _max_workers = 1

        def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
            f: Future[Any] = Future()
            made.append(f)
            if len(made) == 1:
                # The first task "finishes" by being interrupted, as when Ctrl-C lands.
                threading.Timer(0.05, f.set_exception, (KeyboardInterrupt(),)).start()
            return f

    with pytest.raises(KeyboardInterrupt):
        vff.sweep(base, GRID, executor=Stalled(), batch_size=1, progress=False)
    assert len(made) == 6
    assert all(f.cancelled() for f in made[1:])


def test_bad_grids_are_named(base: vff.Scenario) -> None:
    with pytest.raises(TypeError, match="controller.k1"):
        vff.sweep(base, {"controller.k1": 5.0}, progress=False)  # type: ignore[dict-item]
    with pytest.raises(ValueError, match="controller.k2"):
        vff.sweep(base, {"controller.k2": []}, progress=False)
    with pytest.raises(vff.ScenarioError) as e:
        vff.sweep(base, {"controller.k3": [1.0]}, progress=False)
    assert "controller.k3" in str(e.value)
    with pytest.raises(ValueError, match="repeats"):
        vff.sweep(base, GRID, repeats=0, progress=False)
    with pytest.raises(TypeError, match="submit"):
        vff.sweep(base, GRID, executor=object(), progress=False)  # type: ignore[arg-type]


def test_numpy_values_are_accepted(base: vff.Scenario) -> None:
    df = vff.sweep(base, {"controller.k2": np.linspace(4.0, 6.0, 2)}, progress=False)
    assert df["controller.k2"].tolist() == [4.0, 6.0]


def test_progress_false_is_silent_and_true_reports(
    base: vff.Scenario, capsys: pytest.CaptureFixture[str]
) -> None:
    vff.sweep(base, {"controller.k2": [5.0]}, progress=False)
    assert capsys.readouterr().err == ""
    vff.sweep(base, {"controller.k2": [5.0]}, progress=True)
    assert "1/1" in capsys.readouterr().err


BOUNDS = {"controller.k1": (0.5, 8.0), "controller.k2": (1.0, 8.0)}


def test_tune_is_deterministic_for_a_seed(base: vff.Scenario) -> None:
    a = vff.tune(base, BOUNDS, budget=10, seed=3)
    b = vff.tune(base, BOUNDS, budget=10, seed=3)
    pd.testing.assert_frame_equal(a.table, b.table)
    assert a.best == b.best and a.best_score == b.best_score
    c = vff.tune(base, BOUNDS, budget=10, seed=4)
    assert not c.table[list(BOUNDS)].equals(a.table[list(BOUNDS)])


def test_tune_finds_parameters_within_bounds_that_reach(base: vff.Scenario) -> None:
    res = vff.tune(base, BOUNDS, objective="zigzag", budget=12, seed=0)
    assert len(res.table) <= 12
    for key, (lo, hi) in BOUNDS.items():
        assert lo <= res.best[key] <= hi
        assert res.table[key].between(lo, hi).all()
    assert res.best_score == res.table["score"].min()
    assert res.best_score < 1000.0, "the best set reaches"
    assert vff.run(res.apply(base)).outcome == "reached"
    assert set(res.table["phase"]) >= {"initial", "refine"}
    assert "best score" in repr(res) and "controller.k2" in repr(res)


def test_tune_penalises_runs_that_do_not_reach() -> None:
    trap = vff.Scenario.builtin("u-trap")
    res = vff.tune(trap, {"controller.k2": (1.0, 5.0)}, budget=3, seed=0)
    assert (res.table["reached"] == 0.0).all()
    assert (res.table["score"] > 1000.0).all()


def test_tune_over_a_list_with_a_callable_objective(base: vff.Scenario) -> None:
    scenarios = [base, vff.Scenario.builtin("paper-fig2a")]

    def slowest(rows: pd.DataFrame) -> float:
        return float(rows["outcome_time"].max())

    res = vff.tune(scenarios, {"controller.k2": (2.0, 9.0)}, objective=slowest, budget=6)
    assert res.objective == "slowest"
    assert (res.table["runs"] == 2).all()
    assert set(res.runs["scenario"]) == {"paper-fig2b", "paper-fig2a"}
    best_rows = res.runs[res.runs["controller.k2"] == res.best["controller.k2"]]
    assert res.best_score == best_rows["outcome_time"].max()


def test_tune_rejects_bad_arguments(base: vff.Scenario) -> None:
    with pytest.raises(ValueError, match="controller.k1"):
        vff.tune(base, {"controller.k1": (5.0, 1.0)})
    with pytest.raises(TypeError, match="controller.k1"):
        vff.tune(base, {"controller.k1": 5.0})  # type: ignore[dict-item]
    with pytest.raises(ValueError, match="objective"):
        vff.tune(base, BOUNDS, objective="fastest")
    with pytest.raises(ValueError, match="budget"):
        vff.tune(base, BOUNDS, budget=0)
