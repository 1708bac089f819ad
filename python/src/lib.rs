//! The Python module `rise_pso`: the rise-pso library's evaluator, simulator, device list and
//! commands (tune, study, paper) for Python. It converts arguments and results and calls the
//! library; it computes nothing itself.
//!
//! Errors: a refused setting or input (`Error::Config`, `Error::Input`, `Error::Io`) is a
//! `ValueError`, a device or system failure (`Error::Device`, `Error::System`) a
//! `RuntimeError`, each with the message the CLI prints after `rise-pso: `; `Error::Interrupted`
//! is the `KeyboardInterrupt` (or whatever a Python signal handler raised) that stopped the work.
//! The GIL is released while the engine runs.

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use rise_pso::config::Config;
use rise_pso::error::Error;
use rise_pso::model::controller::Gains;
use rise_pso::model::controller::Kind;
use rise_pso::model::cost::Metrics;
use rise_pso::report::to_json;
use rise_pso::sim::{simulate_recorded, ClosedLoop};

mod commands;
mod settings;

use commands::{Compare, Pso, Study};
use settings::Settings;

/// A library error as the Python exception the module documents.
pub(crate) fn to_py(e: Error) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::Config(_) | Error::Input(_) | Error::Io { .. } => PyValueError::new_err(msg),
        Error::Device(_) | Error::System(_) => PyRuntimeError::new_err(msg),
        Error::Interrupted { .. } => PyKeyboardInterrupt::new_err(msg),
    }
}

/// `json.loads(text)`: the CLI's JSON as Python objects.
pub(crate) fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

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

/// Evaluates gain sets of the RISE controller on the configured arm: the MRSE (eq. 10) of each,
/// or its aggregate over an uncertainty set's plants, on the CPU (f64) or the GPU (wgpu).
///
/// Args:
///     config: a TOML file's path, or a dict with the TOML's sections and keys (unknown keys
///         are refused); None: the paper's settings.
///     start, alpha1, horizon, dt, uncertainty, aggregate: override the config as the CLI's
///         --start, --alpha1, --horizon, --dt, --uncertainty FILE and --aggregate do.
///     backend: "auto" (a real GPU if one is found, else cpu), "cpu" or "gpu".
///     precision: "f32" or "f64"; None: f32 on a GPU, f64 (the reference) on the CPU. On the
///         CPU, "f32" runs the shader's arithmetic natively on 16 (AVX-512) or 8 (AVX2) lanes.
///     adapter: the GPU adapter whose name contains this (see devices()).
///     threads: CPU threads (default: every hardware thread).
#[pyclass(module = "rise_pso", name = "Evaluator", frozen)]
struct PyEvaluator {
    inner: Mutex<Box<dyn rise_pso::eval::Evaluator>>,
    config: Config,
    describe: String,
    backend: &'static str,
    device: String,
    precision: &'static str,
    plants: usize,
}

impl PyEvaluator {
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
    #[pyo3(signature = (config=None, *, start=None, alpha1=None, controller=None, horizon=None, dt=None,
        uncertainty=None, aggregate=None, backend="auto", precision=None, adapter=None,
        threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        start: Option<String>,
        alpha1: Option<f64>,
        controller: Option<String>,
        horizon: Option<f64>,
        dt: Option<f64>,
        uncertainty: Option<PathBuf>,
        aggregate: Option<String>,
        backend: &str,
        precision: Option<&str>,
        adapter: Option<String>,
        threads: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let s = Settings {
            config,
            start,
            alpha1,
            controller,
            horizon,
            dt,
            uncertainty,
            aggregate,
            backend,
            precision,
            adapter,
            threads,
        };
        let (cfg, _, backend_args) = s.resolve(py)?;
        let (ev, cfg) = py
            .detach(|| -> rise_pso::Result<_> {
                let ev = rise_pso::cli::make_evaluator(&backend_args, cfg.ensemble()?)?;
                Ok((ev, cfg))
            })
            .map_err(to_py)?;
        Ok(PyEvaluator {
            describe: ev.describe(),
            backend: ev.backend(),
            device: ev.device(),
            precision: ev.precision(),
            plants: ev.plants(),
            inner: Mutex::new(ev),
            config: cfg,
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
        let g = gains_from(py, gains, false, self.config.controller.kind)?;
        let costs = self.run(py, |ev| ev.evaluate(&g))?;
        Ok(PyArray1::from_vec(py, costs))
    }

    /// The MRSE of every gain set on every plant: an array of shape (P, M), +inf where a run
    /// diverged (M = 1 without an uncertainty set).
    fn evaluate_each<'py>(
        &self,
        py: Python<'py>,
        gains: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let g = gains_from(py, gains, false, self.config.controller.kind)?;
        let p = g.len();
        let each = self.run(py, |ev| ev.evaluate_each(&g))?;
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
        let g = gains_from(py, gains, false, self.config.controller.kind)?;
        let p = g.len();
        let all = self.run(py, |ev| ev.evaluate_metrics(&g))?;
        let m = self.plants;
        let d = PyDict::new(py);
        for (k, name) in Metrics::NAMES.iter().enumerate() {
            let v: Vec<f64> = all.iter().map(|x| x.values()[k]).collect();
            d.set_item(*name, PyArray1::from_vec(py, v).reshape([p, m])?)?;
        }
        Ok(d)
    }

    /// One gain set's closed loop, sample by sample, on the CPU in f64 (as `rise-pso
    /// simulate`): a dict of arrays `t` (N+1,), `q`, `q_d`, `e1`, `tau` (N+1, 3, the torque
    /// the arm receives), and the floats `mrse`, `rms_tau`, `peak_tau`, `tv_tau`, `max_e`.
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
        let g = gains_from(py, gains, true, self.config.controller.kind)?[0];
        let plant = plant.map(|k| settings::size("plant", k)).transpose()?;
        let cl: ClosedLoop = py
            .detach(|| rise_pso::cli::simulate::closed_loop(&self.config, plant))
            .map_err(to_py)?;
        let (samples, metrics) = py.detach(|| simulate_recorded(&cl, &g));
        let n = samples.len();
        let d = PyDict::new(py);
        d.set_item(
            "t",
            PyArray1::from_vec(py, samples.iter().map(|s| s.t).collect()),
        )?;
        let columns: [(&str, Column); 4] = [
            ("q", |s| s.q),
            ("q_d", |s| s.qd),
            ("e1", |s| s.e1),
            ("tau", |s| s.tau),
        ];
        for (name, get) in columns {
            let v: Vec<f64> = samples.iter().flat_map(get).collect();
            d.set_item(name, PyArray1::from_vec(py, v).reshape([n, 3])?)?;
        }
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
    /// M, the plants every gain set is evaluated on (1: the nominal arm).
    #[getter]
    fn plants(&self) -> usize {
        self.plants
    }
    /// Every setting in force (the TOML's sections and keys), as a dict.
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_loads(py, &to_json(&self.config).map_err(to_py)?)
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

/// One 3-vector column of a recorded sample.
type Column = fn(&rise_pso::sim::Sample) -> [f64; 3];

/// The GPU adapters wgpu finds, best first, as `rise-pso devices --format json` lists them:
/// dicts with name, backend, device_type, f64, driver...
#[pyfunction]
fn devices(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let all = py.detach(rise_pso::eval::gpu::list_adapters);
    json_loads(py, &to_json(&all).map_err(to_py)?)
}

/// One PSO, as `rise-pso tune --format json` prints it: a dict with the best gains (ks, beta1,
/// alpha2, alpha1), best_cost, history (best cost after each iteration), evaluations, stop, the
/// backend and every setting. Keyword arguments are the CLI's flags (config as in Evaluator).
/// Ctrl-C stops it between iterations with KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (config=None, *, start=None, alpha1=None, controller=None, horizon=None, dt=None,
    uncertainty=None, aggregate=None, particles=None, iterations=None, lower=None, upper=None,
    vmax=None, seed=None, topology=None, neighbors=None, inertia_end=None, boundary=None,
    stall_iterations=None, stall_tolerance=None, verify_best=false, tune_alpha1=false,
    alpha1_bounds=vec![0.1, 30.0], backend="auto", precision=None, adapter=None, threads=None))]
#[allow(clippy::too_many_arguments)]
fn tune<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
    start: Option<String>,
    alpha1: Option<f64>,
    controller: Option<String>,
    horizon: Option<f64>,
    dt: Option<f64>,
    uncertainty: Option<PathBuf>,
    aggregate: Option<String>,
    particles: Option<&Bound<'py, PyAny>>,
    iterations: Option<&Bound<'py, PyAny>>,
    lower: Option<Vec<f64>>,
    upper: Option<Vec<f64>>,
    vmax: Option<f64>,
    seed: Option<&Bound<'py, PyAny>>,
    topology: Option<String>,
    neighbors: Option<&Bound<'py, PyAny>>,
    inertia_end: Option<f64>,
    boundary: Option<String>,
    stall_iterations: Option<&Bound<'py, PyAny>>,
    stall_tolerance: Option<f64>,
    verify_best: bool,
    tune_alpha1: bool,
    alpha1_bounds: Vec<f64>,
    backend: &str,
    precision: Option<&str>,
    adapter: Option<String>,
    threads: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = Settings {
        config,
        start,
        alpha1,
        controller,
        horizon,
        dt,
        uncertainty,
        aggregate,
        backend,
        precision,
        adapter,
        threads,
    };
    // The CLI's default: --seed 7.
    let seven = 7u64.into_pyobject(py)?.into_any();
    let p = Pso {
        particles,
        iterations,
        lower,
        upper,
        vmax,
        seed: seed.unwrap_or(&seven),
        topology,
        neighbors,
        inertia_end,
        boundary,
        stall_iterations,
        stall_tolerance,
        verify_best,
        tune_alpha1,
        alpha1_bounds,
    };
    commands::tune(py, s, p)
}

/// Many independent PSOs (seeds seed..seed+runs-1), their swarms evaluated in one batch, as
/// `rise-pso study --format json` prints it: the summary dict (best, median, ...,
/// median_history, q10_history, q90_history, results), or with `sweep` ({"alpha1": [1, 5]} or
/// ["alpha1=1,5"]) a list of {point, summary}. `out` (a folder), `resume` and `shard` ("I/N")
/// are --out, --resume and --shard. Ctrl-C stops it between iterations with KeyboardInterrupt
/// (with `out`, the finished waves stay in out/runs.jsonl).
#[pyfunction]
#[pyo3(signature = (config=None, *, runs, runs_per_batch=None, out=None, resume=false,
    shard=None, sweep=None, start=None, alpha1=None, controller=None, horizon=None, dt=None, uncertainty=None,
    aggregate=None, particles=None, iterations=None, lower=None, upper=None, vmax=None, seed=None,
    topology=None, neighbors=None, inertia_end=None, boundary=None, stall_iterations=None,
    stall_tolerance=None, verify_best=false, tune_alpha1=false, alpha1_bounds=vec![0.1, 30.0],
    backend="auto", precision=None, adapter=None, threads=None))]
#[allow(clippy::too_many_arguments)]
fn study<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
    runs: &Bound<'py, PyAny>,
    runs_per_batch: Option<&Bound<'py, PyAny>>,
    out: Option<PathBuf>,
    resume: bool,
    shard: Option<String>,
    sweep: Option<&Bound<'py, PyAny>>,
    start: Option<String>,
    alpha1: Option<f64>,
    controller: Option<String>,
    horizon: Option<f64>,
    dt: Option<f64>,
    uncertainty: Option<PathBuf>,
    aggregate: Option<String>,
    particles: Option<&Bound<'py, PyAny>>,
    iterations: Option<&Bound<'py, PyAny>>,
    lower: Option<Vec<f64>>,
    upper: Option<Vec<f64>>,
    vmax: Option<f64>,
    seed: Option<&Bound<'py, PyAny>>,
    topology: Option<String>,
    neighbors: Option<&Bound<'py, PyAny>>,
    inertia_end: Option<f64>,
    boundary: Option<String>,
    stall_iterations: Option<&Bound<'py, PyAny>>,
    stall_tolerance: Option<f64>,
    verify_best: bool,
    tune_alpha1: bool,
    alpha1_bounds: Vec<f64>,
    backend: &str,
    precision: Option<&str>,
    adapter: Option<String>,
    threads: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = Settings {
        config,
        start,
        alpha1,
        controller,
        horizon,
        dt,
        uncertainty,
        aggregate,
        backend,
        precision,
        adapter,
        threads,
    };
    // The CLI's defaults: --seed 7, --runs-per-batch 64.
    let seven = 7u64.into_pyobject(py)?.into_any();
    let sixty_four = 64u64.into_pyobject(py)?.into_any();
    let p = Pso {
        particles,
        iterations,
        lower,
        upper,
        vmax,
        seed: seed.unwrap_or(&seven),
        topology,
        neighbors,
        inertia_end,
        boundary,
        stall_iterations,
        stall_tolerance,
        verify_best,
        tune_alpha1,
        alpha1_bounds,
    };
    let st = Study {
        runs,
        runs_per_batch: runs_per_batch.unwrap_or(&sixty_four),
        out,
        resume,
        shard,
        sweep,
    };
    commands::study(py, s, p, st)
}

/// Every controller tuned alike and compared (as `rise-pso compare --format json`): a dict
/// with each kind's runs (gains by name, cost, metrics on the nominal arm and, with `test`, on
/// the held-out plants) and summaries. `controllers`: a comma-separated list of rise, smc-sat,
/// smc, pd; `out`: also write the CLI's files (compare.json, compare.csv, the figures...).
#[pyfunction]
#[pyo3(signature = (config=None, *, controllers="rise,smc-sat,smc,pd".to_string(), runs=None,
    test=None, out=None, start=None, alpha1=None, horizon=None, dt=None, uncertainty=None,
    aggregate=None, particles=None, iterations=None, vmax=None, seed=None, topology=None,
    neighbors=None, inertia_end=None, boundary=None, stall_iterations=None, stall_tolerance=None,
    verify_best=false, tune_alpha1=false, alpha1_bounds=vec![0.1, 30.0], backend="auto",
    precision=None, adapter=None, threads=None))]
#[allow(clippy::too_many_arguments)]
fn compare<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
    controllers: String,
    runs: Option<&Bound<'py, PyAny>>,
    test: Option<PathBuf>,
    out: Option<PathBuf>,
    start: Option<String>,
    alpha1: Option<f64>,
    horizon: Option<f64>,
    dt: Option<f64>,
    uncertainty: Option<PathBuf>,
    aggregate: Option<String>,
    particles: Option<&Bound<'py, PyAny>>,
    iterations: Option<&Bound<'py, PyAny>>,
    vmax: Option<f64>,
    seed: Option<&Bound<'py, PyAny>>,
    topology: Option<String>,
    neighbors: Option<&Bound<'py, PyAny>>,
    inertia_end: Option<f64>,
    boundary: Option<String>,
    stall_iterations: Option<&Bound<'py, PyAny>>,
    stall_tolerance: Option<f64>,
    verify_best: bool,
    tune_alpha1: bool,
    alpha1_bounds: Vec<f64>,
    backend: &str,
    precision: Option<&str>,
    adapter: Option<String>,
    threads: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = Settings {
        config,
        start,
        alpha1,
        controller: None,
        horizon,
        dt,
        uncertainty,
        aggregate,
        backend,
        precision,
        adapter,
        threads,
    };
    // The CLI's defaults: --seed 7, --runs 10.
    let seven = 7u64.into_pyobject(py)?.into_any();
    let ten = 10u64.into_pyobject(py)?.into_any();
    let p = Pso {
        particles,
        iterations,
        lower: None,
        upper: None,
        vmax,
        seed: seed.unwrap_or(&seven),
        topology,
        neighbors,
        inertia_end,
        boundary,
        stall_iterations,
        stall_tolerance,
        verify_best,
        tune_alpha1,
        alpha1_bounds,
    };
    let c = Compare {
        controllers,
        runs: runs.unwrap_or(&ten),
        test,
        out,
    };
    commands::compare(py, s, p, c)
}

/// The paper's Tables 2 and 3 for both initial states and the sensitivity table, as
/// `rise-pso paper --format json` prints it: a dict with rows, sensitivity, the backend and
/// the settings. `out`: also write the CLI's files (paper.json, table3.csv, the figures...)
/// into that folder.
#[pyfunction]
#[pyo3(signature = (seed=None, *, alpha1=None, out=None, backend="auto", precision=None,
    adapter=None, threads=None))]
#[allow(clippy::too_many_arguments)]
fn paper<'py>(
    py: Python<'py>,
    seed: Option<&Bound<'py, PyAny>>,
    alpha1: Option<f64>,
    out: Option<PathBuf>,
    backend: &str,
    precision: Option<&str>,
    adapter: Option<String>,
    threads: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = Settings {
        config: None,
        start: None,
        alpha1: None,
        controller: None,
        horizon: None,
        dt: None,
        uncertainty: None,
        aggregate: None,
        backend,
        precision,
        adapter,
        threads,
    };
    let seven = 7u64.into_pyobject(py)?.into_any();
    commands::paper(py, seed.unwrap_or(&seven), alpha1, out, s)
}

#[pymodule]
#[pyo3(name = "rise_pso")]
fn rise_pso_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyEvaluator>()?;
    m.add_function(wrap_pyfunction!(devices, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_function(wrap_pyfunction!(study, m)?)?;
    m.add_function(wrap_pyfunction!(paper, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    Ok(())
}
