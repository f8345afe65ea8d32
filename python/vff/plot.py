"""Pictures of runs and sweeps with matplotlib (``pip install vff[plot]``).

- :func:`trajectory`: one run's path coloured by speed (or time, clearance, turn rate)
  over the world's obstacles and its final certainty grid (occupied cells grey; with
  ``grid.update = "bayes"`` or ``grid.source = "truth"`` the unknown cells, those no
  reading reached, pale blue: :data:`UNKNOWN_COLOR`), with the start, the target and its
  tolerance circle;
- :func:`compare`: several runs' paths overlaid on the world, with a legend outside the
  data (to the right of the axes);
- :func:`sweep_map`: a heat map of a metric over two swept parameters, with the cells in
  which some run did not reach its target hatched.

Every function draws into ``ax`` (a new figure when ``None``) and returns the Axes, so the
caller saves or shows it: ``vff.plot.trajectory(res).figure.savefig("run.png")``. Options
after the data are keyword-only. Coordinates are metres in the world frame, with equal
aspect. The world is :meth:`vff.Scenario.obstacles` of the run's scenario: solid shapes
filled grey, walls as dark lines, moving obstacles dashed orange at ``t = 0``, a loaded
map's obstacle cells as a dark raster.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from . import RunResult

__all__ = ["trajectory", "compare", "sweep_map", "histogram", "UNKNOWN_COLOR", "UNKNOWN_LABEL"]

#: What ``color_by`` may name: RunResult attribute and colour-bar label.
_COLOR_BY = {
    "speed": ("v", "speed (m/s)"),
    "time": ("t", "time (s)"),
    "clearance": ("clearance", "clearance (m)"),
    "omega": ("omega", "turn rate (rad/s)"),
}

#: The largest certainty value of the default grid (the colour scale's top).
_CV_MAX = 15

#: The colour of the grid's unknown cells (no reading reached them), when the run's grid
#: keeps evidence (``grid.update = "bayes"``, ``grid.source = "truth"``): a pale blue,
#: apart from the white of free cells and the greys of occupied ones.
UNKNOWN_COLOR = "#d6e6f5"

#: The label of the image of unknown cells (``AxesImage.get_label()``).
UNKNOWN_LABEL = "unknown cells"

_OUTCOME_MARKERS = {
    "collided": ("X", "red"),
    "stuck": ("s", "darkorange"),
    "timeout": ("o", "purple"),
}


def _mpl() -> Any:
    """matplotlib.pyplot, or an ImportError that says how to install it."""
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise ImportError(
            "vff.plot needs matplotlib: install it with `pip install vff[plot]` "
            "(or `pip install matplotlib`)"
        ) from e
    return plt


def _axes(ax: Axes | None) -> Axes:
    if ax is not None:
        return ax
    plt = _mpl()
    _fig, new = plt.subplots(figsize=(6.4, 5.6), layout="constrained")
    result: Axes = new
    return result


def _target(res: RunResult) -> tuple[np.ndarray | None, float]:
    """The target position (m) and tolerance (m) of the run's scenario."""
    try:
        d = res.scenario.to_dict()
    except Exception:  # a result without a scenario still plots, without its target
        return None, 0.0
    target = d.get("target", {}) if isinstance(d, dict) else {}
    pos = target.get("position")
    tol = target.get("tolerance", 0.1)
    if pos is None or len(pos) != 2:
        return None, 0.0
    return np.asarray(pos, dtype=float), float(tol)


def _cv_max(res: RunResult) -> int:
    try:
        d = res.scenario.to_dict()
        cv = d.get("grid", {}).get("cv_max", _CV_MAX)
        return max(int(cv), 1)
    except Exception:  # no scenario: the default scale
        return _CV_MAX


def _draw_grid(ax: Axes, res: RunResult, alpha: float = 1.0) -> None:
    """The final grid: CVs above 0 in grey (darker = higher), and, when the run's grid
    keeps evidence (``res.grid_unknown`` is not None), its unknown cells in
    :data:`UNKNOWN_COLOR` (they read CV 0 like free cells, which stay blank)."""
    from matplotlib.colors import ListedColormap

    grid = np.asarray(res.grid)
    if grid.ndim != 2 or grid.size == 0:
        return
    masked = np.ma.masked_equal(grid, 0)
    xmin, xmax, ymin, ymax = (float(v) for v in res.grid_extent)
    unknown = res.grid_unknown
    if unknown is not None and unknown.shape == grid.shape and unknown.any():
        ax.imshow(
            np.ma.masked_where(~unknown, np.ones(grid.shape)),
            extent=(xmin, xmax, ymin, ymax),
            origin="lower",
            cmap=ListedColormap([UNKNOWN_COLOR]),
            vmin=0.0,
            vmax=1.0,
            interpolation="nearest",
            alpha=alpha,
            zorder=0,
            label=UNKNOWN_LABEL,
        )
    ax.imshow(
        masked,
        extent=(xmin, xmax, ymin, ymax),
        origin="lower",
        cmap="Greys",
        vmin=0,
        vmax=_cv_max(res),
        interpolation="nearest",
        alpha=alpha,
        zorder=0,
    )


def _draw_target(ax: Axes, res: RunResult, color: str = "green") -> np.ndarray | None:
    from matplotlib.patches import Circle

    pos, tol = _target(res)
    if pos is None:
        return None
    ax.add_patch(Circle((pos[0], pos[1]), tol, fill=False, color=color, lw=1.2, zorder=3))
    ax.plot(pos[0], pos[1], marker="*", color=color, ms=12, ls="none", zorder=4)
    return pos


def _draw_start(ax: Axes, res: RunResult, color: str = "black") -> None:
    if len(res.x) == 0:
        return
    x0, y0, th0 = float(res.x[0]), float(res.y[0]), float(res.theta[0])
    ax.plot(x0, y0, marker="o", color=color, ms=6, ls="none", zorder=4)
    ax.annotate(
        "",
        xy=(x0 + 0.2 * np.cos(th0), y0 + 0.2 * np.sin(th0)),
        xytext=(x0, y0),
        arrowprops={"arrowstyle": "->", "color": color, "lw": 1.2},
        zorder=4,
    )


def _draw_end(ax: Axes, res: RunResult) -> None:
    marker = _OUTCOME_MARKERS.get(str(res.outcome))
    if marker is None or len(res.x) == 0:
        return
    m, c = marker
    ax.plot(float(res.x[-1]), float(res.y[-1]), marker=m, color=c, ms=9, ls="none", zorder=5)


def _occupied(res: RunResult) -> np.ndarray:
    """Centres (m) of the final grid's occupied cells, shape (n, 2)."""
    grid = np.asarray(res.grid)
    if grid.ndim != 2 or grid.size == 0:
        return np.empty((0, 2))
    xmin, xmax, ymin, ymax = (float(v) for v in res.grid_extent)
    iy, ix = np.nonzero(grid)
    sx = (xmax - xmin) / grid.shape[1]
    sy = (ymax - ymin) / grid.shape[0]
    return np.column_stack([xmin + (ix + 0.5) * sx, ymin + (iy + 0.5) * sy])


def _limits(ax: Axes, points: list[np.ndarray], pad: float) -> None:
    """Frame the points (each an (n, 2) array) with ``pad`` metres around them, and no
    flatter than 1:2 (a straight path still shows what lies beside it)."""
    pts = np.concatenate([p.reshape(-1, 2) for p in points if p.size], axis=0)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if pts.size == 0:
        return
    lo = pts.min(axis=0) - pad
    hi = pts.max(axis=0) + pad
    span = hi - lo
    for i in (0, 1):
        short = 0.5 * span[1 - i]
        if span[i] < short:
            mid = 0.5 * (lo[i] + hi[i])
            lo[i], hi[i] = mid - 0.5 * short, mid + 0.5 * short
    ax.set_xlim(float(lo[0]), float(hi[0]))
    ax.set_ylim(float(lo[1]), float(hi[1]))


def _finish(ax: Axes) -> None:
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _draw_world(ax: Axes, res: RunResult) -> list[np.ndarray]:
    """Draw the run's world (its scenario's obstacles at t = 0 and its map); return the
    points that frame it."""
    from matplotlib.patches import Circle, Polygon
    from matplotlib.transforms import Affine2D

    scenario = getattr(res, "scenario", None)
    if scenario is None:
        return []
    pts: list[np.ndarray] = []
    for shape in scenario.obstacles():
        kind = shape["kind"]
        moving = bool(shape.get("moving", False))
        face, edge = ("none", "darkorange") if moving else ("0.6", "0.25")
        style = "--" if moving else "-"
        if kind == "map":
            occupied = np.asarray(shape["occupied"], dtype=bool)
            if occupied.size == 0 or not occupied.any():
                continue
            xmin, xmax, ymin, ymax = (float(v) for v in shape["extent"])
            ox, oy, yaw = (float(v) for v in shape["origin"])
            image = ax.imshow(
                np.ma.masked_where(~occupied, occupied.astype(float)),
                cmap="Greys",
                vmin=0.0,
                vmax=1.25,
                origin="lower",
                extent=(xmin, xmax, ymin, ymax),
                interpolation="nearest",
                zorder=0.5,
            )
            if yaw != 0.0:
                image.set_transform(Affine2D().rotate_around(ox, oy, yaw) + ax.transData)
            corners = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])
            c, s_ = np.cos(yaw), np.sin(yaw)
            rel = corners - [ox, oy]
            pts.append(np.column_stack([ox + c * rel[:, 0] - s_ * rel[:, 1],
                                        oy + s_ * rel[:, 0] + c * rel[:, 1]]))
        elif kind == "circle":
            cx, cy = shape["center"]
            r = float(shape["radius"])
            ax.add_patch(
                Circle((cx, cy), r, fc=face, ec=edge, ls=style, lw=1.0, zorder=1)
            )
            pts.append(np.array([[cx - r, cy - r], [cx + r, cy + r]]))
        elif kind in ("rectangle", "polygon", "convex_polygon"):
            ring = np.asarray(shape["corners"] if kind == "rectangle" else shape["points"])
            ax.add_patch(Polygon(ring, closed=True, fc=face, ec=edge, ls=style, lw=1.0, zorder=1))
            pts.append(ring)
        else:  # segment, polyline: walls
            line = np.asarray(shape["points"])
            if shape.get("closed", False):
                line = np.vstack([line, line[:1]])
            ax.plot(line[:, 0], line[:, 1], color=edge, ls=style, lw=2.0, zorder=1)
            pts.append(line)
    return pts


def _legend_outside(ax: Axes) -> None:
    """The legend to the right of the axes, clear of the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize="small")


def _path(res: RunResult) -> np.ndarray:
    return np.column_stack([np.asarray(res.x, dtype=float), np.asarray(res.y, dtype=float)])


def trajectory(
    res: RunResult,
    *,
    ax: Axes | None = None,
    show_grid: bool = True,
    show_world: bool = True,
    color_by: str | None = "speed",
) -> Axes:
    """Draw one run: the world's obstacles (``show_world``), its final certainty grid
    (grey, ``show_grid``; when the grid keeps evidence, ``res.grid_unknown`` not None, its
    unknown cells, those no reading reached, in a light colour of their own,
    :data:`UNKNOWN_COLOR`, pale blue), its path coloured by ``color_by`` (``"speed"``,
    ``"time"``, ``"clearance"``, ``"omega"``, or ``None`` for one colour) with a colour
    bar, the start (dot and heading arrow), the target (star and tolerance circle) and, for
    a run that did not reach, where it ended. Returns the Axes."""
    plt = _mpl()
    from matplotlib.collections import LineCollection

    if color_by is not None and color_by not in _COLOR_BY:
        raise ValueError(
            f"color_by = {color_by!r}: expected one of {', '.join(map(repr, _COLOR_BY))} or None"
        )
    ax = _axes(ax)
    world = _draw_world(ax, res) if show_world else []
    if show_grid:
        _draw_grid(ax, res)
    path = _path(res)
    if len(path) >= 2:
        if color_by is None:
            ax.plot(path[:, 0], path[:, 1], color="tab:blue", lw=2, zorder=2)
        else:
            attr, label = _COLOR_BY[color_by]
            values = np.asarray(getattr(res, attr), dtype=float)
            segments = np.stack([path[:-1], path[1:]], axis=1)
            seg_values = values[:-1] if len(values) == len(path) else values[: len(segments)]
            finite = seg_values[np.isfinite(seg_values)]
            lc = LineCollection(list(segments), cmap="viridis", linewidths=2.2, zorder=2)
            lc.set_array(np.nan_to_num(seg_values, nan=0.0, posinf=0.0, neginf=0.0))
            if finite.size:
                lo, hi = float(finite.min()), float(finite.max())
                lc.set_clim(lo, hi if hi > lo else lo + 1e-9)
            ax.add_collection(lc)
            plt.colorbar(lc, ax=ax, label=label, shrink=0.8)
    _draw_start(ax, res)
    target = _draw_target(ax, res)
    _draw_end(ax, res)
    pos, tol = _target(res)
    pts = [path] + ([target.reshape(1, 2)] if target is not None else []) + world
    if show_grid:
        pts.append(_occupied(res))
    _limits(ax, pts, pad=0.3 + tol)
    name = getattr(res.scenario, "name", None) if hasattr(res, "scenario") else None
    t_out = float(res.outcome_time)
    ax.set_title(f"{name or 'run'}: {res.outcome} at {t_out:.1f} s")
    _finish(ax)
    return ax


def compare(
    results: Sequence[RunResult],
    labels: Sequence[str] | None = None,
    *,
    ax: Axes | None = None,
    show_grid: bool = True,
    show_world: bool = True,
) -> Axes:
    """Overlay the paths of several runs, one colour each, with a legend (outside the
    axes, to the right) giving each label and outcome. ``show_world`` draws the first
    run's obstacles and ``show_grid`` its final certainty grid underneath (with its unknown
    cells in pale blue when it keeps evidence, as :func:`trajectory` draws them). Returns
    the Axes."""
    _mpl()
    results = list(results)
    if not results:
        raise ValueError("compare: no results to draw")
    if labels is None:
        labels = [
            str(getattr(r.scenario, "name", None) or f"run {i}") for i, r in enumerate(results)
        ]
    labels = list(labels)
    if len(labels) != len(results):
        raise ValueError(
            f"compare: {len(results)} results but {len(labels)} labels; give one label per result"
        )
    ax = _axes(ax)
    world = _draw_world(ax, results[0]) if show_world else []
    if show_grid:
        _draw_grid(ax, results[0], alpha=0.8)
    colors = [f"C{i % 10}" for i in range(len(results))]
    pts: list[np.ndarray] = []
    targets: list[np.ndarray] = []
    pad = 0.3
    for res, label, color in zip(results, labels, colors):
        path = _path(res)
        ax.plot(
            path[:, 0], path[:, 1], color=color, lw=2, zorder=2, label=f"{label} ({res.outcome})"
        )
        _draw_end(ax, res)
        pts.append(path)
        pos, tol = _target(res)
        pad = max(pad, 0.3 + tol)
        if pos is not None and not any(np.allclose(pos, t) for t in targets):
            targets.append(pos)
            _draw_target(ax, res)
        _draw_start(ax, res, color=color)
    if show_grid:
        pts.append(_occupied(results[0]))
    _limits(ax, pts + world + [t.reshape(1, 2) for t in targets], pad=pad)
    _legend_outside(ax)
    _finish(ax)
    return ax


def _tick(v: Any) -> str:
    return f"{v:g}" if isinstance(v, (int, float, np.number)) else str(v)


def sweep_map(
    df: pd.DataFrame,
    x: str,
    y: str,
    metric: str,
    *,
    ax: Axes | None = None,
    agg: str = "mean",
) -> Axes:
    """Heat map of ``metric`` aggregated (``agg``: ``"mean"``, ``"median"``, ``"min"``,
    ``"max"``, ...) over the runs of each ``(x, y)`` parameter pair of a :func:`vff.sweep`
    table. Cells where some run did not reach its target are hatched (``//``: some runs,
    ``xx``: all runs); the colour scale spans the cells where every run reached, and the
    colour bar is labelled with the metric. Each cell shows its value when there are at most
    144 cells. Returns the Axes."""
    plt = _mpl()
    from matplotlib.patches import Rectangle

    for col in (x, y, metric):
        if col not in df.columns:
            raise KeyError(
                f"sweep_map: no column {col!r} in the table (columns: {list(df.columns)})"
            )
    if df.empty:
        raise ValueError("sweep_map: the table has no rows")
    how: Any = agg  # any name pandas' pivot_table accepts
    values = df.pivot_table(index=y, columns=x, values=metric, aggfunc=how, dropna=False)
    values = values.sort_index().sort_index(axis=1)
    ax = _axes(ax)
    data = values.to_numpy(dtype=float)
    ny, nx = data.shape
    reached = np.ones_like(data)
    if "outcome" in df.columns:
        reached = (
            df.assign(_reached=(df["outcome"] == "reached").astype(float))
            .pivot_table(index=y, columns=x, values="_reached", aggfunc="mean", dropna=False)
            .reindex(index=values.index, columns=values.columns)
            .to_numpy(dtype=float)
        )
    # The colour scale spans the cells where every run reached (failed runs' values, e.g. a
    # trapped robot's zigzag, would otherwise wash out the rest); the others may saturate.
    finite = np.isfinite(data)
    scale = data[finite & (reached == 1.0)]
    if scale.size == 0:
        scale = data[finite]
    vmin, vmax = (float(scale.min()), float(scale.max())) if scale.size else (0.0, 1.0)
    if vmax <= vmin:
        vmax = vmin + 1e-9
    mesh = ax.pcolormesh(
        np.ma.masked_invalid(data), cmap="viridis", shading="flat", vmin=vmin, vmax=vmax
    )
    low = bool(finite.any() and data[finite].min() < vmin)
    high = bool(finite.any() and data[finite].max() > vmax)
    extend = {(False, False): "neither", (True, False): "min", (False, True): "max"}.get(
        (low, high), "both"
    )
    plt.colorbar(mesh, ax=ax, label=metric, extend=extend)
    ax.set_xticks(np.arange(nx) + 0.5, [_tick(v) for v in values.columns])
    ax.set_yticks(np.arange(ny) + 0.5, [_tick(v) for v in values.index])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    for iy in range(ny):
        for ix in range(nx):
            frac = reached[iy, ix]
            if np.isfinite(frac) and frac < 1.0:
                hatch = "xx" if frac == 0.0 else "//"
                ax.add_patch(Rectangle((ix, iy), 1, 1, fill=False, hatch=hatch, ec="red", lw=0.0))
    if nx * ny <= 144:
        for iy in range(ny):
            for ix in range(nx):
                v = data[iy, ix]
                if np.isfinite(v):
                    shade = (min(max(v, vmin), vmax) - vmin) / (vmax - vmin)
                    ax.text(
                        ix + 0.5,
                        iy + 0.5,
                        f"{v:.3g}",
                        ha="center",
                        va="center",
                        fontsize="x-small",
                        color="white" if shade < 0.6 else "black",
                    )
    title = f"{agg} {metric}"
    if "outcome" in df.columns:
        title += " (hatched: not every run reached)"
    ax.set_title(title, fontsize="medium")
    return ax


def histogram(
    res: RunResult,
    t: float | None = None,
    *,
    ax: Axes | None = None,
) -> Axes:
    """Draw VFH+'s polar histogram of a run (``navigator.method = "vfh+"``) at the kept frame
    nearest to time ``t`` (s; default: the frame with the most blocked sectors): the primary
    histogram as bars around the robot (CV^2 units, radial), blocked sectors of the masked
    histogram in red, open ones in green, the chosen direction and the heading as arrows.
    World directions, counter-clockwise from +x. Returns the (polar) Axes."""
    plt = _mpl()
    h = res.histogram
    n = len(h["t"])
    if n == 0:
        raise ValueError(
            "this run kept no histograms: run it with navigator.method = \"vfh+\" "
            "(sampled mode)"
        )
    if t is None:
        k = int(np.argmax(h["masked"].sum(axis=1)))
    else:
        if not np.isfinite(t):
            raise ValueError(f"t = {t!r}: expected a finite time in seconds")
        k = int(np.argmin(np.abs(h["t"] - t)))
    if ax is None:
        _fig, ax = plt.subplots(figsize=(5.6, 5.6), subplot_kw={"projection": "polar"},
                                layout="constrained")
    primary = h["primary"][k]
    masked = h["masked"][k]
    w = float(h["sector_width"])
    angles = np.arange(len(primary)) * w
    colors = np.where(masked, "tab:red", "tab:green")
    heights = np.where(primary > 0, primary, 0.0)
    top = float(heights.max()) if heights.max() > 0 else 1.0
    ax.bar(angles, np.where(masked, np.maximum(heights, 0.05 * top), 0.05 * top),
           width=w, color=colors, alpha=0.6, edgecolor="none")
    d = float(h["direction"][k])
    if np.isfinite(d):
        ax.annotate("", xy=(d, top), xytext=(0, 0),
                    arrowprops={"arrowstyle": "->", "color": "black", "lw": 2})
    ax.annotate("", xy=(float(h["theta"][k]), 0.6 * top), xytext=(0, 0),
                arrowprops={"arrowstyle": "->", "color": "tab:blue", "lw": 1.5})
    ax.set_title(f"VFH+ at t = {float(h['t'][k]):.2f} s: red blocked, green open; "
                 "black the chosen direction, blue the heading", fontsize=9)
    return ax
