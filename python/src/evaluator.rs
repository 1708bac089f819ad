//! `Evaluator`: gain sets evaluated, their metrics, one run recorded, on the paper's arm or a
//! robot from its URDF file.

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use rise_pso::error::Error;
use rise_pso::model::controller::{Gains, Kind};
use rise_pso::model::cost::Metrics;
use rise_pso::ops::{Backends, Setup, Which};
use rise_pso::report::to_json;
use rise_pso::sim::chain::ChainSample;

use crate::settings::{self, Settings};
use crate::{json_loads, to_py};

/// Gain sets from an array-like of shape (P, 3) or (P, 4) (α1 in the 4th column), or of shape
/// (3,) / (4,) with `row`: real numbers of any dtype and memory order, every one finite.
fn gains_from(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    row: bool,
    controller: Kind,
) -> PyResult<Vec<Gains>> {
    let bad = |m: String| to_py(Error::input(m));
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj,))
        .map_err(|e| bad(format!("gains are not an array of numbers: {e}")))?;
    let dtype = arr.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "f") {
        return Err(bad(format!(
            "gains must be real numbers, got an array of dtype {}",
            dtype.str()?
        )));
    }
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    let shown = arr.getattr("shape")?.str()?.to_string();
    let n = controller.dim();
    let want = match (row, controller) {
        (true, Kind::Rise) => "(3,) or (4,)".to_string(),
        (false, Kind::Rise) => "(P, 3) or (P, 4)".to_string(),
        (true, _) => format!("({n},)"),
        (false, _) => format!("(P, {n})"),
    };
    let names = match controller {
        Kind::Rise => "ks, beta1, alpha2[, alpha1]".to_string(),
        k => k.gain_names().join(", "),
    };
    let (p, d) = match (row, shape.as_slice()) {
        (false, &[p, d]) => (p, d),
        (true, &[d]) => (1, d),
        _ => {
            return Err(bad(format!(
                "gains must have shape {want} ({names}), got {shown}"
            )))
        }
    };
    if !(d == n || (controller == Kind::Rise && d == 4)) {
        return Err(bad(format!(
            "gains must have shape {want} ({names}), got {shown}"
        )));
    }
    if p == 0 {
        return Err(bad("no gain sets: the array has no rows".to_string()));
    }
    let arr = np.call_method1("ascontiguousarray", (arr, "float64"))?;
    let arr = arr.call_method1("reshape", ((p, d),))?;
    let view: PyReadonlyArray2<f64> = arr.extract()?;
    let flat = view.as_slice()?;
    flat.chunks_exact(d)
        .enumerate()
        .map(|(i, g)| {
            controller.gains(g).map_err(|m| {
                if row {
                    bad(m)
                } else {
                    bad(format!("gains row {i}: {m}"))
                }
            })
        })
        .collect()
}

/// A URDF robot's per-joint gain sets from an array-like of shape (P, d), or (d,) with `row`,
/// d one of `dims` (k·N values, gain by gain): the rows one after another and d.
fn rows_from(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    row: bool,
    dims: &[usize],
    names: &str,
) -> PyResult<(Vec<f64>, usize)> {
    let bad = |m: String| to_py(Error::input(m));
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj,))
        .map_err(|e| bad(format!("gains are not an array of numbers: {e}")))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "i" | "u" | "f") {
        return Err(bad(format!(
            "gains must be real numbers, got an array of dtype {}",
            arr.getattr("dtype")?.str()?
        )));
    }
    let shape: Vec<usize> = arr.getattr("shape")?.extract()?;
    let want: Vec<String> = dims
        .iter()
        .map(|d| {
            if row {
                format!("({d},)")
            } else {
                format!("(P, {d})")
            }
        })
        .collect();
    let (p, d) = match (row, shape.as_slice()) {
        (false, &[p, d]) if dims.contains(&d) => (p, d),
        (true, &[d]) if dims.contains(&d) => (1, d),
        _ => {
            return Err(bad(format!(
                "per-joint gains must have shape {} ({names}), got {}",
                want.join(" or "),
                arr.getattr("shape")?.str()?
            )))
        }
    };
    if p == 0 {
        return Err(bad("no gain sets: the array has no rows".to_string()));
    }
    let arr = np.call_method1("ascontiguousarray", (arr, "float64"))?;
    let arr = arr.call_method1("reshape", ((p, d),))?;
    let view: PyReadonlyArray2<f64> = arr.extract()?;
    let rows = view.as_slice()?.to_vec();
    if let Some(v) = rows.iter().find(|v| !v.is_finite()) {
        return Err(bad(format!("gains must be finite, got '{v}'")));
    }
    Ok((rows, d))
}

/// The gain sets of one call: shared by the joints, or a URDF robot's per joint.
enum Batch {
    Shared(Vec<Gains>),
    PerJoint(Vec<f64>, usize),
}

impl Batch {
    fn len(&self) -> usize {
        match self {
            Batch::Shared(g) => g.len(),
            Batch::PerJoint(rows, dim) => rows.len() / dim,
        }
    }
}

/// Evaluates gain sets of the RISE controller on the configured arm: the MRSE (eq. 10) of each,
/// or its aggregate over an uncertainty set's plants, on the CPU (f64) or the GPU (wgpu).
///
/// Args:
///     config: a TOML file's path, or a dict with the TOML's sections and keys (unknown keys
///         are refused); None: the paper's settings.
///     urdf, mjcf, tip: a robot from its URDF or MuJoCo MJCF file instead of the paper's arm,
///         its chain ending at the link or body `tip` (the CLI's --urdf, --mjcf and --tip; or
///         robot.urdf / robot.mjcf / robot.tip in config).
///         A URDF robot runs on the CPU reference in f64.
///     start, alpha1, horizon, dt, integrator, uncertainty, aggregate: override the config as
///         the CLI's --start, --alpha1, --horizon, --dt, --integrator, --uncertainty FILE and
///         --aggregate do.
///     backend: "auto" (a real GPU if one is found, else cpu), "cpu" or "gpu".
///     precision: "f32" or "f64"; None: f32 on a GPU, f64 (the reference) on the CPU. On the
///         CPU, "f32" runs the shader's arithmetic natively on 16 (AVX-512) or 8 (AVX2) lanes.
///     adapter: the GPU adapter whose name contains this (see devices()).
///     threads: CPU threads (default: every hardware thread).
///     shipped: an MJCF robot's own actuators as the controller: the position servo, per
///         joint, with the gains its actuators ship in `shipped_gains` (the CLI's evaluate
///         --shipped).
#[pyclass(module = "rise_pso", name = "Evaluator", frozen)]
pub(crate) struct PyEvaluator {
    inner: Mutex<Box<dyn rise_pso::eval::Evaluator>>,
    setup: Setup,
    describe: String,
    backend: &'static str,
    device: String,
    precision: &'static str,
    plants: usize,
    shipped: Option<Vec<f64>>,
}

/// With per-joint gains, the lengths of a gain set (k·N, and 4·N for RISE with α1) and their
/// names.
fn per_joint(setup: &Setup) -> Option<(Vec<usize>, String)> {
    let dims = setup.per_joint_dims()?;
    let names = setup.gain_names(dims[0]).join(", ");
    Some((dims, names))
}

impl PyEvaluator {
    /// The gain sets of `gains` (a row alone with `row`).
    fn batch(&self, py: Python<'_>, gains: &Bound<'_, PyAny>, row: bool) -> PyResult<Batch> {
        match per_joint(&self.setup) {
            Some((dims, names)) => {
                let (rows, dim) = rows_from(py, gains, row, &dims, &names)?;
                Ok(Batch::PerJoint(rows, dim))
            }
            None => Ok(Batch::Shared(gains_from(
                py,
                gains,
                row,
                self.setup.kind(),
            )?)),
        }
    }

    fn run<T: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut dyn rise_pso::eval::Evaluator) -> rise_pso::Result<T> + Send,
    ) -> PyResult<T> {
        py.detach(|| {
            let mut ev = self
                .inner
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner());
            f(ev.as_mut())
        })
        .map_err(to_py)
    }
}

#[pymethods]
impl PyEvaluator {
    #[new]
    #[pyo3(signature = (config=None, *, urdf=None, mjcf=None, tip=None, per_joint=false, start=None, alpha1=None, controller=None,
        horizon=None, dt=None, integrator=None, uncertainty=None, aggregate=None, backend="auto", precision=None,
        adapter=None, threads=None, shipped=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        urdf: Option<PathBuf>,
        mjcf: Option<PathBuf>,
        tip: Option<String>,
        per_joint: bool,
        start: Option<String>,
        alpha1: Option<f64>,
        controller: Option<String>,
        horizon: Option<f64>,
        dt: Option<f64>,
        integrator: Option<String>,
        uncertainty: Option<PathBuf>,
        aggregate: Option<String>,
        backend: &str,
        precision: Option<&str>,
        adapter: Option<String>,
        threads: Option<&Bound<'_, PyAny>>,
        shipped: bool,
    ) -> PyResult<Self> {
        let s = Settings {
            config,
            urdf,
            mjcf,
            tip,
            per_joint,
            start,
            alpha1,
            controller,
            horizon,
            dt,
            integrator,
            uncertainty,
            aggregate,
            backend,
            precision,
            adapter,
            threads,
        };
        let (mut setup, _, backend) = s.resolve()?;
        let mut gains = None;
        if shipped {
            let (servo, g) = setup.shipped().map_err(to_py)?;
            setup = servo;
            gains = Some(g);
        }
        let ev = py
            .detach(|| setup.evaluator(&Backends::new(&backend), Which::Fitness))
            .map_err(to_py)?;
        Ok(PyEvaluator {
            describe: ev.describe(),
            backend: ev.backend(),
            device: ev.device(),
            precision: ev.precision(),
            plants: ev.plants(),
            inner: Mutex::new(ev),
            setup,
            shipped: gains,
        })
    }

    /// The fitness of every gain set: an array of shape (P,), +inf where a run diverged.
    ///
    /// gains: shape (P, 3) of (ks, beta1, alpha2), or (P, 4) with alpha1 as the 4th column;
    /// any real dtype, C or Fortran order.
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        gains: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let b = self.batch(py, gains, false)?;
        let costs = self.run(py, |ev| match &b {
            Batch::Shared(g) => ev.evaluate(g),
            Batch::PerJoint(rows, dim) => ev.evaluate_positions(rows, *dim),
        })?;
        Ok(PyArray1::from_vec(py, costs))
    }

    /// The MRSE of every gain set on every plant: an array of shape (P, M), +inf where a run
    /// diverged (M = 1 without an uncertainty set).
    fn evaluate_each<'py>(
        &self,
        py: Python<'py>,
        gains: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let b = self.batch(py, gains, false)?;
        let p = b.len();
        let each = self.run(py, |ev| match &b {
            Batch::Shared(g) => ev.evaluate_each(g),
            Batch::PerJoint(rows, dim) => ev.evaluate_positions_each(rows, *dim),
        })?;
        let m = self.plants;
        Ok(PyArray1::from_vec(py, each).reshape([p, m])?.into_any())
    }

    /// The metrics of every gain set on every plant, computed where the fitness is (on the
    /// device for the GPU): a dict of arrays of shape (P, M), `mrse`, `rms_tau`, `peak_tau`,
    /// `tv_tau`, `max_e` (+inf where a run diverged).
    fn metrics<'py>(
        &self,
        py: Python<'py>,
        gains: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let b = self.batch(py, gains, false)?;
        let p = b.len();
        let all = self.run(py, |ev| match &b {
            Batch::Shared(g) => ev.evaluate_metrics(g),
            Batch::PerJoint(rows, dim) => ev.evaluate_positions_metrics(rows, *dim),
        })?;
        let m = self.plants;
        let d = PyDict::new(py);
        for (k, name) in Metrics::NAMES.iter().enumerate() {
            let v: Vec<f64> = all.iter().map(|x| x.values()[k]).collect();
            d.set_item(*name, PyArray1::from_vec(py, v).reshape([p, m])?)?;
        }
        Ok(d)
    }

    /// One gain set's closed loop, sample by sample, on the CPU in f64 (as `rise-pso
    /// simulate`): a dict of arrays `t` (S+1,), `q`, `q_des` (the desired position q_d), `e1`, `tau` (S+1, N: N = 3 for
    /// the paper's arm, the URDF robot's joints; `tau` is the torque the arm receives), and
    /// the floats `mrse`, `rms_tau`, `peak_tau`, `tv_tau`, `max_e`.
    ///
    /// gains: (ks, beta1, alpha2) or (ks, beta1, alpha2, alpha1).
    /// plant: simulate plant K (0-based) of the uncertainty set instead of the nominal arm.
    #[pyo3(signature = (gains, plant=None))]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        gains: &Bound<'py, PyAny>,
        plant: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let b = self.batch(py, gains, true)?;
        let plant = plant.map(|k| settings::size("plant", k)).transpose()?;
        let values = match &b {
            Batch::Shared(g) => self.setup.kind().values(&g[0]),
            Batch::PerJoint(rows, _) => rows.clone(),
        };
        let r = py
            .detach(|| self.setup.record(&values, plant, "plant"))
            .map_err(to_py)?;
        let d = PyDict::new(py);
        let (n, joints) = (r.samples.len(), r.joints);
        d.set_item(
            "t",
            PyArray1::from_vec(py, r.samples.iter().map(|s| s.t).collect()),
        )?;
        let columns: [(&str, Column); 8] = [
            ("q", |s| &s.q),
            ("qdot", |s| &s.qdot),
            ("q_des", |s| &s.qd),
            ("qdot_des", |s| &s.qd_dot),
            ("e1", |s| &s.e1),
            ("tau", |s| &s.tau),
            ("q_meas", |s| &s.q_meas),
            ("qdot_meas", |s| &s.qdot_meas),
        ];
        // The measured values are there with sensor noise alone.
        let noisy = r.samples.first().is_some_and(|s| !s.q_meas.is_empty());
        for (name, get) in columns {
            if name.ends_with("_meas") && !noisy {
                continue;
            }
            let v: Vec<f64> = r
                .samples
                .iter()
                .flat_map(|s| get(s).iter().copied())
                .collect();
            d.set_item(name, PyArray1::from_vec(py, v).reshape([n, joints])?)?;
        }
        let metrics = r.metrics;
        for (name, v) in Metrics::NAMES.iter().zip(metrics.values()) {
            d.set_item(*name, v)?;
        }
        Ok(d)
    }

    /// "cpu" or "gpu".
    #[getter]
    fn backend(&self) -> &'static str {
        self.backend
    }
    /// The device that evaluates: the GPU adapter's name, or the CPU's with its thread count.
    #[getter]
    fn device(&self) -> &str {
        &self.device
    }
    /// "f64" or "f32".
    #[getter]
    fn precision(&self) -> &'static str {
        self.precision
    }
    /// With shipped=True, the actuators' gains kp_1..kp_N, kv_1..kv_N as one row (shape
    /// (2N,)); None otherwise.
    #[getter]
    fn shipped_gains<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.shipped
            .as_ref()
            .map(|g| PyArray1::from_vec(py, g.clone()))
    }
    /// M, the plants every gain set is evaluated on (1: the nominal arm).
    #[getter]
    fn plants(&self) -> usize {
        self.plants
    }
    /// Every setting in force (the TOML's sections and keys), as a dict; for a URDF robot,
    /// `robot` is the robot as read (name, file, root, tip, gravity, joints).
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        // The sections every robot reads alike; a robot from a file as read in place of the
        // paper arm's [robot].
        let d = json_loads(py, &to_json(self.setup.config()).map_err(to_py)?)?;
        let robot = self.setup.robot();
        if robot.urdf.is_some() || robot.mjcf.is_some() {
            d.set_item("robot", json_loads(py, &to_json(&robot).map_err(to_py)?)?)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "<rise_pso.Evaluator {}, {} plant{}>",
            self.describe,
            self.plants,
            if self.plants == 1 { "" } else { "s" }
        )
    }
}

/// One N-vector column of a recorded sample.
type Column = fn(&ChainSample) -> &Vec<f64>;
