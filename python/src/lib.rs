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

use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use rise_pso::error::Error;
use rise_pso::report::to_json;

mod commands;
mod evaluator;
mod settings;

use commands::{Compare, Pso, Study};
use evaluator::PyEvaluator;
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

/// The GPU adapters wgpu finds, best first, as `rise-pso devices --format json` lists them:
/// dicts with name, backend, device_type, f64, driver...
#[pyfunction]
fn devices(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let all = py.detach(rise_pso::eval::gpu::list_adapters);
    json_loads(py, &to_json(&all).map_err(to_py)?)
}

/// One PSO, as `rise-pso tune --format json` prints it: a dict with the best gains (ks, beta1,
/// alpha2, alpha1), best_cost, history (best cost after each iteration), evaluations, stop, the
/// backend and every setting (for a URDF or MJCF robot, `urdf=`/`mjcf=`/`tip=` or robot.urdf/robot.mjcf: the robot's
/// summary in place of the settings, as `rise-pso tune --urdf`). Keyword arguments are the
/// CLI's flags (config as in Evaluator).
/// Ctrl-C stops it between iterations with KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (config=None, *, urdf=None, mjcf=None, tip=None, per_joint=false, start=None, alpha1=None, controller=None,
    horizon=None, dt=None, integrator=None, uncertainty=None, aggregate=None, particles=None, iterations=None, lower=None, upper=None,
    vmax=None, seed=None, topology=None, neighbors=None, inertia_end=None, boundary=None,
    stall_iterations=None, stall_tolerance=None, verify_best=false, tune_alpha1=false,
    alpha1_bounds=vec![0.1, 30.0], backend="auto", precision=None, adapter=None, threads=None))]
#[allow(clippy::too_many_arguments)]
fn tune<'py>(
    py: Python<'py>,
    config: Option<&Bound<'py, PyAny>>,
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
    shard=None, sweep=None, urdf=None, mjcf=None, tip=None, per_joint=false, start=None, alpha1=None, controller=None, horizon=None, dt=None, integrator=None, uncertainty=None,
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
/// smc, pd, position; `out`: also write the CLI's files (compare.json, compare.csv, the figures...).
#[pyfunction]
#[pyo3(signature = (config=None, *, controllers="rise,smc-sat,smc,pd".to_string(), runs=None,
    test=None, out=None, urdf=None, mjcf=None, tip=None, per_joint=false, start=None, alpha1=None, horizon=None, dt=None, integrator=None, uncertainty=None,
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
    urdf: Option<PathBuf>,
    mjcf: Option<PathBuf>,
    tip: Option<String>,
    per_joint: bool,
    start: Option<String>,
    alpha1: Option<f64>,
    horizon: Option<f64>,
    dt: Option<f64>,
    integrator: Option<String>,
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
        urdf,
        mjcf,
        tip,
        per_joint,
        start,
        alpha1,
        controller: None,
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
        urdf: None,
        mjcf: None,
        tip: None,
        per_joint: false,
        start: None,
        alpha1: None,
        controller: None,
        horizon: None,
        dt: None,
        integrator: None,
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

/// A tune result's law written where it runs, as `rise-pso export` writes it: `tuned` is what
/// `tune` returns (a dict) or its JSON text, or a path (os.PathLike) to what `export` reads: a
/// tune or compare JSON, or a study's folder (its best finished run); `format` is `ros2-control`, `mjcf` or `c`;
/// `mjcf`: an MJCF to write the gains into instead of the robot's own; `controller`: of what
/// `compare` returns, the controller whose best gains are exported. Returns the text.
#[pyfunction]
#[pyo3(signature = (tuned, format, mjcf=None, controller=None))]
fn export(
    py: Python<'_>,
    tuned: &Bound<'_, PyAny>,
    format: &str,
    mjcf: Option<PathBuf>,
    controller: Option<&str>,
) -> PyResult<String> {
    let path_like = py.import("os")?.getattr("PathLike")?;
    let (json, source) = if tuned.is_instance(&path_like)? {
        let p: PathBuf = tuned.extract()?;
        py.detach(|| rise_pso::ops::export::read(&p))
            .map_err(to_py)?
    } else {
        (json_text(py, tuned)?, "tuned".to_string())
    };
    let format: rise_pso::export::Format = format.parse().map_err(PyValueError::new_err)?;
    let controller = controller
        .map(str::parse::<rise_pso::model::controller::Kind>)
        .transpose()
        .map_err(PyValueError::new_err)?;
    let o = rise_pso::ops::export::ExportOptions { mjcf, controller };
    py.detach(|| rise_pso::ops::export::text(&json, &source, format, &o))
        .map_err(to_py)
}

/// A tune result given as a dict or as its JSON text, as JSON text.
fn json_text(py: Python<'_>, tuned: &Bound<'_, PyAny>) -> PyResult<String> {
    Ok(match tuned.extract::<String>() {
        Ok(s) => s,
        Err(_) => py
            .import("json")?
            .call_method1("dumps", (tuned,))
            .map_err(|_| {
                PyValueError::new_err("tuned must be what tune returns (a dict) or its JSON text")
            })?
            .extract()?,
    })
}

#[pymodule]
#[pyo3(name = "_native")]
fn rise_pso_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyEvaluator>()?;
    m.add_function(wrap_pyfunction!(devices, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_function(wrap_pyfunction!(study, m)?)?;
    m.add_function(wrap_pyfunction!(paper, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(export, m)?)?;
    Ok(())
}
