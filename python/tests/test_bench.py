"""vff.bench, vff.bench_summary and Scenario.suite: the benchmark from Python."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import pandas as pd
import pytest

import vff


def test_suite_scenarios_carry_the_suites_rules() -> None:
    barn = vff.Scenario.suite("barn")
    assert len(barn) == 150
    first = barn[0].to_dict()
    assert barn[0].name == "barn-0"
    assert first["robot"]["start"] == [-2.0, 3.0, pytest.approx(math.pi / 2)]
    assert first["target"] == {"position": [-2.0, 13.0], "tolerance": 1.0}
    assert len(first["world"]["obstacles"]) == 209
    tb3 = vff.Scenario.suite("tb3")
    assert len(tb3) >= 20
    assert tb3[0].to_dict()["world"]["map"] == "builtin:turtlebot3_world"
    gen = vff.Scenario.suite("generated:count=3,seed=5")
    assert [s.name for s in gen] == ["generated-0", "generated-1", "generated-2"]
    with pytest.raises(ValueError, match="unknown suite"):
        vff.Scenario.suite("nope")


def test_bench_rows_match_the_outcomes_the_classics_expect() -> None:
    df = vff.bench("classic", worlds="paper-fig2b,u-trap")
    assert list(df.columns) == list(vff._bench.RUN_COLUMNS)
    assert list(df["world"]) == ["paper-fig2b", "u-trap"]
    assert list(df["outcome"]) == ["reached", "stuck"]
    assert list(df["expected"]) == ["reached", "stuck"]
    reached = df.iloc[0]
    assert reached["time_to_goal"] > 0 and reached["score"] > 0
    # The map's figures: fractions, NaN where a world has no reference path.
    for col in ("map_precision", "map_recall"):
        assert all(0.0 <= x <= 1.0 for x in df[col]), df[col]
    assert all(math.isnan(x) or 0.0 <= x <= 1.0 for x in df["false_blocking"])
    assert math.isnan(df.iloc[1]["time_to_goal"]) and df.iloc[1]["score"] == 0.0


def test_a_matrix_gives_every_combination_and_the_executor_the_same_rows() -> None:
    args = dict(
        suites=["generated:count=2,seed=3"],
        matrix={"sensor.kind": ["ideal", "ring"]},
        overrides={"sim.t_max": 30},
    )
    local = vff.bench(**args)  # type: ignore[arg-type]
    assert list(local["configuration"]) == [
        "sensor.kind=ideal",
        "sensor.kind=ring",
    ] * 2
    assert list(local["world"]) == ["0", "0", "1", "1"]
    with ThreadPoolExecutor(max_workers=2) as ex:
        remote = vff.bench(executor=ex, **args)  # type: ignore[arg-type]
    pd.testing.assert_frame_equal(local, remote)


def test_bench_summary_has_wilson_intervals() -> None:
    df = pd.DataFrame(
        {
            "suite": ["barn", "barn"],
            "configuration": ["default", "default"],
            "outcome": ["reached", "collided"],
            "expected": [None, None],
            "time_to_goal": [40.0, math.nan],
            "score": [0.1, 0.0],
            "score_vmax": [0.4, 0.0],
            "readings_per_second": [1.0, 1.2],
            "map_precision": [0.5, math.nan],
            "map_recall": [0.25, 0.75],
            "false_blocking": [math.nan, math.nan],
        }
    )
    s = vff.bench_summary(df)
    row = s.iloc[0]
    assert row["runs"] == 2 and row["reached"] == 0.5
    # The map's means skip the runs without a value.
    assert row["mean_map_precision"] == 0.5 and row["mean_map_recall"] == 0.5
    assert math.isnan(row["mean_false_blocking"])
    # Rows without the map's columns (an older runs.csv) still summarise.
    old = vff.bench_summary(df.drop(columns=["map_precision", "map_recall", "false_blocking"]))
    assert math.isnan(old.iloc[0]["mean_map_recall"])
    assert row["reached_low"] == pytest.approx(0.0945, abs=1e-4)
    assert row["reached_high"] == pytest.approx(0.9055, abs=1e-4)
    assert row["median_time_to_goal"] == 40.0
    assert math.isnan(row["as_expected"])


def test_bad_benchmark_input_is_a_clear_error_before_anything_runs() -> None:
    with pytest.raises(vff.ScenarioError, match="did you mean"):
        vff.bench("classic", overrides={"controller.k3": 1})
    with pytest.raises(ValueError, match="unknown suite"):
        vff.bench("barnyard")
    with pytest.raises(ValueError, match="selects no world"):
        vff.bench("classic", worlds="no-such-world")
    with pytest.raises(TypeError):
        vff.bench("classic", matrix={"sensor.kind": "ring"})
