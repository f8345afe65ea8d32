//! `vff.RunResult`: a finished run as numpy arrays, pandas frames and dicts.

use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use vff_core::metrics::Sample;
use vff_core::sim::RunResult;

use crate::errors::guard;
use crate::scenario::PyScenario;

/// The result of one run: outcome, trajectory, readings, final grid, metrics.
///
/// Every array attribute is a fresh numpy copy; changing it changes nothing else.
#[pyclass(name = "RunResult", module = "vff._native", frozen)]
pub struct PyRunResult {
    pub(crate) inner: RunResult,
    pub(crate) scenario: Py<PyScenario>,
}

impl PyRunResult {
    /// The sector width of the scenario's VFH+ settings, rad (for an empty histogram).
    fn inner_sector_width(&self) -> f64 {
        vff_core::vfh::VfhParams::default().sector_width
    }

    fn column<'py>(
        &self,
        py: Python<'py>,
        f: impl Fn(&Sample) -> f64,
    ) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_iter(py, self.inner.samples.iter().map(f))
    }

    /// `f(ix, iy)` of every cell of the final grid, row-major like its cells (row 0 at the
    /// lowest y).
    fn per_cell<T>(&self, f: impl Fn(usize, usize) -> T) -> Vec<T> {
        let g = &self.inner.grid;
        (0..g.height())
            .flat_map(|iy| (0..g.width()).map(move |ix| (ix, iy)))
            .map(|(ix, iy)| f(ix, iy))
            .collect()
    }

    /// `values` (one per cell, row-major) as a (height, width) array, oriented as `grid`.
    fn grid_array<'py, T: numpy::Element>(
        &self,
        py: Python<'py>,
        values: Vec<T>,
    ) -> PyResult<Bound<'py, PyArray2<T>>> {
        let g = &self.inner.grid;
        let a = Array2::from_shape_vec((g.height(), g.width()), values)
            .map_err(|e| crate::errors::VffError::new_err(format!("grid shape: {e}")))?;
        Ok(a.into_pyarray(py))
    }

    /// A pandas DataFrame of `columns` (name, array) in order.
    fn frame<'py>(
        py: Python<'py>,
        columns: Vec<(&str, Bound<'py, PyAny>)>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let dict = PyDict::new(py);
        for (name, col) in columns {
            dict.set_item(name, col)?;
        }
        py.import("pandas")?.getattr("DataFrame")?.call1((dict,))
    }
}

#[pymethods]
impl PyRunResult {
    /// How the run ended: "reached", "collided", "timeout" or "stuck".
    #[getter]
    fn outcome(&self) -> &'static str {
        self.inner.outcome.name()
    }

    /// When the outcome was decided (first arrival, collision, ...), s.
    #[getter]
    fn outcome_time(&self) -> f64 {
        self.inner.outcome.time()
    }

    /// Sample times, s (every control update and the final state).
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.t)
    }

    /// Robot x position, m.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.x)
    }

    /// Robot y position, m.
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.y)
    }

    /// Heading, rad, wrapped into (-pi, pi].
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.theta)
    }

    /// Commanded forward speed, m/s.
    #[getter]
    fn v<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.v)
    }

    /// Commanded turn rate, rad/s.
    #[getter]
    fn omega<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.omega)
    }

    /// Clearance between the robot's disc and the nearest obstacle, m (inf when none).
    #[getter]
    fn clearance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.column(py, |s| s.clearance)
    }

    /// Every range reading, in order, as a pandas DataFrame with columns `t` (when it
    /// completed, s), `angle` (sensor angle in the robot frame, rad), `bearing` (world
    /// bearing of the beam, rad), `range` (m, NaN for no echo), `fresh` (True: every row
    /// is a reading as it was taken; the reading table's later extrapolated re-uses are not
    /// rows), and `x`, `y`, `theta`, the pose it was taken from.
    #[getter]
    fn readings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            let r = &self.inner.readings;
            let col = |f: &dyn Fn(&vff_core::sim::ReadingRecord) -> f64| {
                PyArray1::from_iter(py, r.iter().map(f)).into_any()
            };
            let fresh = PyArray1::from_iter(py, r.iter().map(|_| true)).into_any();
            Self::frame(
                py,
                vec![
                    ("t", col(&|r| r.t)),
                    ("angle", col(&|r| r.angle)),
                    ("bearing", col(&|r| r.bearing)),
                    ("range", col(&|r| r.range.unwrap_or(f64::NAN))),
                    ("fresh", fresh),
                    ("x", col(&|r| r.pose.x)),
                    ("y", col(&|r| r.pose.y)),
                    ("theta", col(&|r| r.pose.theta)),
                ],
            )
        })
    }

    /// The final certainty grid: uint8 certainty values, shape (height, width), row 0 at
    /// the lowest y (show it with `imshow(grid, origin="lower", extent=grid_extent)`).
    #[getter]
    fn grid<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        guard(|| self.grid_array(py, self.inner.grid.cells().to_vec()))
    }

    /// The final grid's evidence: the log-odds `L = ln(p / (1 - p))` that each cell is
    /// occupied (dimensionless, natural log), float32, shape (height, width), oriented as
    /// `grid`; an unknown cell holds exactly the prior's. `None` when the run's grid keeps no
    /// evidence (only `grid.update = "bayes"` and `grid.source = "truth"` do; the axis and
    /// cone updates cannot tell unknown from free).
    #[getter]
    fn grid_logodds<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f32>>>> {
        guard(|| {
            let g = &self.inner.grid;
            g.logodds()
                .map(|l| self.grid_array(py, l.to_vec()))
                .transpose()
        })
    }

    /// The final grid's probability that each cell is occupied, `1 / (1 + exp(-L))` of
    /// `grid_logodds` (0..1; the prior's for an unknown cell), float64, shape (height, width),
    /// oriented as `grid`; `None` when the grid keeps no evidence.
    #[getter]
    fn grid_probability<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        guard(|| {
            let g = &self.inner.grid;
            if g.logodds().is_none() {
                return Ok(None);
            }
            let p = self.per_cell(|ix, iy| g.probability(ix, iy).unwrap_or(f64::NAN));
            self.grid_array(py, p).map(Some)
        })
    }

    /// Where the final grid is unknown: bool, shape (height, width), oriented as `grid`, True
    /// where no reading has said anything about the cell (its log-odds are exactly the
    /// prior's; it reads CV 0 like a free cell). `None` when the grid keeps no evidence.
    #[getter]
    fn grid_unknown<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<bool>>>> {
        guard(|| {
            let g = &self.inner.grid;
            if g.logodds().is_none() {
                return Ok(None);
            }
            let u = self.per_cell(|ix, iy| g.is_unknown(ix, iy).unwrap_or(false));
            self.grid_array(py, u).map(Some)
        })
    }

    /// The grid's extent `(xmin, xmax, ymin, ymax)`, m.
    #[getter]
    fn grid_extent(&self) -> (f64, f64, f64, f64) {
        let g = &self.inner.grid;
        let o = g.origin();
        let s = g.cell_size();
        (
            o.x,
            o.x + g.width() as f64 * s,
            o.y,
            o.y + g.height() as f64 * s,
        )
    }

    /// VFH+'s polar histograms, kept every 0.25 s of a run with `navigator.method = "vfh+"`
    /// (empty arrays for VFF), as a dict: `t` (s, shape (n,)), `x`, `y`, `theta` (the pose,
    /// (n,)), `direction` (the chosen world direction, rad, NaN when every direction was
    /// blocked, (n,)), `sector_width` (rad; sector k is centred on the world direction
    /// k * sector_width), `primary` (the primary histogram, CV^2 units, float64 (n, sectors))
    /// and `masked` (bool (n, sectors), True = blocked).
    #[getter]
    fn histogram<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let h = &self.inner.histograms;
            let sectors = h.first().map_or(0, |f| f.primary.len());
            let d = PyDict::new(py);
            let col = |f: &dyn Fn(&vff_core::sim::HistogramFrame) -> f64| {
                PyArray1::from_iter(py, h.iter().map(f))
            };
            d.set_item("t", col(&|f| f.t))?;
            d.set_item("x", col(&|f| f.pose.x))?;
            d.set_item("y", col(&|f| f.pose.y))?;
            d.set_item("theta", col(&|f| f.pose.theta))?;
            d.set_item("direction", col(&|f| f.direction.unwrap_or(f64::NAN)))?;
            d.set_item(
                "sector_width",
                h.first()
                    .map_or(self.inner_sector_width(), |f| f.sector_width),
            )?;
            let primary: Vec<f64> = h
                .iter()
                .flat_map(|f| f.primary.iter().map(|&v| f64::from(v)))
                .collect();
            let masked: Vec<bool> = h.iter().flat_map(|f| f.masked.iter().copied()).collect();
            let shape = (h.len(), sectors);
            let err = |e: numpy::ndarray::ShapeError| {
                crate::errors::VffError::new_err(format!("histogram shape: {e}"))
            };
            d.set_item(
                "primary",
                Array2::from_shape_vec(shape, primary)
                    .map_err(err)?
                    .into_pyarray(py),
            )?;
            d.set_item(
                "masked",
                Array2::from_shape_vec(shape, masked)
                    .map_err(err)?
                    .into_pyarray(py),
            )?;
            Ok(d)
        })
    }

    /// The run's metrics, the same names and values as the `vff` command's.
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, value) in self.inner.metrics.fields() {
            d.set_item(name, value)?;
        }
        Ok(d)
    }

    /// Integrator statistics over the whole run: `nfev` (right-hand-side evaluations),
    /// `naccept` (accepted steps), `nreject` (rejected step attempts).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.inner.stats;
        let d = PyDict::new(py);
        d.set_item("nfev", s.nfev)?;
        d.set_item("naccept", s.naccept)?;
        d.set_item("nreject", s.nreject)?;
        Ok(d)
    }

    /// Poses `[x, y, theta]` (m, m, rad in (-pi, pi]) at `times` (s, a 1-D array-like) from
    /// the integrator's dense output, shape (n, 3); rows outside the run are NaN.
    fn sample<'py>(
        &self,
        py: Python<'py>,
        times: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let times = times.as_array();
            let mut out = Array2::<f64>::from_elem((times.len(), 3), f64::NAN);
            for (mut row, &t) in out.rows_mut().into_iter().zip(times.iter()) {
                if let Some(p) = self.inner.pose_at(t) {
                    row[0] = p.x;
                    row[1] = p.y;
                    row[2] = p.theta;
                }
            }
            Ok(out.into_pyarray(py))
        })
    }

    /// The trajectory as a pandas DataFrame: `t, x, y, theta, v, omega, clearance`.
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        guard(|| {
            Self::frame(
                py,
                vec![
                    ("t", self.t(py).into_any()),
                    ("x", self.x(py).into_any()),
                    ("y", self.y(py).into_any()),
                    ("theta", self.theta(py).into_any()),
                    ("v", self.v(py).into_any()),
                    ("omega", self.omega(py).into_any()),
                    ("clearance", self.clearance(py).into_any()),
                ],
            )
        })
    }

    /// The scenario that ran.
    #[getter]
    fn scenario(&self, py: Python<'_>) -> Py<PyScenario> {
        self.scenario.clone_ref(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "RunResult({:?}, outcome={:?}, outcome_time={:.3}, samples={}, readings={})",
            self.scenario.get().display_name(),
            self.inner.outcome.name(),
            self.inner.outcome.time(),
            self.inner.samples.len(),
            self.inner.readings.len()
        )
    }

    /// Not picklable: it holds the integrator's dense output. Send scenarios and collect
    /// `metrics`, `outcome` or `to_pandas()` instead.
    fn __reduce__(&self) -> PyResult<Py<PyAny>> {
        Err(pyo3::exceptions::PyTypeError::new_err(
            "vff.RunResult cannot be pickled; send Scenario objects to workers and return \
             plain data (outcome, metrics, to_pandas()) from them",
        ))
    }
}
