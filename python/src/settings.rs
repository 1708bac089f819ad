//! Python arguments as the library's operation options ([`rise_pso::ops::options`]), so that
//! it turns them into a configuration and an evaluator exactly as it does for the command
//! line.

use std::path::PathBuf;
use std::sync::Mutex;

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use rise_pso::choice::{parse_choice, Choice};

use rise_pso::error::Error;
use rise_pso::eval::gpu::Precision;
use rise_pso::ops::{Backend, BackendOptions, Notify, ScenarioOptions, Setup};

use crate::to_py;

/// A whole number >= 0 (a size, a count, a seed), refused with a ValueError otherwise.
pub(crate) fn size(name: &str, v: &Bound<'_, PyAny>) -> PyResult<usize> {
    let n = if v.is_instance_of::<PyBool>() {
        None
    } else {
        v.extract::<u64>()
            .ok()
            .and_then(|n| usize::try_from(n).ok())
    };
    n.ok_or_else(|| {
        to_py(Error::config(format!(
            "{name} must be a whole number >= 0, got {}",
            v.repr().map_or_else(|_| "?".to_string(), |r| r.to_string())
        )))
    })
}

/// A seed: a whole number in 0..2^64.
pub(crate) fn seed(v: &Bound<'_, PyAny>) -> PyResult<u64> {
    if !v.is_instance_of::<PyBool>() {
        if let Ok(n) = v.extract::<u64>() {
            return Ok(n);
        }
    }
    Err(to_py(Error::config(format!(
        "seed must be a whole number in 0..2^64, got {}",
        v.repr().map_or_else(|_| "?".to_string(), |r| r.to_string())
    ))))
}

/// The scenario and backend arguments every entry point takes.
pub(crate) struct Settings<'a, 'py> {
    pub config: Option<&'a Bound<'py, PyAny>>,
    pub urdf: Option<PathBuf>,
    pub mjcf: Option<PathBuf>,
    pub tip: Option<String>,
    pub per_joint: bool,
    pub start: Option<String>,
    pub alpha1: Option<f64>,
    pub controller: Option<String>,
    pub horizon: Option<f64>,
    pub dt: Option<f64>,
    pub integrator: Option<String>,
    pub uncertainty: Option<PathBuf>,
    pub aggregate: Option<String>,
    pub backend: &'a str,
    pub precision: Option<&'a str>,
    pub adapter: Option<String>,
    pub threads: Option<&'a Bound<'py, PyAny>>,
}

/// A setting's text as the CLI parses its flag, refused with the flag's name.
fn parsed<T>(
    name: &str,
    v: Option<String>,
    parse: impl Fn(&str) -> Result<T, String>,
) -> PyResult<Option<T>> {
    v.map(|s| parse(&s).map_err(|m| to_py(Error::config(format!("{name}: {m}")))))
        .transpose()
}

/// The value named `s` of a named setting, refused with the setting's name.
pub(crate) fn value_enum<T: Choice>(name: &str, s: &str) -> PyResult<T> {
    parse_choice::<T>(s).map_err(|m| to_py(Error::config(format!("{name} {m}"))))
}

/// A config dict as JSON text (the TOML's sections and keys).
/// A Python value of a configuration dict as TOML's: a dict is a table, a list or tuple an
/// array, and bool, int, float and str themselves; anything else (None included: TOML has no
/// null) is refused, naming its key.
fn toml_value(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    let bad = |what: String| to_py(Error::config(format!("config dict: {key}: {what}")));
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(toml::Value::Table(toml_table(d, key)?));
    }
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        let n: i64 = v.extract().map_err(|_| {
            bad(format!(
                "{} is too large",
                v.str().map_or_else(|_| "?".to_string(), |s| s.to_string())
            ))
        })?;
        return Ok(toml::Value::Integer(n));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        return v
            .try_iter()?
            .map(|x| toml_value(&x?, key))
            .collect::<PyResult<Vec<_>>>()
            .map(toml::Value::Array);
    }
    let shown = v.repr().map_or_else(|_| "?".to_string(), |r| r.to_string());
    Err(bad(format!(
        "{shown} is no configuration value (give a dict, list, bool, int, float or str)"
    )))
}

/// A configuration dict (the TOML's sections and keys) as a TOML table; `at` is where it is
/// (empty at the top).
fn toml_table(d: &Bound<'_, PyDict>, at: &str) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in d.iter() {
        let Ok(k) = k.extract::<String>() else {
            return Err(to_py(Error::config(format!(
                "config dict: the keys of {} must be strings",
                if at.is_empty() { "the dict" } else { at }
            ))));
        };
        let key = if at.is_empty() {
            k.clone()
        } else {
            format!("{at}.{k}")
        };
        t.insert(k, toml_value(&v, &key)?);
    }
    Ok(t)
}

impl Settings<'_, '_> {
    /// What is simulated (the config file or dict, a URDF robot, then the overrides), the
    /// scenario options, and the backend options.
    pub fn resolve(&self) -> PyResult<(Setup, ScenarioOptions, BackendOptions)> {
        let (path, dict) = match self.config {
            None => (None, None),
            Some(c) if c.is_none() => (None, None),
            Some(c) if c.is_instance_of::<PyDict>() => (None, Some(c)),
            Some(c) => (Some(c.extract::<PathBuf>()?), None),
        };
        let table = dict.map(|d| toml_table(d.cast()?, "")).transpose()?;
        let scenario = ScenarioOptions {
            config: path,
            table,
            urdf: self.urdf.clone(),
            mjcf: self.mjcf.clone(),
            tip: self.tip.clone(),
            per_joint: self.per_joint,
            start: parsed("start", self.start.clone(), str::parse)?,
            alpha1: self.alpha1,
            controller: parsed("controller", self.controller.clone(), str::parse)?,
            horizon: self.horizon,
            dt: self.dt,
            integrator: parsed("integrator", self.integrator.clone(), str::parse)?,
            uncertainty: self.uncertainty.clone(),
            aggregate: parsed("aggregate", self.aggregate.clone(), str::parse)?,
        };
        let setup = scenario.load_setup().map_err(to_py)?;
        let backend = BackendOptions {
            backend: value_enum::<Backend>("backend", self.backend)?,
            threads: self.threads.map(|t| size("threads", t)).transpose()?,
            precision: self
                .precision
                .map(|p| value_enum::<Precision>("precision", p))
                .transpose()?,
            adapter: self.adapter.clone(),
            notify: Notify(|line| eprintln!("rise-pso: {line}")),
            ..BackendOptions::default()
        };
        Ok((setup, scenario, backend))
    }

    /// As [`Settings::resolve`], for what takes the paper's arm only: a URDF robot is refused
    /// in one line naming what does take one.
    pub fn resolve_paper(
        &self,
        what: &str,
    ) -> PyResult<(rise_pso::config::Config, ScenarioOptions, BackendOptions)> {
        let (setup, scenario, backend) = self.resolve()?;
        let refusal = format!("{what} takes the paper's arm only (its tables are the paper's)");
        let c = setup.closed_form(&refusal).map_err(to_py)?.clone();
        Ok((c, scenario, backend))
    }
}

/// The stop check of a long run: re-attaches to Python and runs its signal handlers
/// (`py.check_signals()`), keeping the exception one raised (KeyboardInterrupt on Ctrl-C).
pub(crate) struct Interrupt {
    raised: Mutex<Option<PyErr>>,
}

impl Interrupt {
    pub fn new() -> Interrupt {
        Interrupt {
            raised: Mutex::new(None),
        }
    }

    /// Asked between iterations: `Err(Interrupted)` once a Python signal handler raised.
    pub fn check(&self) -> rise_pso::Result<()> {
        Python::attach(|py| py.check_signals()).map_err(|e| {
            let message = format!("stopped by {e}");
            *self.raised.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
            Error::Interrupted {
                message,
                exit_code: 130,
            }
        })
    }

    /// The exception for `e`: the one a signal handler raised, if `e` is its interruption.
    pub fn error(&self, e: Error) -> PyErr {
        let raised = self.raised.lock().unwrap_or_else(|p| p.into_inner()).take();
        match (e, raised) {
            (Error::Interrupted { .. }, Some(raised)) => raised,
            (e, _) => to_py(e),
        }
    }
}
