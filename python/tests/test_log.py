"""vff.read_log: a recorded run reads back as the run's own arrays."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import vff


@pytest.fixture(scope="module")
def recorded(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[vff.RunResult, dict[str, pd.DataFrame], Path]:
    path = tmp_path_factory.mktemp("log") / "fig2b.mcap"
    res = vff.run(vff.Scenario.builtin("paper-fig2b"), record=path)
    return res, vff.read_log(path), path


def test_every_topic_is_a_frame(
    recorded: tuple[vff.RunResult, dict[str, pd.DataFrame], Path],
) -> None:
    _, log, _ = recorded
    assert set(log) >= {
        "/tf",
        "/robot/pose",
        "/robot/path",
        "/grid",
        "/sonar",
        "/forces",
        "/world",
        "/events",
    }
    for topic, df in log.items():
        assert {"log_time", "t"} <= set(df.columns), topic
        assert df["log_time"].is_monotonic_increasing, topic
    assert log["/grid"].attrs["schema"] == "foxglove.Grid"
    assert log["/grid"].attrs["metadata"]["log_format"].startswith("vff-run-log/")


def test_poses_equal_the_trajectory(
    recorded: tuple[vff.RunResult, dict[str, pd.DataFrame], Path],
) -> None:
    res, log, _ = recorded
    pose = log["/robot/pose"]
    assert len(pose) == len(res.t)
    np.testing.assert_allclose(pose["t"], res.t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(pose["x"], res.x)
    np.testing.assert_array_equal(pose["y"], res.y)
    np.testing.assert_allclose(pose["theta"], res.theta, rtol=0, atol=1e-12)


def test_the_last_grid_equals_the_final_grid(
    recorded: tuple[vff.RunResult, dict[str, pd.DataFrame], Path],
) -> None:
    res, log, _ = recorded
    last = log["/grid"].iloc[-1]
    assert last["data"].dtype == np.uint8
    assert last["data"].shape == res.grid.shape == (last["height"], last["width"])
    np.testing.assert_array_equal(last["data"], res.grid)
    xmin, xmax, ymin, ymax = res.grid_extent
    assert last["origin_x"] == pytest.approx(xmin) and last["origin_y"] == pytest.approx(ymin)
    assert last["origin_x"] + last["width"] * last["cell_size"] == pytest.approx(xmax)


def _grid_messages(path: Path) -> list[tuple[int, bytes, Any]]:
    """Every ``/grid`` message of a log: log time (ns), raw bytes, decoded protobuf."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [
            (message.log_time, bytes(message.data), decoded)
            for _, _, message, decoded in reader.iter_decoded_messages(topics=["/grid"])
        ]


@pytest.fixture(scope="module")
def bayes_recorded(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[vff.RunResult, dict[str, pd.DataFrame], Path]:
    path = tmp_path_factory.mktemp("log") / "bayes.mcap"
    sc = vff.Scenario.builtin("rotating").with_overrides({"grid.update": "bayes"})
    res = vff.run(sc, record=path)
    return res, vff.read_log(path), path


def test_a_bayes_log_carries_the_occupancy_with_minus_one_where_unknown(
    bayes_recorded: tuple[vff.RunResult, dict[str, pd.DataFrame], Path],
) -> None:
    res, log, path = bayes_recorded
    unknown, p = res.grid_unknown, res.grid_probability
    assert unknown is not None and p is not None
    assert unknown.any() and not unknown.all()
    # The last message: two fields, interleaved per cell.
    _, _, msg = max(_grid_messages(path), key=lambda m: m[0])
    assert [(f.name, f.offset, f.type) for f in msg.fields] == [
        ("cv", 0, 1),  # UINT8
        ("occupancy", 1, 2),  # INT8
    ]
    assert msg.cell_stride == 2
    assert msg.row_stride == 2 * msg.column_count
    # read_log: the CVs as before, the occupancy beside them.
    last = log["/grid"].iloc[-1]
    np.testing.assert_array_equal(last["data"], res.grid)
    occupancy = last["occupancy"]
    assert occupancy.dtype == np.int8 and occupancy.shape == res.grid.shape
    assert (occupancy[unknown] == -1).all()
    known = occupancy[~unknown]
    assert ((known >= 0) & (known <= 100)).all()
    np.testing.assert_array_equal(known, np.floor(100.0 * p[~unknown] + 0.5))
    assert (known > 50).any() and (known < 20).any()  # the box, and free space
    # Every grid message of the run has it.
    assert all(isinstance(o, np.ndarray) for o in log["/grid"]["occupancy"])


def test_a_grid_without_evidence_is_logged_as_before_in_one_field(
    recorded: tuple[vff.RunResult, dict[str, pd.DataFrame], Path], tmp_path: Path
) -> None:
    cone_path = tmp_path / "cone.mcap"
    vff.run(
        vff.Scenario.builtin("rotating").with_overrides({"grid.update": "cone"}), record=cone_path
    )
    for path in (recorded[2], cone_path):
        grids = _grid_messages(path)
        assert len(grids) > 5
        for log_time, data, msg in grids:
            assert [(f.name, f.offset, f.type) for f in msg.fields] == [("cv", 0, 1)]
            assert msg.cell_stride == 1
            assert msg.row_stride == msg.column_count
            # The bytes are those of the one-field message rebuilt from its parts, as the
            # recorder wrote it before the occupancy field.
            old = type(msg)()
            old.timestamp.CopyFrom(msg.timestamp)
            old.frame_id = "world"
            old.pose.CopyFrom(msg.pose)
            old.column_count = msg.column_count
            old.cell_size.CopyFrom(msg.cell_size)
            old.row_stride = msg.column_count
            old.cell_stride = 1
            field = old.fields.add()
            field.name, field.offset, field.type = "cv", 0, 1
            old.data = msg.data
            assert old.SerializeToString() == data, log_time
        log = vff.read_log(path)
        assert log["/grid"]["occupancy"].isna().all()


def test_sonar_scans_hold_every_reading(
    recorded: tuple[vff.RunResult, dict[str, pd.DataFrame], Path],
) -> None:
    res, log, _ = recorded
    sonar = log["/sonar"]
    fresh = sonar[sonar["intensity"].isin([0.0, 1.0])]
    assert len(fresh) == len(res.readings)
    assert (fresh["echo"] == (fresh["intensity"] == 1.0)).all()
    echoes = fresh[fresh["echo"]]
    expected = res.readings[res.readings["range"].notna()]
    assert len(echoes) == len(expected)
    # The same ranges and bearings at each time (a ring's rays may be ordered differently).
    for t in expected["t"].unique():
        group = expected[expected["t"] == t]
        got = echoes[np.isclose(echoes["t"], t, atol=1e-9)]
        np.testing.assert_allclose(np.sort(got["range"]), np.sort(group["range"]), atol=1e-6)
        np.testing.assert_allclose(
            np.sort(np.mod(got["bearing"], 2 * np.pi)),
            np.sort(np.mod(group["bearing"], 2 * np.pi)),
            atol=1e-5,
        )


def test_events_and_forces(recorded: tuple[vff.RunResult, dict[str, pd.DataFrame], Path]) -> None:
    res, log, _ = recorded
    events = log["/events"]
    assert events["message"].iloc[0].startswith("start")
    assert events["message"].iloc[-1].startswith("arrival")
    assert events["level"].iloc[-1] == 2
    forces = log["/forces"]
    index = np.searchsorted(res.t, forces["t"].to_numpy() - 1e-9)
    np.testing.assert_allclose(res.t[index], forces["t"], atol=1e-9)  # at sample times
    assert forces["t"].iloc[-1] == pytest.approx(res.t[-1])
    attraction = np.hypot(forces["attractive_x"], forces["attractive_y"])
    moving = res.v[index] > 0
    assert moving.any()
    np.testing.assert_allclose(attraction[moving], 1.0, atol=1e-9)  # Fct = 1
    np.testing.assert_allclose(
        forces["resultant_x"], forces["repulsive_x"] + forces["attractive_x"], atol=1e-12
    )
    path = log["/robot/path"]["poses"].iloc[-1]
    assert path.shape[1] == 3
    assert path[-1, 0] == pytest.approx(res.x[-1], abs=1e-6)


def test_a_truncated_log_reads_what_it_holds(
    recorded: tuple[vff.RunResult, dict[str, pd.DataFrame], Path], tmp_path: Path
) -> None:
    res, _, path = recorded
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.warns(RuntimeWarning, match="ends early"):
        log = vff.read_log(cut)
    # The start was flushed before the run: at least that survives.
    assert log["/events"]["message"].iloc[0].startswith("start")
    assert len(log.get("/robot/pose", [])) < len(res.t)


def test_a_file_that_is_not_mcap_is_an_error(tmp_path: Path) -> None:
    bad = tmp_path / "notes.mcap"
    bad.write_text("not a log")
    with pytest.raises(vff.VffError, match="notes.mcap"):
        vff.read_log(bad)
    with pytest.raises(FileNotFoundError):
        vff.read_log(tmp_path / "missing.mcap")


def test_short_empty_endless_and_odd_paths_raise_documented_errors(tmp_path: Path) -> None:
    # 0-7 bytes raised struct.error from inside mcap; /dev/zero was read without end.
    for n in range(8):
        short = tmp_path / f"short{n}.mcap"
        short.write_bytes(b"\x89MCAP0\r\n"[:n])
        with pytest.raises(vff.VffError, match="not an MCAP run log"):
            vff.read_log(short)
    if Path("/dev/zero").exists():
        with pytest.raises(vff.VffError, match="not an MCAP run log"):
            vff.read_log("/dev/zero")
    with pytest.raises(IsADirectoryError) as e:
        vff.read_log(tmp_path)
    assert e.value.filename == str(tmp_path)
    with pytest.raises(ValueError):
        vff.read_log("bad\0name.mcap")


JSON_LOG = Path(__file__).resolve().parents[2] / "tests" / "data" / "json-log-v1.mcap"


def test_a_log_of_the_earlier_json_recorder_reads_as_the_same_run_recorded_now(
    tmp_path: Path,
) -> None:
    old = vff.read_log(JSON_LOG)
    assert old["/grid"].attrs["metadata"]["log_format"] == "vff-run-log/1"
    # The same scenario (its text is in the log), recorded by today's protobuf recorder. The
    # fixture was recorded when the rotating sonar's grid update defaulted to "cone": pinned
    # here, so a later default (main makes it "bayes") does not change the run compared.
    scenario = vff.Scenario.from_toml_str(
        old["/grid"].attrs["metadata"]["scenario"], "fixture"
    ).with_overrides({"grid.update": "cone"})
    path = tmp_path / "now.mcap"
    vff.run(scenario, record=path)
    new = vff.read_log(path)
    assert new["/grid"].attrs["metadata"]["log_format"] == "vff-run-log/2"
    assert set(old) | {"/sonar/cone"} == set(new)  # the cones are new
    for topic in ("/robot/pose", "/tf", "/events", "/forces"):
        a, b = old[topic], new[topic]
        assert list(a.columns) == list(b.columns), topic
        assert len(a) == len(b), topic
        numeric = [c for c in a.columns if a[c].dtype.kind == "f"]
        # The JSON recorder rounded what is only drawn to 1e-6; poses were exact.
        np.testing.assert_allclose(
            a[numeric].to_numpy(), b[numeric].to_numpy(), atol=2e-6, err_msg=topic
        )
    assert list(old["/events"]["message"]) == list(new["/events"]["message"])
    np.testing.assert_array_equal(old["/grid"]["data"].iloc[-1], new["/grid"]["data"].iloc[-1])
    assert len(old["/sonar"]) == len(new["/sonar"])
    np.testing.assert_allclose(
        old["/sonar"][["x", "y", "bearing", "range", "intensity"]].to_numpy(),
        new["/sonar"][["x", "y", "bearing", "range", "intensity"]].to_numpy(),
        atol=2e-6,
    )


def test_a_protobuf_log_needs_its_schema_to_be_read(tmp_path: Path) -> None:
    # A channel whose protobuf schema data is not a descriptor set: a clear error, no crash.
    writer_mod = pytest.importorskip("mcap.writer")
    path = tmp_path / "bad.mcap"
    with path.open("wb") as f:
        w = writer_mod.Writer(f)
        w.start()
        sid = w.register_schema(name="foxglove.Log", encoding="protobuf", data=b"\x01\x02")
        cid = w.register_channel(topic="/events", message_encoding="protobuf", schema_id=sid)
        w.add_message(channel_id=cid, log_time=0, data=b"\x08\x01", publish_time=0)
        w.finish()
    with pytest.raises(vff.VffError, match="/events"):
        vff.read_log(path)


def test_run_many_records_every_run_on_its_threads(tmp_path: Path) -> None:
    names = ["quadrant-ne", "paper-fig2b", "quadrant-ne"]
    scenarios = [vff.Scenario.builtin(n) for n in names]
    results = vff.run_many(scenarios, threads=2, record_dir=tmp_path / "logs")
    files = ["quadrant-ne.mcap", "paper-fig2b.mcap", "quadrant-ne-2.mcap"]
    assert sorted(p.name for p in (tmp_path / "logs").iterdir()) == sorted(files)
    for res, name in zip(results, files, strict=True):
        log = vff.read_log(tmp_path / "logs" / name)
        pose = log["/robot/pose"]
        assert len(pose) == len(res.t), name
        np.testing.assert_array_equal(pose["x"], res.x)
        assert res.outcome == "reached", name
        assert any(m.startswith("arrival:") for m in log["/events"]["message"]), name
    # A folder that cannot be made is a RecordError naming it.
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(vff.RecordError) as e:
        vff.run_many(scenarios, record_dir=blocker / "logs")
    assert e.value.path == str(blocker / "logs")
    assert "cannot create the folder" in str(e.value)
