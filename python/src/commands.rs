//! `tune`, `study`, `compare` and `paper`: the library's operations ([`rise_pso::ops`]), the
//! ones the CLI's commands call, their report written by the CLI's JSON writer and parsed by
//! `json.loads`.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use rise_pso::error::Error;
use rise_pso::files::prepare_dir;
use rise_pso::ops::compare::CompareOptions;
use rise_pso::ops::paper::{self, PaperOptions};
use rise_pso::ops::study::{self, StudyOptions};
use rise_pso::ops::tune::{self, TuneOptions};
use rise_pso::ops::PsoOptions;
use rise_pso::pso::{Boundary, Topology};

use crate::settings::{seed, size, value_enum, Interrupt, Settings};
use crate::{json_loads, to_py};

/// The PSO keyword arguments, as the operations' PSO options.
pub(crate) struct Pso<'a, 'py> {
    pub particles: Option<&'a Bound<'py, PyAny>>,
    pub iterations: Option<&'a Bound<'py, PyAny>>,
    pub lower: Option<Vec<f64>>,
    pub upper: Option<Vec<f64>>,
    pub vmax: Option<f64>,
    pub seed: &'a Bound<'py, PyAny>,
    pub topology: Option<String>,
    pub neighbors: Option<&'a Bound<'py, PyAny>>,
    pub inertia_end: Option<f64>,
    pub boundary: Option<String>,
    pub stall_iterations: Option<&'a Bound<'py, PyAny>>,
    pub stall_tolerance: Option<f64>,
    pub verify_best: bool,
    pub tune_alpha1: bool,
    pub alpha1_bounds: Vec<f64>,
}

impl Pso<'_, '_> {
    fn options(&self) -> PyResult<PsoOptions> {
        let opt_size =
            |name: &str, v: Option<&Bound<'_, PyAny>>| v.map(|v| size(name, v)).transpose();
        Ok(PsoOptions {
            particles: opt_size("particles", self.particles)?,
            iterations: opt_size("iterations", self.iterations)?,
            lower: self.lower.clone(),
            upper: self.upper.clone(),
            vmax: self.vmax,
            seed: seed(self.seed)?,
            topology: self
                .topology
                .as_deref()
                .map(|t| value_enum::<Topology>("topology", t))
                .transpose()?,
            neighbors: opt_size("neighbors", self.neighbors)?,
            inertia_end: self.inertia_end,
            boundary: self
                .boundary
                .as_deref()
                .map(|b| value_enum::<Boundary>("boundary", b))
                .transpose()?,
            stall_iterations: opt_size("stall_iterations", self.stall_iterations)?,
            stall_tolerance: self.stall_tolerance,
            verify_best: self.verify_best,
            tune_alpha1: self.tune_alpha1,
            alpha1_bounds: self.alpha1_bounds.clone(),
        })
    }
}

/// Runs `f` with the GIL released and a stop check that runs Python's signal handlers before
/// every iteration; the exception a handler raised (KeyboardInterrupt) is what comes back.
fn interruptible<T: Send>(
    py: Python<'_>,
    f: impl FnOnce(&dyn Fn() -> rise_pso::Result<()>) -> rise_pso::Result<T> + Send,
) -> PyResult<T> {
    let stop = Interrupt::new();
    py.detach(|| f(&|| stop.check())).map_err(|e| stop.error(e))
}

pub(crate) fn tune<'py>(
    py: Python<'py>,
    s: Settings<'_, 'py>,
    p: Pso<'_, 'py>,
) -> PyResult<Bound<'py, PyAny>> {
    let (setup, scenario, backend) = s.resolve()?;
    let o = TuneOptions {
        scenario,
        backend,
        pso: p.options()?,
    };
    let json = interruptible(py, |stop| tune::run(&o, setup, stop, true)?.json())?;
    json_loads(py, &json)
}

/// `sweep`: {"alpha1": [1, 5], ...}, or "KEY=V1,V2" strings as --sweep takes them.
fn sweep_specs(sweep: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(sweep) = sweep.filter(|s| !s.is_none()) else {
        return Ok(Vec::new());
    };
    let text = |v: &Bound<'_, PyAny>| -> PyResult<String> {
        if v.is_instance_of::<PyString>() {
            v.extract()
        } else {
            Ok(v.str()?.to_string())
        }
    };
    if let Ok(d) = sweep.cast::<PyDict>() {
        let mut specs = Vec::new();
        for (k, values) in d.iter() {
            let values: Vec<String> = values
                .try_iter()
                .map_err(|_| {
                    to_py(Error::config(format!(
                        "sweep['{k}'] is not a list of values"
                    )))
                })?
                .map(|v| text(&v?))
                .collect::<PyResult<_>>()?;
            specs.push(format!("{}={}", text(&k)?, values.join(",")));
        }
        return Ok(specs);
    }
    if sweep.is_instance_of::<PyString>() {
        return Ok(vec![sweep.extract()?]);
    }
    sweep
        .try_iter()
        .map_err(|_| {
            to_py(Error::config(
                "sweep is a dict KEY -> values, or 'KEY=V1,V2' strings",
            ))
        })?
        .map(|v| v?.extract::<String>())
        .collect()
}

/// What `study` takes besides the scenario, backend and PSO settings.
pub(crate) struct Study<'a, 'py> {
    pub runs: &'a Bound<'py, PyAny>,
    pub runs_per_batch: &'a Bound<'py, PyAny>,
    pub out: Option<PathBuf>,
    pub resume: bool,
    pub shard: Option<String>,
    pub sweep: Option<&'a Bound<'py, PyAny>>,
}

pub(crate) fn study<'py>(
    py: Python<'py>,
    s: Settings<'_, 'py>,
    p: Pso<'_, 'py>,
    st: Study<'_, 'py>,
) -> PyResult<Bound<'py, PyAny>> {
    let (setup, scenario, backend) = s.resolve()?;
    if st.resume && st.out.is_none() {
        return Err(to_py(Error::config(
            "resume needs out (the study's folder)",
        )));
    }
    let o = StudyOptions {
        scenario,
        backend,
        pso: p.options()?,
        runs: size("runs", st.runs)?,
        runs_per_batch: size("runs_per_batch", st.runs_per_batch)?,
        out: st.out,
        resume: st.resume,
        shard: st.shard,
        sweep: sweep_specs(st.sweep)?,
    };
    let json = interruptible(py, |stop| {
        study::run(&o, setup, &|_kept| stop(), true)?.json()
    })?;
    json_loads(py, &json)
}

/// What `compare` takes beyond the scenario and PSO settings.
pub(crate) struct Compare<'a, 'py> {
    pub controllers: String,
    pub runs: &'a Bound<'py, PyAny>,
    pub test: Option<PathBuf>,
    pub out: Option<PathBuf>,
}

pub(crate) fn compare<'py>(
    py: Python<'py>,
    s: Settings<'_, 'py>,
    p: Pso<'_, 'py>,
    c: Compare<'_, 'py>,
) -> PyResult<Bound<'py, PyAny>> {
    let (_, scenario, backend) = s.resolve()?;
    let o = CompareOptions {
        scenario,
        backend,
        pso: p.options()?,
        controllers: c.controllers,
        runs: size("runs", c.runs)?,
        test: c.test,
        out: c.out,
    };
    let json = interruptible(py, |stop| {
        rise_pso::ops::compare::run(&o, stop, true)?.json()
    })?;
    json_loads(py, &json)
}

pub(crate) fn paper<'py>(
    py: Python<'py>,
    seed_: &Bound<'py, PyAny>,
    alpha1: Option<f64>,
    out: Option<PathBuf>,
    s: Settings<'_, 'py>,
) -> PyResult<Bound<'py, PyAny>> {
    let (_, _, backend) = s.resolve_paper("paper")?;
    let o = PaperOptions {
        seed: seed(seed_)?,
        backend,
    };
    let json = interruptible(py, |stop| {
        let base = paper::base_config(alpha1)?;
        let dir = out.as_deref().map(prepare_dir).transpose()?;
        let p = paper::run(&o, base, stop, true)?;
        if let Some(dir) = dir {
            p.write(&dir)?;
        }
        p.json()
    })?;
    json_loads(py, &json)
}
