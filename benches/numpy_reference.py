"""A straightforward numpy implementation of vff's sampled loop, for comparison.

This is what a careful analyst would write without the Rust core: the same closed loop as
``vff.run`` in ``sim.mode = "sampled"`` with the ideal sensor, on a scenario whose
obstacles are circles (``paper-fig2b`` by default). Every ``sim.control_period``:

1. the ideal sensor casts ``sensor.count`` exact rays at the fixed robot-frame bearings
   ``k 2 pi / count`` (ray-circle intersection, vectorised over rays and circles);
2. each ray updates the certainty grid with the HIMM rule: ``-decrement`` on every cell the
   beam axis crosses before the echo, ``+increment`` at the echo's cell, saturated at
   0 and ``cv_max``; a ray without echo only clears up to ``max_range``. The cells crossed
   come from an exact DDA written with numpy (every x and y cell-boundary crossing along the
   ray, sorted; the cell of each piece is the cell of its midpoint);
3. the repulsive force sums ``fcr C / max(d, min_distance)^2`` away from every occupied
   cell of the 33 x 33 window round the robot's cell (vectorised over the window); the
   attractive force is ``fct`` toward the target;
4. the steering law: ``omega = k2 wrap(beta - theta)`` with the heading error the short
   way round, ``v = k1 |R|``, both saturated; inside the goal tolerance the robot stops for
   good (the arrival latch);
5. the command is held for one control period and the unicycle is advanced by the exact
   arc for constant ``(v, omega)``.

Differences from the Rust simulator, on purpose and small: the Rust core integrates the
held command with adaptive RK23 (rtol 1e-3) and finds a collision as an event inside the
step; this reference uses the exact arc (which RK23 approximates to its tolerance) and
checks for a collision at the end of each control period. Only circle obstacles (and
clusters of circles) and the default controller (no steering filter, no slow-downs), grid
force source and axis-only HIMM update are supported; anything else is rejected with an
error naming the key.

Run it: ``python benches/numpy_reference.py [scenario.toml]`` prints the outcome and the
main metrics; ``benches/python_bench.py`` times it against ``vff.run``.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

__all__ = ["Params", "ReferenceResult", "params_from_dict", "load", "run"]

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SCENARIO = ROOT / "scenarios" / "paper-fig2b.toml"

#: Keys whose non-default values this reference does not model.
_UNSUPPORTED = {
    "controller.steer_filter_tau": None,
    "controller.turn_slowdown": False,
    "controller.slowdown_repulsion": None,
    "vff.force_source": "grid",
    "grid.conical": False,
    "grid.update": "axis",
    "grid.decay_amount": None,
    "sensor.noise_std": 0.0,
    "sensor.miss_probability": 0.0,
    "sim.mode": "sampled",
    "sensor.kind": "ideal",
}


@dataclass
class Params:
    """Everything the loop needs, SI units."""

    start: tuple[float, float, float]
    radius: float
    target: tuple[float, float]
    tolerance: float
    k1: float
    k2: float
    v_max: float
    omega_max: float
    fct: float
    fcr: float
    window: int
    min_distance: float
    rays: int
    max_range: float
    cell_size: float
    cv_max: int
    increment: int
    decrement: int
    margin: float
    period: float
    t_max: float
    stuck_time: float
    stuck_distance: float
    after_arrival: float
    zigzag_threshold: float
    centers: np.ndarray  # (m, 2) circle centres, m
    radii: np.ndarray  # (m,) circle radii, m


@dataclass
class ReferenceResult:
    """The outcome, the trajectory samples and the final grid of a reference run."""

    outcome: str
    outcome_time: float
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    grid: np.ndarray
    grid_extent: tuple[float, float, float, float]
    metrics: dict[str, float] = field(default_factory=dict)


def _get(d: dict[str, Any], dotted: str, default: Any) -> Any:
    node: Any = d
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return default
        node = node[part]
    return node


def _circles(d: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    centers: list[list[float]] = []
    radii: list[float] = []

    def add(shape: dict[str, Any], where: str) -> None:
        kind = shape.get("kind")
        if kind == "circle":
            if "velocity" in shape or "waypoints" in shape:
                raise ValueError(f"{where}: moving obstacles are not supported by the reference")
            centers.append([float(c) for c in shape["center"]])
            radii.append(float(shape["radius"]))
        elif kind == "cluster":
            for j, s in enumerate(shape.get("shapes", [])):
                add(s, f"{where}.shapes[{j}]")
        else:
            raise ValueError(f"{where}.kind = {kind!r}: the reference supports circles only")

    for i, ob in enumerate(_get(d, "world.obstacles", [])):
        add(ob, f"world.obstacles[{i}]")
    if _get(d, "world.map", None) is not None:
        raise ValueError("world.map: ROS maps are not supported by the reference")
    return np.array(centers, dtype=float).reshape(-1, 2), np.array(radii, dtype=float)


def params_from_dict(d: dict[str, Any]) -> Params:
    """The loop's parameters from a scenario dict (TOML layout), with vff's defaults."""
    for key, default in _UNSUPPORTED.items():
        value = _get(d, key, default)
        if value != default:
            raise ValueError(f"{key} = {value!r}: the numpy reference supports only {default!r}")
    centers, radii = _circles(d)
    start = [float(v) for v in _get(d, "robot.start", [0.0, 0.0, 0.0])]
    target = [float(v) for v in _get(d, "target.position", None)]
    return Params(
        start=(start[0], start[1], start[2]),
        radius=float(_get(d, "robot.radius", 0.15)),
        target=(target[0], target[1]),
        tolerance=float(_get(d, "target.tolerance", 0.1)),
        k1=float(_get(d, "controller.k1", 0.5)),
        k2=float(_get(d, "controller.k2", 3.0)),
        v_max=float(_get(d, "controller.v_max", 0.3)),
        omega_max=float(_get(d, "controller.omega_max", 2.0)),
        fct=float(_get(d, "vff.fct", 1.0)),
        fcr=float(_get(d, "vff.fcr", 0.01)),
        window=int(_get(d, "vff.window", 33)),
        min_distance=float(_get(d, "vff.min_distance", 0.05)),
        rays=int(_get(d, "sensor.count", 12)),
        max_range=float(_get(d, "sensor.max_range", 6.0)),
        cell_size=float(_get(d, "grid.cell_size", 0.1)),
        cv_max=int(_get(d, "grid.cv_max", 15)),
        increment=int(_get(d, "grid.increment", 3)),
        decrement=int(_get(d, "grid.decrement", 1)),
        margin=float(_get(d, "grid.margin", 2.0)),
        period=float(_get(d, "sim.control_period", 0.05)),
        t_max=float(_get(d, "sim.t_max", 120.0)),
        stuck_time=float(_get(d, "sim.stuck_time", 20.0)),
        stuck_distance=float(_get(d, "sim.stuck_distance", 0.05)),
        after_arrival=float(_get(d, "sim.after_arrival", 2.0)),
        zigzag_threshold=float(_get(d, "sim.zigzag_threshold", 0.1)),
        centers=centers,
        radii=radii,
    )


def load(path: str | Path = DEFAULT_SCENARIO) -> Params:
    """The parameters of a scenario file."""
    with open(path, "rb") as f:
        return params_from_dict(tomllib.load(f))


def wrap(a: float) -> float:
    """``a`` wrapped into (-pi, pi]."""
    r = math.fmod(a + math.pi, 2.0 * math.pi)
    if r <= 0.0:
        r += 2.0 * math.pi
    return r - math.pi


class Grid:
    """The certainty grid: int16 CVs, shape (height, width), row 0 at the lowest y."""

    def __init__(self, p: Params) -> None:
        cs = p.cell_size
        xs = [p.start[0], p.target[0]]
        ys = [p.start[1], p.target[1]]
        if len(p.radii):
            xs += [
                float((p.centers[:, 0] - p.radii).min()),
                float((p.centers[:, 0] + p.radii).max()),
            ]
            ys += [
                float((p.centers[:, 1] - p.radii).min()),
                float((p.centers[:, 1] + p.radii).max()),
            ]
        lo = np.array([min(xs), min(ys)]) - p.margin
        hi = np.array([max(xs), max(ys)]) + p.margin
        self.origin = np.floor(lo / cs) * cs
        self.width = max(1, int(math.ceil((hi[0] - self.origin[0]) / cs - 1e-9)))
        self.height = max(1, int(math.ceil((hi[1] - self.origin[1]) / cs - 1e-9)))
        self.cs = cs
        self.cells = np.zeros((self.height, self.width), dtype=np.int16)
        self.p = p

    def extent(self) -> tuple[float, float, float, float]:
        ox, oy = float(self.origin[0]), float(self.origin[1])
        return (ox, ox + self.width * self.cs, oy, oy + self.height * self.cs)

    def ray_cells(
        self, x: float, y: float, bearing: float, length: float
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """Columns and rows of the cells the segment crosses, in order, clipped at the map's
        edge, and whether the end point's cell was reached (the segment did not leave the
        map). Then the last cell contains the end point (a point on a boundary belongs to
        the cell beyond)."""
        gx = (x - self.origin[0]) / self.cs
        gy = (y - self.origin[1]) / self.cs
        t_end = length / self.cs
        dx, dy = math.cos(bearing), math.sin(bearing)
        crossings = [np.array([0.0])]
        for g, d in ((gx, dx), (gy, dy)):
            if d > 0.0:
                k = np.arange(math.floor(g) + 1, math.floor(g + t_end * d) + 1)
            elif d < 0.0:
                k = np.arange(math.ceil(g) - 1, math.ceil(g + t_end * d) - 1, -1)
            else:
                continue
            crossings.append((k - g) / d)
        ts = np.sort(np.concatenate(crossings))
        ts = ts[ts <= t_end]
        # The piece after each crossing: its cell is that of a point just past the crossing.
        keep = np.append(np.diff(ts) > 1e-9, True)  # a corner crossing steps diagonally
        ts = ts[keep]
        probe = ts + 1e-7
        probe[0] = 0.0
        ix = np.floor(gx + probe * dx).astype(np.int64)
        iy = np.floor(gy + probe * dy).astype(np.int64)
        inside = (ix >= 0) & (ix < self.width) & (iy >= 0) & (iy < self.height)
        if not inside.all():
            n = int(np.argmin(inside))  # the traversal ends where it leaves the map
            return ix[:n], iy[:n], False
        return ix, iy, True

    def update(self, x: float, y: float, bearing: float, rng: float | None) -> None:
        """The HIMM update of one reading (``rng`` None: no echo)."""
        p = self.p
        length = p.max_range if rng is None else rng
        ix, iy, complete = self.ray_cells(x, y, bearing, length)
        if ix.size == 0:
            return
        if rng is not None and complete:
            cx, cy = ix[:-1], iy[:-1]
            self.cells[iy[-1], ix[-1]] = min(
                int(self.cells[iy[-1], ix[-1]]) + p.increment, p.cv_max
            )
        else:
            cx, cy = ix, iy
        self.cells[cy, cx] = np.maximum(self.cells[cy, cx] - p.decrement, 0)

    def repulsion(self, x: float, y: float) -> np.ndarray:
        """The repulsive force of the active window on a robot at (x, y)."""
        p = self.p
        half = p.window // 2
        gx = math.floor((x - self.origin[0]) / self.cs)
        gy = math.floor((y - self.origin[1]) / self.cs)
        ix0, ix1 = max(gx - half, 0), min(gx + half, self.width - 1) + 1
        iy0, iy1 = max(gy - half, 0), min(gy + half, self.height - 1) + 1
        if ix0 >= ix1 or iy0 >= iy1:
            return np.zeros(2)
        c = self.cells[iy0:iy1, ix0:ix1].astype(float)
        dx = x - (self.origin[0] + (np.arange(ix0, ix1) + 0.5) * self.cs)
        dy = y - (self.origin[1] + (np.arange(iy0, iy1) + 0.5) * self.cs)
        d2 = dx[None, :] ** 2 + dy[:, None] ** 2
        ok = (c > 0) & (d2 >= 1e-18)
        w = np.where(
            ok, c / (np.maximum(d2, p.min_distance**2) * np.sqrt(np.where(ok, d2, 1.0))), 0.0
        )
        return p.fcr * np.array([float((w * dx[None, :]).sum()), float((w * dy[:, None]).sum())])


def ray_cast(p: Params, x: float, y: float, bearings: np.ndarray) -> np.ndarray:
    """Distance to the first circle along each bearing (m), inf when none within range."""
    if len(p.radii) == 0:
        return np.full(len(bearings), np.inf)
    u = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)  # (n, 2)
    f = np.array([x, y]) - p.centers  # (m, 2)
    b = u @ f.T  # (n, m)
    c = (f * f).sum(axis=1) - p.radii**2  # (m,)
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    t = np.where(disc >= 0.0, -b - root, np.inf)
    t = np.where(t >= 0.0, t, np.where((disc >= 0.0) & (c <= 0.0), 0.0, np.inf))
    d = t.min(axis=1)
    return np.where(d <= p.max_range, d, np.inf)


def clearance(p: Params, x: float, y: float) -> float:
    if len(p.radii) == 0:
        return math.inf
    return float((np.hypot(p.centers[:, 0] - x, p.centers[:, 1] - y) - p.radii).min() - p.radius)


def run(p: Params) -> ReferenceResult:
    """Run the sampled loop to its outcome."""
    grid = Grid(p)
    step = 2.0 * math.pi / p.rays
    angles = np.sort(np.array([wrap(step * k) for k in range(p.rays)]))
    tx, ty = p.target
    x, y, th = p.start
    arrived = False
    arrival: float | None = None
    best = math.inf
    last_progress = 0.0
    rows: list[tuple[float, float, float, float, float, float]] = []
    outcome, outcome_time = "timeout", p.t_max
    k = 0
    while True:
        t = k * p.period
        heading = wrap(th)
        # 1-2. Sense and map.
        bearings = heading + angles
        ranges = ray_cast(p, x, y, bearings)
        for b, r in zip(bearings.tolist(), ranges.tolist()):
            grid.update(x, y, b, None if math.isinf(r) else r)
        # 3-4. Force and steering law, with the arrival latch.
        if arrived or math.hypot(tx - x, ty - y) <= p.tolerance:
            arrived = True
            v = omega = 0.0
        else:
            to = np.array([tx - x, ty - y])
            n = float(np.hypot(*to))
            att = to * (p.fct / n) if n >= 1e-9 else np.zeros(2)
            r_vec = grid.repulsion(x, y) + att
            r_mag = float(np.hypot(*r_vec))
            if r_mag == 0.0 or not math.isfinite(r_mag):
                v = omega = 0.0
            else:
                beta = math.atan2(r_vec[1], r_vec[0])
                omega = min(max(p.k2 * wrap(beta - heading), -p.omega_max), p.omega_max)
                v = min(p.k1 * r_mag, p.v_max)
        if arrived and arrival is None:
            arrival = t
        rows.append((t, x, y, heading, v, omega))
        # Outcome checks, as the simulator's.
        d = math.hypot(tx - x, ty - y)
        if arrival is not None:
            if t >= arrival + p.after_arrival:
                outcome, outcome_time = "reached", arrival
                break
        else:
            if d < best - p.stuck_distance:
                best, last_progress = d, t
            elif t - last_progress > p.stuck_time:
                outcome, outcome_time = "stuck", t
                break
            if t >= p.t_max:
                outcome, outcome_time = "timeout", t
                break
        # 5. Hold the command for one period: the exact arc.
        dt = (k + 1) * p.period - t
        if abs(omega) > 1e-12:
            x += v / omega * (math.sin(th + omega * dt) - math.sin(th))
            y -= v / omega * (math.cos(th + omega * dt) - math.cos(th))
        else:
            x += v * math.cos(th) * dt
            y += v * math.sin(th) * dt
        th += omega * dt
        k += 1
        if clearance(p, x, y) <= 0.0:
            rows.append((k * p.period, x, y, wrap(th), 0.0, 0.0))
            outcome, outcome_time = "collided", k * p.period
            break
    a = np.array(rows)
    res = ReferenceResult(
        outcome=outcome,
        outcome_time=outcome_time,
        t=a[:, 0],
        x=a[:, 1],
        y=a[:, 2],
        theta=a[:, 3],
        v=a[:, 4],
        omega=a[:, 5],
        grid=grid.cells.astype(np.uint8),
        grid_extent=grid.extent(),
    )
    res.metrics = _metrics(p, res, arrival)
    return res


def _metrics(p: Params, r: ReferenceResult, arrival: float | None) -> dict[str, float]:
    ds = np.hypot(np.diff(r.x), np.diff(r.y))
    path = float(ds.sum())
    to_arrival = float(ds[r.t[1:] <= arrival].sum()) if arrival is not None else path
    straight = math.hypot(p.target[0] - p.start[0], p.target[1] - p.start[1])
    shortest = straight - p.tolerance if arrival is not None else straight
    sig = r.omega[np.abs(r.omega) > p.zigzag_threshold]
    reversals = float(np.count_nonzero(np.diff(np.sign(sig)) != 0))
    return {
        "time_to_goal": float(arrival) if arrival is not None else math.nan,
        "path_length": path,
        "path_ratio": to_arrival / shortest if shortest > 0 else math.nan,
        "turn_reversals": reversals,
        "zigzag_index": reversals / path if path > 0 else 0.0,
        "final_distance": math.hypot(p.target[0] - r.x[-1], p.target[1] - r.y[-1]),
    }


def main(argv: list[str]) -> int:
    path = argv[1] if len(argv) > 1 else DEFAULT_SCENARIO
    res = run(load(path))
    print(f"{Path(path).stem}: {res.outcome} at {res.outcome_time:.2f} s, {len(res.t)} samples")
    for k, v in res.metrics.items():
        print(f"  {k}: {v:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
