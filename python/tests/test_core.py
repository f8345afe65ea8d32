"""The core Python API: scenarios, runs, results, errors, parallel runs, recording."""

from __future__ import annotations

import _thread
import math
import pickle
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import vff

TRAJECTORY = ("t", "x", "y", "theta", "v", "omega", "clearance")
READING_COLUMNS = ["t", "angle", "bearing", "range", "fresh", "x", "y", "theta"]

#: A target inside a circular obstacle.
TARGET_IN_OBSTACLE = """
[target]
position = [2.0, 0.0]

[[world.obstacles]]
kind = "circle"
center = [2.0, 0.0]
radius = 0.3
"""


#: A post at (2, 1.5) beside the path from (0, 0) to (4, 0), on a grid spanning y in
#: [-1, 3] (so a grid upside down would put the post at y = 0.5).
POST_ABOVE_THE_PATH = """
[robot]
start = [0.0, 0.0, 0.0]

[target]
position = [4.0, 0.0]

[sensor]
kind = "ideal"

[grid]
origin = [-1.0, -1.0]
width = 60
height = 40

[[world.obstacles]]
kind = "circle"
center = [2.0, 1.5]
radius = 0.3
"""


@pytest.fixture(scope="module")
def fig2b() -> vff.Scenario:
    return vff.Scenario.builtin("paper-fig2b")


@pytest.fixture(scope="module")
def fig2b_result(fig2b: vff.Scenario) -> vff.RunResult:
    return vff.run(fig2b)


def same_run(a: vff.RunResult, b: vff.RunResult) -> bool:
    """Bit-identical trajectories, readings, grids and metrics."""
    return (
        a.outcome == b.outcome
        and all(np.array_equal(getattr(a, c), getattr(b, c)) for c in TRAJECTORY)
        and a.readings.equals(b.readings)
        and np.array_equal(a.grid, b.grid)
        and same_metrics(a.metrics, b.metrics)
    )


def same_metrics(a: dict[str, float], b: dict[str, float]) -> bool:
    """Equal metrics, NaN (undefined, e.g. time_to_goal of a stuck run) equal to NaN."""
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])) for k in a
    )


def long_run(t_max: float) -> vff.Scenario:
    """The U trap with stuck detection off: it runs until `t_max` (about 0.1 ms per s)."""
    return vff.Scenario.builtin("u-trap").with_overrides(
        {"sim.stuck_time": 1e9, "sim.t_max": t_max}
    )


# --- results: shapes and dtypes ---------------------------------------------------------


def test_trajectory_arrays_are_float64_vectors_of_one_length(fig2b_result: vff.RunResult) -> None:
    n = len(fig2b_result.t)
    assert n > 10
    for name in TRAJECTORY:
        a = getattr(fig2b_result, name)
        assert isinstance(a, np.ndarray), name
        assert a.dtype == np.float64, name
        assert a.shape == (n,), name
    assert np.all(np.diff(fig2b_result.t) > 0)


def test_readings_frame_has_its_columns_and_dtypes(fig2b_result: vff.RunResult) -> None:
    r = fig2b_result.readings
    assert isinstance(r, pd.DataFrame)
    assert list(r.columns) == READING_COLUMNS
    assert len(r) == fig2b_result.metrics["readings"]
    for c in READING_COLUMNS:
        assert r[c].dtype == (np.bool_ if c == "fresh" else np.float64), c
    assert r["fresh"].all()
    # No echo is NaN; echoes are positive ranges.
    echoes = r["range"].dropna()
    assert 0 < len(echoes) < len(r)
    assert (echoes > 0).all()


def test_grid_is_uint8_height_by_width_with_its_extent(fig2b_result: vff.RunResult) -> None:
    g = fig2b_result.grid
    assert g.dtype == np.uint8 and g.ndim == 2
    xmin, xmax, ymin, ymax = fig2b_result.grid_extent
    height, width = g.shape
    # Square cells: the extent's aspect equals the shape's.
    assert (xmax - xmin) / width == pytest.approx((ymax - ymin) / height)
    assert g.max() > 0


def test_grid_row_zero_is_the_lowest_y() -> None:
    # One post above the straight path, off the grid's centre line: only its cells fill.
    sc = vff.Scenario.from_toml_str(POST_ABOVE_THE_PATH)
    res = vff.run(sc)
    g = res.grid
    xmin, xmax, ymin, ymax = res.grid_extent
    assert (xmin, ymin) == (-1.0, -1.0) and g.shape == (40, 60)
    rows, cols = np.nonzero(g)
    assert len(rows) > 0
    cell = (xmax - xmin) / g.shape[1]
    x = xmin + (cols + 0.5) * cell
    y = ymin + (rows + 0.5) * cell
    assert np.all(np.hypot(x - 2.0, y - 1.5) < 0.5)


#: The turret sonar's box run with the Bayesian grid, and a prior other than the default
#: (so "the prior's probability" is not a value the test could get by accident).
BAYES = {"grid.update": "bayes", "grid.prior": 0.3}


@pytest.fixture(scope="module")
def bayes_result() -> vff.RunResult:
    return vff.run(vff.Scenario.builtin("rotating").with_overrides(BAYES))


def test_a_bayes_grid_gives_its_logodds_probability_and_unknown_cells(
    bayes_result: vff.RunResult,
) -> None:
    g = bayes_result.grid
    logodds = bayes_result.grid_logodds
    p = bayes_result.grid_probability
    unknown = bayes_result.grid_unknown
    assert logodds is not None and p is not None and unknown is not None
    assert isinstance(logodds, np.ndarray) and logodds.dtype == np.float32
    assert isinstance(p, np.ndarray) and p.dtype == np.float64
    assert isinstance(unknown, np.ndarray) and unknown.dtype == np.bool_
    assert logodds.shape == p.shape == unknown.shape == g.shape
    # The robot saw part of the world: some cells unknown, some not.
    assert unknown.any() and not unknown.all()
    # An unknown cell reads CV 0 like a free one, holds the prior's log-odds exactly and the
    # prior's probability.
    assert (g[unknown] == 0).all()
    prior_logodds = np.float32(np.log(0.3 / 0.7))
    assert (logodds[unknown] == prior_logodds).all()
    assert (logodds[~unknown] != prior_logodds).all()
    np.testing.assert_allclose(p[unknown], 0.3, rtol=0, atol=1e-7)
    np.testing.assert_allclose(
        p, 1.0 / (1.0 + np.exp(-logodds.astype(np.float64))), rtol=0, atol=1e-15
    )
    assert ((p >= 0.0) & (p <= 1.0)).all()
    # The box is in the map: its cells read a CV and are more likely occupied than not;
    # cells read free (seen, CV 0, below the prior) exist too.
    assert (g > 0).any() and (p[g > 0] > 0.5).all()
    assert ((g == 0) & ~unknown & (p < 0.3)).any()


def test_the_evidence_arrays_are_oriented_as_the_grid() -> None:
    # The post above the path, seen by the turret sonar: its likely-occupied cells lie at
    # the post (upside down they would lie about y = 0.5), its unknown cells read CV 0.
    sc = vff.Scenario.from_toml_str(POST_ABOVE_THE_PATH).with_overrides(
        {"grid.update": "bayes", "sensor.kind": "rotating"}
    )
    res = vff.run(sc)
    p, unknown = res.grid_probability, res.grid_unknown
    assert p is not None and unknown is not None
    assert p.shape == unknown.shape == res.grid.shape == (40, 60)
    xmin, xmax, ymin, ymax = res.grid_extent
    cell = (xmax - xmin) / p.shape[1]
    rows, cols = np.nonzero(p > 0.5)
    assert len(rows) > 0
    x = xmin + (cols + 0.5) * cell
    y = ymin + (rows + 0.5) * cell
    assert np.all(np.hypot(x - 2.0, y - 1.5) < 0.5)
    # A CV above 0 is a cell more likely occupied than not (CV = round(occupied_cv * L /
    # logodds_max) for L > 0, so a barely likely one may still read 0).
    assert (res.grid > 0).any() and (p[res.grid > 0] > 0.5).all()
    assert (res.grid[unknown] == 0).all()


def test_the_evidence_arrays_are_copies(bayes_result: vff.RunResult) -> None:
    a = bayes_result.grid_logodds
    assert a is not None
    a[:] = 99.0
    b = bayes_result.grid_logodds
    assert b is not None and not (b == 99.0).any()


def test_grids_without_evidence_give_none(fig2b_result: vff.RunResult) -> None:
    # The cone update (the turret's default) and the axis update (the ideal sensor's)
    # cannot tell unknown from free.
    cone = vff.run(vff.Scenario.builtin("rotating").with_overrides({"grid.update": "cone"}))
    for res in (cone, fig2b_result):
        assert res.grid_logodds is None
        assert res.grid_probability is None
        assert res.grid_unknown is None
        assert res.grid.shape[0] > 0


def test_metrics_and_stats_are_plain_dicts(fig2b_result: vff.RunResult) -> None:
    m = fig2b_result.metrics
    assert {"time_to_goal", "path_ratio", "min_clearance", "zigzag_index"} <= set(m)
    assert all(isinstance(v, float) for v in m.values())
    s = fig2b_result.stats
    assert set(s) == {"nfev", "naccept", "nreject"}
    assert all(isinstance(v, int) for v in s.values()) and s["nfev"] > 0


def test_to_pandas_holds_the_trajectory(fig2b_result: vff.RunResult) -> None:
    df = fig2b_result.to_pandas()
    assert list(df.columns) == list(TRAJECTORY)
    for c in TRAJECTORY:
        assert np.array_equal(df[c].to_numpy(), getattr(fig2b_result, c))


def test_arrays_are_copies(fig2b_result: vff.RunResult) -> None:
    x = fig2b_result.x
    x[:] = 99.0
    assert not np.array_equal(fig2b_result.x, x)


def test_outcome_is_named_and_timed(fig2b_result: vff.RunResult) -> None:
    assert fig2b_result.outcome == "reached"
    assert fig2b_result.outcome_time == fig2b_result.metrics["time_to_goal"]
    assert vff.run(vff.Scenario.builtin("u-trap")).outcome == "stuck"
    timeout = vff.Scenario.builtin("paper-fig2b").with_overrides({"sim.t_max": 1.0})
    assert vff.run(timeout).outcome == "timeout"


def test_result_knows_its_scenario(fig2b: vff.Scenario, fig2b_result: vff.RunResult) -> None:
    assert fig2b_result.scenario == fig2b
    assert fig2b_result.scenario.name == "paper-fig2b"


# --- dense output -----------------------------------------------------------------------


def test_sample_at_the_sample_times_gives_the_trajectory(fig2b_result: vff.RunResult) -> None:
    poses = fig2b_result.sample(fig2b_result.t)
    assert poses.shape == (len(fig2b_result.t), 3) and poses.dtype == np.float64
    np.testing.assert_allclose(poses[:, 0], fig2b_result.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(poses[:, 1], fig2b_result.y, rtol=0, atol=1e-12)
    dtheta = np.angle(np.exp(1j * (poses[:, 2] - fig2b_result.theta)))
    np.testing.assert_allclose(dtheta, 0.0, atol=1e-12)


def test_sample_outside_the_run_is_nan(fig2b_result: vff.RunResult) -> None:
    poses = fig2b_result.sample([-1.0, 1e6, float(fig2b_result.t[1])])
    assert np.isnan(poses[:2]).all()
    assert np.isfinite(poses[2]).all()


# --- scenarios: round trips, overrides --------------------------------------------------


def test_list_scenarios_names_every_builtin() -> None:
    names = vff.list_scenarios()
    assert "paper-fig2b" in names and "quadrant-ne" in names
    for n in names:
        assert vff.Scenario.builtin(n).name == n


def test_dict_round_trip_gives_an_equal_scenario(fig2b: vff.Scenario) -> None:
    d = fig2b.to_dict()
    assert d["target"]["position"] == [-1.0, 1.0]
    assert vff.Scenario.from_dict(d) == fig2b


def test_toml_round_trip_gives_an_equal_scenario(fig2b: vff.Scenario) -> None:
    assert vff.Scenario.from_toml_str(fig2b.to_toml()) == fig2b


def test_from_toml_reads_a_file(tmp_path: Path, fig2b: vff.Scenario) -> None:
    p = tmp_path / "mine.toml"
    p.write_text(fig2b.to_toml())
    sc = vff.Scenario.from_toml(p)
    assert sc == fig2b and sc.file == str(p)
    assert vff.Scenario.from_toml(str(p)) == fig2b


def test_scenario_pickles(fig2b: vff.Scenario) -> None:
    back = pickle.loads(pickle.dumps(fig2b.with_overrides({"controller.k1": 3.0})))
    assert back.to_dict()["controller"]["k1"] == 3.0
    assert back.name == "paper-fig2b"


def test_overrides_return_a_new_scenario_and_change_the_run(fig2b: vff.Scenario) -> None:
    # At k1 = 0.2, v = k1 |R| is below v_max, so k1 sets the speed.
    slow = fig2b.with_overrides({"controller.k1": 0.2})
    assert slow.to_dict()["controller"]["k1"] == 0.2
    assert fig2b.to_dict()["controller"]["k1"] == 7.0
    a, b = vff.run(fig2b), vff.run(slow)
    assert not np.array_equal(a.x, b.x)


def test_overrides_take_python_values_of_every_toml_type(fig2b: vff.Scenario) -> None:
    sc = fig2b.with_overrides(
        {
            "controller.k1": 5,  # int for a number key
            "controller.turn_slowdown": True,
            "sim.mode": "continuous",
            "robot.start": (0.0, 0.0, np.float64(0.5)),
            "sim.seed": np.int64(3),
            "target.position": np.array([-1.0, 1.2]),
        }
    )
    d = sc.to_dict()
    assert d["controller"]["k1"] == 5
    assert d["controller"]["turn_slowdown"] is True
    assert d["sim"]["mode"] == "continuous" and d["sim"]["seed"] == 3
    assert d["robot"]["start"] == [0.0, 0.0, 0.5]
    assert d["target"]["position"] == [-1.0, 1.2]
    assert vff.run(sc).outcome == "reached"


def test_self_referential_and_deeply_nested_values_raise_instead_of_crashing(
    fig2b: vff.Scenario,
) -> None:
    # Each of these overflowed the native stack (a segfault) before the depth limit and
    # the cycle check.
    loop: list[object] = [1.0]
    loop.append(loop)
    table: dict[str, object] = {}
    table["self"] = table
    deep: list[object] = [0.0]
    for _ in range(10_000):
        deep = [deep]
    deep_dict: dict[str, object] = {}
    for _ in range(10_000):
        deep_dict = {"a": deep_dict}
    for value, where in [
        (loop, "target.position[1]"),
        (table, "target.position.self"),
        (deep, "target.position"),
        (deep_dict, "target.position"),
    ]:
        with pytest.raises(ValueError, match="contains itself|nested more than") as e:
            fig2b.with_overrides({"target.position": value})
        assert where in str(e.value)
        with pytest.raises(ValueError, match="contains itself|nested more than"):
            vff.Scenario.from_dict({"target": {"position": value}})
    with pytest.raises(ValueError, match="contains itself"):
        vff.Scenario.from_dict(table)


def test_hostile_scenario_files_raise_placed_errors(tmp_path: Path) -> None:
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes(b"[target]\nposition = [1, 0]\n# caf\xe9\n")
    with pytest.raises(vff.ScenarioError) as e:
        vff.Scenario.from_toml(latin1)
    assert (e.value.line, e.value.column) == (3, 6)
    assert "invalid byte 0xe9" in e.value.message
    if Path("/dev/zero").exists():
        with pytest.raises(vff.ScenarioError, match="larger than 67108864 bytes"):
            vff.Scenario.from_toml("/dev/zero")
    with pytest.raises(IsADirectoryError):
        vff.Scenario.from_toml(tmp_path)
    with pytest.raises(ValueError, match="null byte"):
        vff.Scenario.from_toml("bad\0name.toml")


def test_a_polygon_of_a_million_points_converts_in_near_linear_time() -> None:
    # Error positions were recomputed from the start of the TOML text for every value:
    # over 10 minutes for this dict. A million-point ring, all on one line of TOML.
    import time

    n = 1_000_000
    angles = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([20 + np.cos(angles), 20 + np.sin(angles)]).tolist()
    d = {
        "target": {"position": [1.0, 0.0]},
        "world": {"obstacles": [{"kind": "polygon", "points": ring}]},
    }
    start = time.perf_counter()
    sc = vff.Scenario.from_dict(d)
    took = time.perf_counter() - start
    assert len(sc.to_dict()["world"]["obstacles"][0]["points"]) == n
    assert took < 60, f"from_dict of a million points took {took:.1f} s"


def test_a_mistyped_key_names_its_path_and_suggests_the_fix(fig2b: vff.Scenario) -> None:
    with pytest.raises(vff.ScenarioError) as e:
        fig2b.with_overrides({"controller.k3": 1.0})
    assert e.value.key == "controller.k3"
    assert "did you mean `k2`?" in e.value.message
    assert isinstance(e.value, vff.VffError)


def test_a_scenario_error_pickles_with_its_fields(fig2b: vff.Scenario) -> None:
    # Errors raised in worker processes (a Dask sweep) travel back pickled.
    with pytest.raises(vff.ScenarioError) as e:
        fig2b.with_overrides({"controller.k3": 1.0})
    back = pickle.loads(pickle.dumps(e.value))
    assert type(back) is vff.ScenarioError
    assert (back.key, back.message) == (e.value.key, e.value.message)


def test_a_bad_value_in_a_file_carries_line_and_column() -> None:
    text = "[target]\nposition = [1.0, 1.0]\n\n[controller]\nk1 = -3\n"
    with pytest.raises(vff.ScenarioError) as e:
        vff.Scenario.from_toml_str(text, name="mine.toml")
    err = e.value
    assert (err.file, err.line, err.column) == ("mine.toml", 5, 6)
    assert err.key == "controller.k1" and err.value == "-3"
    assert "expected" in err.message
    assert str(err).startswith("mine.toml:5:6: controller.k1 = -3")


def test_a_bad_override_value_is_located_at_the_override(fig2b: vff.Scenario) -> None:
    with pytest.raises(vff.ScenarioError) as e:
        fig2b.with_overrides({"sim.t_max": -1.0})
    assert e.value.key == "sim.t_max" and e.value.file == "--set" and e.value.line == 1


def test_a_wrong_value_type_is_a_scenario_error(fig2b: vff.Scenario) -> None:
    with pytest.raises(vff.ScenarioError) as e:
        fig2b.with_overrides({"controller.k1": "fast"})
    assert e.value.key == "controller.k1"


def test_a_missing_file_raises_file_not_found_naming_it(tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    with pytest.raises(FileNotFoundError) as e:
        vff.Scenario.from_toml(missing)
    assert e.value.filename == str(missing)
    assert str(missing) in str(e.value)


def test_an_unknown_builtin_is_a_value_error_listing_the_builtins() -> None:
    with pytest.raises(ValueError, match="paper-fig2b"):
        vff.Scenario.builtin("paper-fig9")


def test_a_target_inside_an_obstacle_is_a_scenario_error() -> None:
    with pytest.raises(vff.ScenarioError) as e:
        vff.Scenario.from_toml_str(TARGET_IN_OBSTACLE)
    assert e.value.key == "target.position"
    assert "inside an obstacle" in e.value.message


def test_wrong_argument_types_raise_type_error(fig2b: vff.Scenario) -> None:
    with pytest.raises(TypeError):
        vff.run(42)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        vff.Scenario.from_dict([1, 2])  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        fig2b.with_overrides({"controller.k1": None})  # type: ignore[dict-item]
    with pytest.raises(TypeError):
        vff.run_many([fig2b, "paper-fig2b"])  # type: ignore[list-item]


def test_bad_thread_counts_raise_value_error(fig2b: vff.Scenario) -> None:
    with pytest.raises(ValueError):
        vff.run_many([fig2b], threads=0)


# --- run_many ---------------------------------------------------------------------------


def test_run_many_equals_serial_runs_in_input_order() -> None:
    names = ["quadrant-ne", "paper-fig2b", "u-trap", "quadrant-sw", "narrow-gap", "paper-fig1"]
    scenarios = [vff.Scenario.builtin(n) for n in names]
    parallel = vff.run_many(scenarios)
    assert [r.scenario.name for r in parallel] == names
    for sc, res in zip(scenarios, parallel):
        assert same_run(res, vff.run(sc)), sc.name


def test_run_many_on_two_threads_matches_one_thread() -> None:
    scenarios = [
        vff.Scenario.builtin("quadrant-ne").with_overrides({"sim.seed": s}) for s in range(6)
    ]
    two = vff.run_many(scenarios, threads=2)
    one = vff.run_many(scenarios, threads=1)
    assert len(two) == 6
    assert all(same_run(a, b) for a, b in zip(two, one))


def test_run_many_of_nothing_is_an_empty_list() -> None:
    assert vff.run_many([]) == []


def test_run_many_accepts_any_iterable(fig2b: vff.Scenario) -> None:
    assert [r.outcome for r in vff.run_many(iter([fig2b, fig2b]))] == ["reached", "reached"]


# --- Ctrl-C -------------------------------------------------------------------------------


def interrupt_after(seconds: float) -> threading.Timer:
    timer = threading.Timer(seconds, _thread.interrupt_main)
    timer.start()
    return timer


def test_ctrl_c_interrupts_a_long_run_promptly() -> None:
    sc = long_run(20_000.0)  # about 2 s uninterrupted
    timer = interrupt_after(0.1)
    start = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        vff.run(sc)
    timer.join()
    assert time.perf_counter() - start < 1.0


def test_ctrl_c_interrupts_run_many_promptly() -> None:
    scenarios = [long_run(5_000.0)] * 8  # about 2 s on two threads
    timer = interrupt_after(0.1)
    start = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        vff.run_many(scenarios, threads=2)
    timer.join()
    assert time.perf_counter() - start < 1.0


# --- recording --------------------------------------------------------------------------


def test_record_writes_an_mcap_log_whose_poses_are_the_trajectory(
    tmp_path: Path, fig2b: vff.Scenario
) -> None:
    reader_mod = pytest.importorskip("mcap.reader")
    decoder_mod = pytest.importorskip("mcap_protobuf.decoder")

    path = tmp_path / "run.mcap"
    res = vff.run(fig2b, record=path)
    assert path.stat().st_size > 0
    assert same_run(res, vff.run(fig2b)), "recording must not change the run"
    poses = []
    topics = set()
    with path.open("rb") as f:
        reader = reader_mod.make_reader(f, decoder_factories=[decoder_mod.DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            topics.add(channel.topic)
            assert channel.message_encoding == "protobuf"
            if channel.topic == "/robot/pose":
                assert schema is not None and schema.name == "foxglove.PoseInFrame"
                poses.append((message.log_time, decoded))
    assert {"/tf", "/robot/pose", "/grid", "/sonar", "/events"} <= topics
    assert len(poses) == len(res.t)
    i = len(poses) // 2
    log_time, msg = poses[i]
    assert log_time == round(res.t[i] * 1e9)
    p, q = msg.pose.position, msg.pose.orientation
    assert (p.x, p.y) == (res.x[i], res.y[i])
    assert 2 * math.atan2(q.z, q.w) == pytest.approx(res.theta[i], abs=1e-12)


def test_record_into_a_missing_folder_is_a_record_error(
    tmp_path: Path, fig2b: vff.Scenario
) -> None:
    path = tmp_path / "no" / "such" / "run.mcap"
    with pytest.raises(vff.RecordError) as e:
        vff.run(fig2b, record=str(path))
    assert e.value.path == str(path)
    assert str(path) in str(e.value)


def test_a_live_run_is_the_same_run_and_bad_live_options_are_named(fig2b: vff.Scenario) -> None:
    # Port 0: the system picks a free port; "max": no pacing.
    res = vff.run(fig2b, live="127.0.0.1:0", speed="max")
    assert same_run(res, vff.run(fig2b)), "watching must not change the run"
    with pytest.raises(vff.VffError, match="localhost"):
        vff.run(fig2b, live="localhost")
    with pytest.raises(ValueError, match="live"):
        vff.run(fig2b, speed=2.0)
    with pytest.raises(ValueError, match="speed"):
        vff.run(fig2b, live="127.0.0.1:0", speed=0.0)
    with pytest.raises(ValueError, match="speed"):
        vff.run(fig2b, live="127.0.0.1:0", speed="fast")
