//! `vff.Scenario`: an immutable, validated scenario and the simulation setup built from it.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use numpy::IntoPyArray;
use numpy::ndarray::Array2;

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyMapping, PyTuple};
use vff_core::Vec2;
use vff_core::rosmap::{CellClass, OccupancyMap};
use vff_core::scenario::{Scenario, builtin_names};
use vff_core::sim::Setup;
use vff_core::world::Geometry;

use crate::convert::{table, table_to_dict, to_toml};
use vff_io::load::{LoadError, MapContext};

use crate::errors::{VffError, guard, map_error, os_error, scenario_error, scenario_error_at};

/// A scenario: robot, target, world and every parameter, validated.
///
/// Immutable: `with_overrides` returns a new scenario. Construction runs every check the
/// `vff check` command runs (schema, types, ranges, start and target clear of obstacles),
/// so a `Scenario` that exists can run. Picklable (the TOML text travels), so it can be sent
/// to worker processes; a ROS map named by `world.map` is loaded again where it is unpickled.
#[pyclass(name = "Scenario", module = "vff._native", frozen)]
pub struct PyScenario {
    /// The scenario data.
    pub(crate) inner: Scenario,
    /// The setup built from it (world, configs), shared by every run.
    pub(crate) setup: Setup,
    /// The name when the scenario has no `name` key: the file's stem or the built-in's name.
    fallback_name: String,
    /// Where `world.map` is resolved from (the file's folder and the map it wrote).
    context: MapContext,
    /// The loaded map, for `obstacles()`.
    map: Option<Arc<OccupancyMap>>,
}

impl PyScenario {
    /// Validate `inner` (loading its map, if any) and build its setup.
    fn build(
        py: Python<'_>,
        inner: Scenario,
        fallback_name: String,
        base: PathBuf,
        file_map: Option<String>,
    ) -> PyResult<Self> {
        let context = MapContext { base, file_map };
        let map = context
            .load_map(&inner, inner.file_name())
            .map_err(|e| match e {
                LoadError::Map { error, .. } => map_error(py, &error),
                other => VffError::new_err(other.to_string()),
            })?
            .map(|(map, _)| map);
        let setup = inner
            .to_setup_with_map(map.as_ref())
            .map_err(|e| scenario_error(py, &e))?;
        Ok(Self {
            inner,
            setup,
            fallback_name,
            context,
            map: map.map(Arc::new),
        })
    }

    /// Parse `text` (named `file` in messages) and build it.
    fn parse(
        py: Python<'_>,
        text: &str,
        file: &str,
        fallback_name: String,
        base: PathBuf,
    ) -> PyResult<Self> {
        let inner = Scenario::from_toml_str(text, file).map_err(|e| scenario_error(py, &e))?;
        let file_map = inner.world.map.clone();
        Self::build(py, inner, fallback_name, base, file_map)
    }

    /// The scenario's name: its `name` key, else the file's stem or the built-in's name.
    pub(crate) fn display_name(&self) -> String {
        match self.inner.name.as_deref() {
            Some(n) if !n.trim().is_empty() => n.trim().to_owned(),
            _ => self.fallback_name.clone(),
        }
    }

    fn toml_text(&self, py: Python<'_>) -> PyResult<String> {
        self.inner
            .to_toml_string()
            .map_err(|e| scenario_error(py, &e))
    }
}

/// The stem of a file label (`dir/mine.toml` -> `mine`), or the label itself.
fn stem_of(label: &str) -> String {
    Path::new(label)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| label.to_owned())
}

#[pymethods]
impl PyScenario {
    /// The built-in scenario `name` (see `vff.list_scenarios()`).
    #[staticmethod]
    fn builtin(py: Python<'_>, name: &str) -> PyResult<Self> {
        guard(|| {
            let Some(text) = vff_core::scenario::builtin(name) else {
                let names: Vec<&str> = builtin_names().collect();
                return Err(PyValueError::new_err(format!(
                    "no built-in scenario `{name}`; the built-ins are: {}",
                    names.join(", ")
                )));
            };
            Self::parse(
                py,
                text,
                &format!("{name}.toml"),
                name.to_owned(),
                PathBuf::new(),
            )
        })
    }

    /// The worlds of benchmark suite `name` (`"barn"`, `"tb3"`, `"classic"`, `"generated"`
    /// or `"generated:count=20,seed=7"`) as scenarios, in the suite's order, each with the
    /// suite's rules (start, goal, success radius, time limit, robot radius).
    #[staticmethod]
    fn suite(py: Python<'_>, name: &str) -> PyResult<Vec<Self>> {
        guard(|| {
            let suite: vff_io::bench::Suite = name.parse().map_err(PyValueError::new_err)?;
            let worlds = suite.worlds().map_err(crate::errors::VffError::new_err)?;
            worlds
                .into_iter()
                .map(|w| {
                    let fallback = format!("{}-{}", w.suite, w.world);
                    let file_map = w.scenario.world.map.clone();
                    Self::build(py, w.scenario, fallback, PathBuf::new(), file_map)
                })
                .collect()
        })
    }

    /// Read the scenario file at `path` (str or os.PathLike). A `world.map` it names is
    /// resolved relative to the file's folder.
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        guard(|| {
            let label = path.display().to_string();
            let bytes = vff_io::load::read_limited(
                &path,
                vff_io::load::MAX_SCENARIO_BYTES,
                "a scenario file",
            )
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::FileTooLarge {
                    scenario_error_at(py, &label, "", e.to_string())
                } else {
                    os_error(&path, &e)
                }
            })?;
            let text = String::from_utf8(bytes).map_err(|e| {
                // `L:C: not UTF-8 text (...)`: the place as attributes, the rest as message.
                let place = vff_io::load::utf8_error_text(e.as_bytes(), &e.utf8_error());
                let mut parts = place.splitn(3, ':');
                let line = parts.next().and_then(|l| l.parse().ok());
                let column = parts.next().and_then(|c| c.parse().ok());
                let message = parts.next().unwrap_or("").trim().to_owned();
                scenario_error(
                    py,
                    &vff_core::scenario::ScenarioError {
                        file: label.clone(),
                        line,
                        column,
                        key: String::new(),
                        value: None,
                        message,
                        kind: vff_core::scenario::ScenarioErrorKind::Syntax,
                    },
                )
            })?;
            let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
            let base = std::path::absolute(&base).unwrap_or(base);
            Self::parse(py, &text, &label, stem_of(&label), base)
        })
    }

    /// Parse scenario TOML `text`; `name` is the file name error messages use. A
    /// `world.map` is resolved relative to the current directory.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<string>"))]
    fn from_toml_str(py: Python<'_>, text: &str, name: &str) -> PyResult<Self> {
        guard(|| Self::parse(py, text, name, stem_of(name), PathBuf::new()))
    }

    /// Build a scenario from a dict shaped like the TOML file (`{"target": {"position":
    /// [1.0, 2.0]}, ...}`), as `to_dict()` returns. Errors name the key path; their
    /// line and column refer to the TOML text of the dict (`to_toml()`), file `<dict>`.
    /// A `world.map` is resolved relative to the current directory.
    #[staticmethod]
    fn from_dict(py: Python<'_>, d: &Bound<'_, PyAny>) -> PyResult<Self> {
        guard(|| {
            let map = d.cast::<PyMapping>().map_err(|_| {
                PyTypeError::new_err(format!(
                    "from_dict expects a mapping (dict), got `{}`",
                    d.get_type()
                        .name()
                        .map_or_else(|_| "?".to_owned(), |n| n.to_string())
                ))
            })?;
            let t = table(map, "")?;
            let text = toml::to_string(&t).map_err(|e| {
                PyValueError::new_err(format!("the dict cannot be written as TOML: {e}"))
            })?;
            Self::parse(py, &text, "<dict>", "<dict>".to_owned(), PathBuf::new())
        })
    }

    /// A new scenario with `overrides` applied in order: `{"controller.k1": 7.0,
    /// "sim.mode": "continuous", "world.obstacles[0].radius": 0.3}`. Keys are dotted TOML
    /// key paths; values are bool, int, float, str, lists and dicts of them. An unknown key
    /// raises `ScenarioError` whose message suggests the nearest key. A `world.map` set
    /// here is resolved relative to the current directory (as `vff run --set` does).
    fn with_overrides(&self, py: Python<'_>, overrides: &Bound<'_, PyAny>) -> PyResult<Self> {
        guard(|| {
            let map = overrides.cast::<PyMapping>().map_err(|_| {
                PyTypeError::new_err(
                    "with_overrides expects a mapping of dotted key paths to values, e.g. \
                     {\"controller.k1\": 7.0}",
                )
            })?;
            let mut inner = self.inner.clone();
            for item in map.items()?.iter() {
                let (key, value): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
                let key: String = key.extract().map_err(|_| {
                    PyTypeError::new_err(format!(
                        "override keys must be str key paths like \"controller.k1\", got {}",
                        key.repr()
                            .map_or_else(|_| "?".to_owned(), |r| r.to_string())
                    ))
                })?;
                let text = to_toml(&value, &key)?.to_string();
                inner
                    .set_override(&key, &text)
                    .map_err(|e| scenario_error(py, &e))?;
            }
            Self::build(
                py,
                inner,
                self.fallback_name.clone(),
                self.context.base.clone(),
                self.context.file_map.clone(),
            )
        })
    }

    /// The scenario as a dict shaped like the TOML file (only the keys that are set).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let t = toml::Table::try_from(&self.inner).map_err(|e| {
                PyValueError::new_err(format!("the scenario cannot be converted: {e}"))
            })?;
            table_to_dict(py, &t)
        })
    }

    /// The scenario as TOML text; `from_toml_str` of it gives an equal scenario.
    fn to_toml(&self, py: Python<'_>) -> PyResult<String> {
        guard(|| self.toml_text(py))
    }

    /// As `to_toml`, with a relative `world.map` made absolute by the loader's path rule, so
    /// the text finds its map from any working directory (for tasks run elsewhere).
    fn _portable_toml(&self, py: Python<'_>) -> PyResult<String> {
        guard(|| {
            let mut inner = self.inner.clone();
            inner.world.map = self.context.portable_map(&inner);
            inner.to_toml_string().map_err(|e| scenario_error(py, &e))
        })
    }

    /// The world at `t = 0` as plain Python data, for drawing: one dict per shape of each
    /// `world.obstacles` entry, in order, then one for the loaded map (if any).
    ///
    /// Every dict has `kind`, `obstacle` (the index in `world.obstacles`, or None for the
    /// map), `name` and `moving` (a moving obstacle is placed at `t = 0`). By kind:
    /// `circle`: `center` (x, y), `radius`; `rectangle`: `center`, `half_extents`,
    /// `rotation` (rad) and `corners` (4 x 2 array, counter-clockwise); `segment`,
    /// `polyline` (with `closed`), `convex_polygon`, `polygon`: `points` (n x 2 array, m);
    /// `map`: `occupancy` (int8 array of shape (height, width), row 0 at the lowest y; -1
    /// unknown, 0..100), `occupied` (bool array, the cells that are obstacles in the world:
    /// occupied, and unknown ones when `world.unknown_is_obstacle`), `extent` (xmin, xmax,
    /// ymin, ymax in the map's frame), `origin` (x, y, yaw) and `resolution` (m).
    fn obstacles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        guard(|| {
            let out = PyList::empty(py);
            let points = |pts: &[Vec2], d: Vec2| {
                let mut a = Array2::<f64>::zeros((pts.len(), 2));
                for (i, p) in pts.iter().enumerate() {
                    a[[i, 0]] = p.x + d.x;
                    a[[i, 1]] = p.y + d.y;
                }
                a.into_pyarray(py)
            };
            let written = self.inner.world.obstacles.len();
            for (i, ob) in self
                .setup
                .world
                .obstacles()
                .iter()
                .take(written)
                .enumerate()
            {
                let pose = ob.pose_at(0.0);
                let d = Vec2::new(pose.x, pose.y);
                for shape in ob.shapes() {
                    let item = PyDict::new(py);
                    item.set_item("obstacle", i)?;
                    item.set_item("name", ob.name())?;
                    item.set_item("moving", !ob.motion().is_static())?;
                    match shape.geometry() {
                        Geometry::Circle { center, radius } => {
                            item.set_item("kind", "circle")?;
                            item.set_item("center", (center.x + d.x, center.y + d.y))?;
                            item.set_item("radius", *radius)?;
                        }
                        Geometry::Rectangle {
                            center,
                            half_extents,
                            rotation,
                        } => {
                            let (sn, cs) = rotation.sin_cos();
                            let ex = Vec2::new(cs, sn) * half_extents.x;
                            let ey = Vec2::new(-sn, cs) * half_extents.y;
                            let c = center + d;
                            item.set_item("kind", "rectangle")?;
                            item.set_item("center", (c.x, c.y))?;
                            item.set_item("half_extents", (half_extents.x, half_extents.y))?;
                            item.set_item("rotation", *rotation)?;
                            let corners = [c - ex - ey, c + ex - ey, c + ex + ey, c - ex + ey];
                            item.set_item("corners", points(&corners, Vec2::zeros()))?;
                        }
                        Geometry::Segment { a, b } => {
                            item.set_item("kind", "segment")?;
                            item.set_item("points", points(&[*a, *b], d))?;
                        }
                        Geometry::Polyline { points: p, closed } => {
                            item.set_item("kind", "polyline")?;
                            item.set_item("points", points(p, d))?;
                            item.set_item("closed", *closed)?;
                        }
                        Geometry::ConvexPolygon { points: p } => {
                            item.set_item("kind", "convex_polygon")?;
                            item.set_item("points", points(p, d))?;
                        }
                        Geometry::Polygon { points: p } => {
                            item.set_item("kind", "polygon")?;
                            item.set_item("points", points(p, d))?;
                        }
                    }
                    out.append(item)?;
                }
            }
            if let Some(m) = self.map.as_deref() {
                let (w, h) = (m.width(), m.height());
                let unknown = self.inner.world.unknown_is_obstacle.unwrap_or(false);
                let mut occupancy = Array2::<i8>::zeros((h, w));
                let mut occupied = Array2::<bool>::from_elem((h, w), false);
                for iy in 0..h {
                    for ix in 0..w {
                        occupancy[[iy, ix]] = m.value(ix, iy).unwrap_or(-1);
                        occupied[[iy, ix]] = match m.class(ix, iy) {
                            Some(CellClass::Occupied) => true,
                            Some(CellClass::Unknown) => unknown,
                            _ => false,
                        };
                    }
                }
                let o = m.origin();
                let r = m.resolution();
                let item = PyDict::new(py);
                item.set_item("kind", "map")?;
                item.set_item("obstacle", py.None())?;
                item.set_item("name", self.inner.world.map.as_deref().unwrap_or(""))?;
                item.set_item("moving", false)?;
                item.set_item("occupancy", occupancy.into_pyarray(py))?;
                item.set_item("occupied", occupied.into_pyarray(py))?;
                item.set_item("extent", (o.x, o.x + w as f64 * r, o.y, o.y + h as f64 * r))?;
                item.set_item("origin", (o.x, o.y, o.theta))?;
                item.set_item("resolution", r)?;
                out.append(item)?;
            }
            Ok(out)
        })
    }

    /// The scenario's name: its `name` key, else the file's stem or the built-in's name.
    #[getter]
    fn name(&self) -> String {
        self.display_name()
    }

    /// The file name messages use: the path, `NAME.toml` for a built-in, `<string>`,
    /// `<dict>`.
    #[getter]
    fn file(&self) -> String {
        self.inner.file_name().to_owned()
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyScenario>()
            .is_ok_and(|o| o.get().inner == self.inner)
    }

    /// Scenarios compare by value and are not hashable (like dicts).
    #[classattr]
    const __hash__: Option<Py<PyAny>> = None;

    fn __repr__(&self) -> String {
        format!("Scenario({:?})", self.display_name())
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let restore = py.get_type::<PyScenario>().getattr("_restore")?;
            let args = (
                self.toml_text(py)?,
                self.inner.file_name().to_owned(),
                self.fallback_name.clone(),
                self.context.base.clone(),
                self.context.file_map.clone(),
            );
            PyTuple::new(py, [restore, args.into_pyobject(py)?.into_any()])
        })
    }

    /// Rebuild a pickled scenario (see `__reduce__`).
    #[staticmethod]
    fn _restore(
        py: Python<'_>,
        text: &str,
        file: &str,
        fallback_name: String,
        base: PathBuf,
        file_map: Option<String>,
    ) -> PyResult<Self> {
        guard(|| {
            let inner = Scenario::from_toml_str(text, file).map_err(|e| scenario_error(py, &e))?;
            Self::build(py, inner, fallback_name, base, file_map)
        })
    }
}
