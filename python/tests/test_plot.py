"""vff.plot: every picture is drawn and written; matplotlib stays optional."""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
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
