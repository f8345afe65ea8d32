"""Type stubs of the native extension module ``vff._native`` (crates/vff-py).

Units are SI: metres, seconds, radians.
"""

import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, ClassVar, Literal, TypedDict, Union

import numpy as np
import numpy.typing as npt
import pandas as pd

__version__: str

#: A TOML-representable Python value: what a scenario key can be set to (numpy scalars and
#: arrays convert through their ``tolist()``).
TomlValue = Union[
    bool, int, float, str, np.generic, npt.NDArray[Any], Sequence[Any], Mapping[str, Any]
]

#: How a run ended.
Outcome = Literal["reached", "collided", "timeout", "stuck"]

class Metrics(TypedDict):
    """A run's metrics (``RunResult.metrics``), the ``vff`` command's names; SI units.
    NaN where a metric has no value (``time_to_goal`` of a run that did not reach)."""

    time_to_goal: float
    duration: float
    path_length: float
    straight_line: float
    path_ratio: float
    min_clearance: float
    mean_clearance: float
    total_turning: float
    turn_reversals: float
    zigzag_index: float
    max_distance_after_arrival: float
    final_distance: float
    readings: float
    readings_per_second: float
    sensing_fraction: float
    mean_speed: float

class Stats(TypedDict):
    """Integrator statistics of a run (``RunResult.stats``)."""

    nfev: int
    naccept: int
    nreject: int

class ShapeDict(TypedDict, total=False):
    """One shape of :meth:`Scenario.obstacles` (keys by ``kind``; m and rad, at t = 0)."""

    kind: Literal[
        "circle", "rectangle", "segment", "polyline", "convex_polygon", "polygon", "map"
    ]
    #: Index in ``world.obstacles``; None for the map.
    obstacle: int | None
    name: str
    moving: bool
    center: tuple[float, float]
    radius: float
    half_extents: tuple[float, float]
    rotation: float
    #: A rectangle's corners, shape (4, 2), counter-clockwise.
    corners: npt.NDArray[np.float64]
    #: Vertices, shape (n, 2).
    points: npt.NDArray[np.float64]
    closed: bool
    #: The map's values, shape (height, width), row 0 at the lowest y: -1 unknown, 0..100.
    occupancy: npt.NDArray[np.int8]
    #: The map's cells that are obstacles in the world, shape (height, width).
    occupied: npt.NDArray[np.bool_]
    #: ``(xmin, xmax, ymin, ymax)`` of the map in its own frame (rotated by origin's yaw).
    extent: tuple[float, float, float, float]
    origin: tuple[float, float, float]
    resolution: float

class Histogram(TypedDict):
    """VFH+'s polar histograms of a run (``RunResult.histogram``), one row per 0.25 s."""

    #: Times, s, shape (n,).
    t: npt.NDArray[np.float64]
    #: The robot's pose at each, m and rad, shape (n,).
    x: npt.NDArray[np.float64]
    y: npt.NDArray[np.float64]
    theta: npt.NDArray[np.float64]
    #: The chosen world direction, rad (NaN: every direction blocked), shape (n,).
    direction: npt.NDArray[np.float64]
    #: Sector width, rad: sector k is centred on the world direction k * sector_width.
    sector_width: float
    #: The primary histogram, CV^2 units, shape (n, sectors).
    primary: npt.NDArray[np.float64]
    #: The masked histogram, True = blocked, shape (n, sectors).
    masked: npt.NDArray[np.bool_]

class VffError(Exception):
    """Root of the exceptions vff raises of its own."""

class ScenarioError(VffError):
    """A scenario is invalid; ``str(e)`` is ``file:line:column: key = value: message``."""

    #: Dotted key path, e.g. ``controller.k1`` or ``world.obstacles[2].radius`` (empty for
    #: syntax errors).
    key: str
    #: The file name; ``NAME.toml`` for a built-in, ``--set`` for an override, ``<string>``
    #: or the ``name`` given to ``from_toml_str``, ``<dict>`` for ``from_dict``.
    file: str
    #: 1-based line, if known.
    line: int | None
    #: 1-based column (characters), if known.
    column: int | None
    #: The value as written, if it was written.
    value: str | None
    #: What is wrong or what is allowed, e.g. ``expected a finite number >= 0``.
    message: str

class SimulationError(VffError):
    """The integrator failed (non-finite state, step-size underflow)."""

class RecordError(VffError):
    """The MCAP run log could not be written."""

    #: The log's path.
    path: str

class Scenario:
    """A validated, immutable scenario: robot, target, world and every parameter."""

    __hash__: ClassVar[None]  # type: ignore[assignment]

    @staticmethod
    def builtin(name: str) -> Scenario:
        """The built-in scenario ``name`` (see :func:`list_scenarios`); ValueError if unknown."""
    @staticmethod
    def suite(name: str) -> list[Scenario]:
        """The worlds of benchmark suite ``name`` (``barn``, ``tb3``, ``classic``,
        ``generated[:KEY=VALUE,...]``) as scenarios, in order, with the suite's rules."""
    @staticmethod
    def from_toml(path: str | os.PathLike[str]) -> Scenario:
        """Read a scenario file; ``world.map`` resolves relative to the file's folder."""
    @staticmethod
    def from_toml_str(text: str, name: str = "<string>") -> Scenario:
        """Parse scenario TOML ``text``; ``name`` is the file name in error messages."""
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> Scenario:
        """Build a scenario from a dict shaped like the TOML file (see :meth:`to_dict`)."""
    def with_overrides(self, overrides: Mapping[str, TomlValue]) -> Scenario:
        """A new scenario with dotted-key overrides applied in order."""
    def to_dict(self) -> dict[str, Any]:
        """The scenario as a dict shaped like the TOML file (only the keys that are set)."""
    def to_toml(self) -> str:
        """The scenario as TOML text."""
    def _portable_toml(self) -> str:
        """As ``to_toml``, with a relative ``world.map`` made absolute (the loader's path
        rule), so the text finds its map from any working directory."""
    def obstacles(self) -> list[ShapeDict]:
        """The world at t = 0 as plain data: one dict per shape of each ``world.obstacles``
        entry, then one of kind ``map`` for the loaded map's occupancy, if any."""
    @property
    def name(self) -> str:
        """Its ``name`` key, else the file's stem or the built-in's name."""
    @property
    def file(self) -> str:
        """The file name messages use (the path, ``NAME.toml``, ``<string>``, ``<dict>``)."""
    def __eq__(self, other: object) -> bool: ...
    def __reduce__(self) -> tuple[Any, ...]: ...

class RunResult:
    """The result of one run. Array attributes are fresh numpy copies."""

    @property
    def outcome(self) -> Outcome:
        """``"reached"``, ``"collided"``, ``"timeout"`` or ``"stuck"``."""
    @property
    def outcome_time(self) -> float:
        """When the outcome was decided, s."""
    @property
    def t(self) -> npt.NDArray[np.float64]:
        """Sample times, s."""
    @property
    def x(self) -> npt.NDArray[np.float64]:
        """x position, m."""
    @property
    def y(self) -> npt.NDArray[np.float64]:
        """y position, m."""
    @property
    def theta(self) -> npt.NDArray[np.float64]:
        """Heading, rad in (-pi, pi]."""
    @property
    def v(self) -> npt.NDArray[np.float64]:
        """Commanded speed, m/s."""
    @property
    def omega(self) -> npt.NDArray[np.float64]:
        """Commanded turn rate, rad/s."""
    @property
    def clearance(self) -> npt.NDArray[np.float64]:
        """Clearance of the robot's disc to the nearest obstacle, m (inf when none)."""
    @property
    def readings(self) -> pd.DataFrame:
        """Readings: ``t, angle, bearing, range`` (NaN: no echo), ``fresh, x, y, theta``."""
    @property
    def grid(self) -> npt.NDArray[np.uint8]:
        """Final certainty grid, shape (height, width), row 0 at the lowest y."""
    @property
    def grid_logodds(self) -> npt.NDArray[np.float32] | None:
        """Final grid's log-odds ``ln(p / (1 - p))`` that each cell is occupied
        (dimensionless), shape (height, width) oriented as ``grid``; an unknown cell holds
        exactly the prior's. None unless the grid keeps evidence (``grid.update = "bayes"``
        or ``grid.source = "truth"``)."""
    @property
    def grid_probability(self) -> npt.NDArray[np.float64] | None:
        """Probability ``1 / (1 + exp(-L))`` (0..1) that each cell of the final grid is
        occupied, shape (height, width); the prior's where unknown. None without evidence."""
    @property
    def grid_unknown(self) -> npt.NDArray[np.bool_] | None:
        """True where no reading reached the cell (log-odds exactly the prior's; it reads
        CV 0 like a free cell), shape (height, width). None without evidence."""
    @property
    def grid_extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the grid, m."""
    @property
    def histogram(self) -> Histogram:
        """VFH+'s histograms every 0.25 s (``navigator.method = "vfh+"``; empty for VFF)."""
    @property
    def metrics(self) -> Metrics:
        """The metrics, with the ``vff`` command's names."""
    @property
    def stats(self) -> Stats:
        """Integrator statistics: ``nfev``, ``naccept``, ``nreject``."""
    @property
    def scenario(self) -> Scenario:
        """The scenario that ran."""
    def sample(self, times: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Poses ``[x, y, theta]`` at ``times`` from the dense output, shape (n, 3)."""
    def to_pandas(self) -> pd.DataFrame:
        """The trajectory: ``t, x, y, theta, v, omega, clearance``."""

def run(
    sc: Scenario,
    *,
    record: str | os.PathLike[str] | None = None,
    live: str | None = None,
    speed: float | Literal["max"] | None = None,
) -> RunResult:
    """Run ``sc``; with ``record``, write its MCAP log to that path; with ``live``
    (``"HOST:PORT"``, e.g. ``"127.0.0.1:8765"``), stream it to the Foxglove app while it runs,
    ``speed`` times real time (default 1; ``"max"``: unpaced)."""

def run_many(
    scenarios: Iterable[Scenario],
    *,
    threads: int | None = None,
    record_dir: str | os.PathLike[str] | None = None,
) -> list[RunResult]:
    """Run all ``scenarios`` on Rust threads (None: one per core); input order kept.

    With ``record_dir``, each run's MCAP log goes to ``record_dir/NAME.mcap`` (NAME: the
    scenario's name made file-safe; ``NAME-2``, ... when names repeat). A log that cannot be
    written raises :class:`RecordError` (with ``path``)."""

def list_scenarios() -> list[str]:
    """The built-in scenarios' names."""

def _bench_run(sc: Scenario, n: int) -> float:
    """Run ``sc`` ``n`` times in Rust without building results; total wall time, s."""

def _bench(
    suites: list[str],
    overrides: list[tuple[str, str]],
    matrix: list[tuple[str, list[str]]],
    repeats: int,
    seed: int,
    threads: int | None,
    worlds: str | None,
) -> dict[str, list[Any]]:
    """Run a benchmark; the rows of ``runs.csv`` as columns (see :func:`vff.bench`)."""

def _bench_plan(
    suites: list[str],
    overrides: list[tuple[str, str]],
    matrix: list[tuple[str, list[str]]],
    repeats: int,
    seed: int,
    worlds: str | None,
) -> list[list[str]]:
    """Check a benchmark; for each suite, the names of the worlds it would run."""
