"""vff.plot: every picture is drawn and written; matplotlib stays optional."""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
import vff  # noqa: E402
from vff import plot  # noqa: E402


@pytest.fixture(scope="module")
def fig2b() -> vff.RunResult:
    return vff.run(vff.Scenario.builtin("paper-fig2b"))


def _written(ax: object, path: Path) -> int:
    ax.figure.savefig(path, dpi=80)  # type: ignore[attr-defined]
    plt.close("all")
    assert path.exists()
    return path.stat().st_size


def test_trajectory_writes_a_picture(fig2b: vff.RunResult, tmp_path: Path) -> None:
    ax = plot.trajectory(fig2b)
    assert ax.get_xlabel() == "x (m)" and ax.get_ylabel() == "y (m)"
    assert "reached" in ax.get_title()
    # The path as a colour-mapped line collection over the grid image.
    assert ax.collections and ax.images
    assert _written(ax, tmp_path / "trajectory.png") > 10_000


def test_trajectory_frames_the_path_and_the_target(fig2b: vff.RunResult) -> None:
    ax = plot.trajectory(fig2b, show_grid=False, color_by="time")
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 < min(fig2b.x.min(), -1.0) and x1 > fig2b.x.max()
    assert y0 < fig2b.y.min() and y1 > max(fig2b.y.max(), 1.0)
    assert not ax.images
    plt.close("all")


def test_trajectory_rejects_an_unknown_colouring(fig2b: vff.RunResult) -> None:
    with pytest.raises(ValueError, match="color_by"):
        plot.trajectory(fig2b, color_by="colour")


def test_compare_overlays_paths_with_a_legend(fig2b: vff.RunResult, tmp_path: Path) -> None:
    fig2a = vff.run(vff.Scenario.builtin("paper-fig2a"))
    ax = plot.compare([fig2a, fig2b], ["k1 = 10, k2 = 7", "k1 = 7, k2 = 5"])
    legend = ax.get_legend()
    assert legend is not None
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts == ["k1 = 10, k2 = 7 (reached)", "k1 = 7, k2 = 5 (reached)"]
    assert _written(ax, tmp_path / "compare.png") > 10_000
    with pytest.raises(ValueError, match="labels"):
        plot.compare([fig2a, fig2b], ["only one"])


def test_trajectory_draws_unknown_cells_in_their_own_light_colour(
    fig2b: vff.RunResult, tmp_path: Path
) -> None:
    from matplotlib.colors import to_rgba

    bayes = vff.run(vff.Scenario.builtin("rotating").with_overrides({"grid.update": "bayes"}))
    unknown = bayes.grid_unknown
    assert unknown is not None and unknown.any()
    ax = plot.trajectory(bayes)
    images = [im for im in ax.images if im.get_label() == plot.UNKNOWN_LABEL]
    assert len(images) == 1
    im = images[0]
    # Drawn where the grid is unknown, and nowhere else, in the one light colour, under the
    # CVs and on the grid's extent.
    shown = ~np.ma.getmaskarray(im.get_array())
    np.testing.assert_array_equal(shown, unknown)
    assert tuple(im.get_extent()) == pytest.approx(bayes.grid_extent)
    assert to_rgba(im.get_cmap()(1.0)) == to_rgba(plot.UNKNOWN_COLOR)
    r, g, b, _ = to_rgba(plot.UNKNOWN_COLOR)
    assert min(r, g, b) > 0.75 and not r == g == b  # light, and not a grey of the CVs
    assert _written(ax, tmp_path / "unknown.png") > 10_000
    # A grid without evidence: no such image.
    ax = plot.trajectory(fig2b)
    assert ax.images and not [im for im in ax.images if im.get_label() == plot.UNKNOWN_LABEL]
    plt.close("all")
    ax = plot.compare([bayes, fig2b], ["bayes", "axis"])
    assert [im for im in ax.images if im.get_label() == plot.UNKNOWN_LABEL]
    plt.close("all")


def test_sweep_map_hatches_cells_with_unreached_runs(tmp_path: Path) -> None:
    df = pd.DataFrame(
        {
            "controller.k1": [1.0, 1.0, 2.0, 2.0, 1.0],
            "controller.k2": [3.0, 5.0, 3.0, 5.0, 3.0],
            "zigzag_index": [1.0, 2.0, 3.0, 4.0, 3.0],
            "outcome": ["reached", "stuck", "reached", "reached", "collided"],
        }
    )
    ax = plot.sweep_map(df, "controller.k1", "controller.k2", "zigzag_index")
    hatches = sorted(p.get_hatch() or "" for p in ax.patches)
    assert hatches == ["//", "xx"]  # (1, 3): one of two runs failed; (1, 5): all failed
    labels = [t.get_text() for t in ax.texts]
    assert "2" in labels  # mean of 1.0 and 3.0
    assert _written(ax, tmp_path / "map.png") > 5_000


def test_sweep_map_of_a_real_sweep(tmp_path: Path) -> None:
    df = vff.sweep(
        vff.Scenario.builtin("paper-fig2b"),
        {"controller.k1": [0.5, 7.0], "controller.k2": [2.0, 5.0]},
        progress=False,
    )
    ax = plot.sweep_map(df, "controller.k1", "controller.k2", "path_ratio", agg="median")
    assert ax.get_xlabel() == "controller.k1"
    assert _written(ax, tmp_path / "sweep.png") > 5_000
    with pytest.raises(KeyError, match="no_such_metric"):
        plot.sweep_map(df, "controller.k1", "controller.k2", "no_such_metric")


def test_missing_matplotlib_says_how_to_install_it(
    fig2b: vff.RunResult, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)
    with pytest.raises(ImportError, match=r"pip install vff\[plot\]"):
        plot.trajectory(fig2b)


def test_scenarios_give_their_world_as_plain_data() -> None:
    ne = vff.Scenario.builtin("quadrant-ne").obstacles()
    assert ne == [
        {
            "obstacle": 0,
            "name": "centre",
            "moving": False,
            "kind": "circle",
            "center": (0.0, 0.0),
            "radius": 0.5,
        }
    ]
    # A moving obstacle is placed at t = 0 and says it moves.
    (crosser,) = vff.Scenario.builtin("moving-obstacle").obstacles()
    assert crosser["moving"] is True and crosser["center"] == (2.0, -2.0)
    # Walls and boxes: vertices as (n, 2) arrays.
    sc = vff.Scenario.builtin("paper-fig1").with_overrides(
        {
            "world.obstacles": [
                {"kind": "polyline", "points": [[1, 1], [2, 1], [2, 2]]},
                {"kind": "box", "center": [3, 3], "half_extents": [0.5, 0.25]},
            ]
        }
    )
    wall, box = sc.obstacles()
    assert wall["kind"] == "polyline" and wall["points"].shape == (3, 2)
    assert box["kind"] == "rectangle"
    corners = box["corners"]
    assert corners.shape == (4, 2)
    assert corners.min(axis=0).tolist() == [2.5, 2.75]
    assert corners.max(axis=0).tolist() == [3.5, 3.25]


def test_a_loaded_map_comes_as_an_occupancy_array_with_its_extent() -> None:
    (sc,) = [s for s in vff.Scenario.suite("tb3")][:1]
    *_, m = sc.obstacles()
    assert m["kind"] == "map" and m["obstacle"] is None
    occ, occupied = m["occupancy"], m["occupied"]
    assert occ.dtype.name == "int8" and occupied.dtype == bool
    assert occ.shape == occupied.shape and occupied.any()
    xmin, xmax, ymin, ymax = m["extent"]
    h, w = occ.shape
    assert xmax - xmin == pytest.approx(w * m["resolution"])
    assert ymax - ymin == pytest.approx(h * m["resolution"])
    # Drawn by trajectory: the map raster and the path.
    res = vff.run(sc)
    ax = plot.trajectory(res, show_grid=False)
    assert ax.images, "the map is drawn as an image"
    plt.close("all")


def test_trajectory_and_compare_draw_the_obstacles(tmp_path: Path) -> None:
    res = vff.run(vff.Scenario.builtin("quadrant-ne"))
    ax = plot.trajectory(res)
    circles = [p for p in ax.patches if type(p).__name__ == "Circle"]
    # The obstacle (radius 0.5 at the origin) besides the tolerance circle.
    assert any(c.get_radius() == 0.5 and tuple(c.center) == (0.0, 0.0) for c in circles)
    plt.close("all")
    ax = plot.trajectory(res, show_world=False)
    assert not any(
        type(p).__name__ == "Circle" and p.get_radius() == 0.5  # type: ignore[attr-defined]
        for p in ax.patches
    )
    plt.close("all")
    ax = plot.compare([res, res], ["a", "b"])
    assert any(type(p).__name__ == "Circle" and p.get_radius() == 0.5 for p in ax.patches)  # type: ignore[attr-defined]
    plt.close("all")


def test_the_compare_legend_sits_outside_the_data() -> None:
    runs = [vff.run(vff.Scenario.builtin(n)) for n in vff.list_scenarios() if n.startswith("quadrant-")]
    ax = plot.compare(runs)
    fig = ax.figure
    fig.canvas.draw()  # type: ignore[attr-defined]
    legend = ax.get_legend()
    assert legend is not None
    box = legend.get_window_extent()
    axes_box = ax.get_window_extent()
    assert box.x0 >= axes_box.x1, (box, axes_box)
    plt.close("all")


def test_options_are_keyword_only(fig2b: vff.RunResult) -> None:
    with pytest.raises(TypeError):
        plot.trajectory(fig2b, None)  # type: ignore[misc]
    with pytest.raises(TypeError):
        plot.compare([fig2b], ["a"], None)  # type: ignore[misc]
    with pytest.raises(TypeError):
        vff.run(vff.Scenario.builtin("paper-fig1"), "log.mcap")  # type: ignore[misc]
    with pytest.raises(TypeError):
        vff.run_many([vff.Scenario.builtin("paper-fig1")], 2)  # type: ignore[misc]


def test_the_stubs_type_outcome_as_a_literal_and_metrics_as_a_typed_dict(tmp_path: Path) -> None:
    api = pytest.importorskip("mypy.api")
    snippet = tmp_path / "use.py"
    snippet.write_text(
        "import vff\n"
        "res = vff.run(vff.Scenario.builtin('paper-fig1'))\n"
        "ok: float = res.metrics['time_to_goal']\n"
        "if res.outcome == 'arrived':\n"  # line 4: not one of the outcomes
        "    pass\n"
        "bad = res.metrics['time_to_target']\n"  # line 6: not a metric
        "reveal_type(res.outcome)\n"  # line 7
    )
    out, _, _ = api.run(
        ["--strict", "--no-incremental", "--cache-dir", str(tmp_path / "cache"), str(snippet)]
    )
    assert "use.py:4: error: Non-overlapping equality check" in out, out
    assert "use.py:6: error: TypedDict \"Metrics\" has no key \"time_to_target\"" in out, out
    assert "Literal['reached', 'collided', 'timeout', 'stuck']" in out, out
