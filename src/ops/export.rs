//! `export`: a tune result's law written where it runs (`crate::export`). The result names the
//! robot, the law, its sample period, limits and gains, and its `settings` reload as the
//! configuration that tuned it, so the export needs nothing else: the law is read back from
//! the same setup the simulation ran.

use std::path::{Path, PathBuf};

use serde_json::Value;

use super::setup::Setup;
use crate::config::chain::{load_setup, RobotFlags, Source};
use crate::error::{Error, Result};
use crate::export::{c, mjcf, ros2, Format, TunedLaw};
use crate::model::controller::Kind;

/// What `export` takes beside the tune result.
#[derive(Clone, Debug, Default)]
pub struct ExportOptions {
    /// An MJCF to write the gains into instead of the robot's own file (`--mjcf`).
    pub mjcf: Option<PathBuf>,
    /// Of a `compare` result: the controller whose best gains are exported (`--controller`).
    pub controller: Option<Kind>,
}

/// The keys a tune result has (`report::tune::TuneReport`).
const TUNE_KEYS: [&str; 6] = [
    "gains",
    "controller",
    "robot",
    "settings",
    "best_cost",
    "version",
];

/// The setup a tune result's settings reload to and the gain vector it found, in the setup's
/// gain order; `source` names the result in errors.
pub fn reload(tuned: &Value, source: &str) -> Result<(Setup, Vec<f64>)> {
    let not = |why: String| {
        Error::input(format!(
            "{source} is not a tune result (what `tune --format json` writes): {why}"
        ))
    };
    let obj = tuned
        .as_object()
        .ok_or_else(|| not("not a JSON object".into()))?;
    if let Some(k) = TUNE_KEYS.iter().find(|k| !obj.contains_key(**k)) {
        return Err(not(format!("no '{k}'")));
    }
    let gains = obj["gains"]
        .as_object()
        .ok_or_else(|| not("'gains' is not an object".into()))?;
    let setup = reload_settings(&obj["settings"], source)?;
    let names = setup.gain_names(gains.len());
    let x = names
        .iter()
        .map(|n| gains.get(n).and_then(Value::as_f64))
        .collect::<Option<Vec<f64>>>()
        .filter(|_| names.len() == gains.len())
        .ok_or_else(|| {
            let got: Vec<&String> = gains.keys().collect();
            not(format!(
                "its gains {got:?} are not the robot's ({})",
                names.join(", ")
            ))
        })?;
    Ok((setup, x))
}

/// The setup a result's `settings` reload to; `source` names the result in errors.
fn reload_settings(settings: &Value, source: &str) -> Result<Setup> {
    let mut settings = settings.as_object().cloned().ok_or_else(|| {
        Error::input(format!(
            "{source} is not a tune result (what `tune --format json` writes): 'settings' is not an object"
        ))
    })?;
    // The nominal law is exported; the training set does not change it.
    settings.remove("uncertainty");
    let table: toml::Table = serde_json::from_value(without_nulls(Value::Object(settings)))
        .map_err(|e| {
            Error::input(format!(
                "{source}: its settings are not a configuration ({e})"
            ))
        })?;
    load_setup(Source::Table(&table), RobotFlags::default(), Ok)
        .map_err(|e| Error::config(format!("{source}: its settings do not reload: {e}")))
}

/// What `export` reads from `path`: a tune or compare result (its JSON text), or a study's
/// folder (or its study.json), whose best finished run becomes a tune result of it. Returns
/// the JSON text and the name the result goes by in messages and in the export's comment.
pub fn read(path: &Path) -> Result<(String, String)> {
    let shown = path.display().to_string();
    if path.is_dir() {
        return study_best(path);
    }
    let json = std::fs::read_to_string(path).map_err(|e| Error::io("cannot read", path, e))?;
    let v: Value = serde_json::from_str(&json).unwrap_or(Value::Null);
    let has = |k: &str| v.get(k).is_some();
    if has("median_history") && !has("gains") {
        return Err(Error::input(format!(
            "{shown} is a study's summary, without the settings: export the study's folder (its study.json has them)"
        )));
    }
    match has("fingerprint") && has("settings") && !has("gains") {
        true => study_best(path.parent().unwrap_or(Path::new(""))),
        false => Ok((json, shown)),
    }
}

/// The best finished run of the study in `dir` (least cost; the first run of it on a tie), as
/// a tune result of its gains, and its name (the folder's study.json, the run, its seed).
fn study_best(dir: &Path) -> Result<(String, String)> {
    let file = dir.join(crate::study::STUDY_FILE);
    let shown = file.display();
    let text = std::fs::read_to_string(&file).map_err(|e| {
        Error::input(format!(
            "{shown}: cannot read it ({e}); a study's folder holds it beside runs.jsonl (a sweep: one folder per point; shards: each shard's folder)"
        ))
    })?;
    let study: Value = serde_json::from_str(&text)
        .map_err(|e| Error::input(format!("{shown} is not a study's record: not JSON ({e})")))?;
    let runs = crate::study::read_runs(dir)?;
    let fingerprint = study["fingerprint"].as_str().unwrap_or("?");
    if let Some(r) = runs.iter().find(|r| r.fingerprint != fingerprint) {
        return Err(Error::input(format!(
            "{}: run {} has fingerprint {}, not the study's {fingerprint} (other settings)",
            dir.join(crate::study::RUNS_FILE).display(),
            r.run,
            r.fingerprint
        )));
    }
    let best = runs
        .iter()
        .filter(|r| r.best_cost.is_finite())
        .min_by(|a, b| a.best_cost.total_cmp(&b.best_cost).then(a.run.cmp(&b.run)))
        .ok_or_else(|| {
            Error::input(format!(
                "{}: no finished run with a finite cost to export",
                dir.display()
            ))
        })?;
    let source = format!(
        "{shown}, run {} (seed {}), the best of {} finished",
        best.run,
        best.seed,
        runs.len()
    );
    let setup = reload_settings(&study["settings"], &source)?;
    let names = setup.gain_names(best.best.len());
    let gains: serde_json::Map<String, Value> = names
        .into_iter()
        .zip(&best.best)
        .map(|(n, v)| (n, Value::from(*v)))
        .collect();
    let tuned = serde_json::json!({
        "gains": gains,
        "controller": setup.kind().name(),
        "robot": study["robot"],
        "settings": study["settings"],
        "best_cost": best.best_cost,
        "version": study["version"],
    });
    Ok((tuned.to_string(), source))
}

/// `v` with every null left out (TOML has none: an absent key is what a null setting says).
fn without_nulls(v: Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.into_iter()
                .filter(|(_, x)| !x.is_null())
                .map(|(k, x)| (k, without_nulls(x)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.into_iter().map(without_nulls).collect()),
        x => x,
    }
}

/// The best gains of controller `kind` in a `compare` result, as a tune result of them.
fn compare_best(all: &Value, kinds: &Value, source: &str, kind: Option<Kind>) -> Result<Value> {
    let list = kinds.as_array().map(Vec::as_slice).unwrap_or(&[]);
    let names: Vec<&str> = list
        .iter()
        .filter_map(|k| k["controller"].as_str())
        .collect();
    let Some(kind) = kind else {
        return Err(Error::input(format!(
            "{source} is a compare result: give --controller ({})",
            names.join(", ")
        )));
    };
    let k = list
        .iter()
        .find(|k| k["controller"].as_str() == Some(kind.name()))
        .ok_or_else(|| {
            Error::input(format!(
                "{source} compares {}, not {kind}",
                names.join(", ")
            ))
        })?;
    Ok(serde_json::json!({
        "gains": k["best_gains"],
        "controller": kind.name(),
        "robot": all["robot"],
        "settings": k["settings"],
        "best_cost": k["summary"]["best"],
        "version": all["version"],
    }))
}

/// The law of the gain set `x` (in [`Setup::gain_names`]' order) as the simulation runs it,
/// per joint; `provenance` names where it came from. Each joint's gains are checked as the
/// kind's.
pub fn tuned_law(setup: &Setup, x: &[f64], provenance: String) -> Result<TunedLaw> {
    setup.check_dim(x.len())?;
    let (kind, n, cfg) = (setup.kind(), setup.joints(), setup.config());
    let per_joint = setup.per_joint();
    let per = if per_joint { x.len() / n } else { x.len() };
    let at = |k: usize, j: usize| if per_joint { x[k * n + j] } else { x[k] };
    let gains: Vec<Vec<f64>> = (0..n)
        .map(|j| (0..kind.dim()).map(|k| at(k, j)).collect())
        .collect();
    for g in &gains {
        kind.gains(g).map_err(Error::input)?;
    }
    let alpha1 = (0..n)
        .map(|j| match kind.is_rise() && per == 4 {
            true => at(3, j),
            false => cfg.controller.alpha1,
        })
        .collect();
    let robot = setup.robot();
    Ok(TunedLaw {
        robot: robot.name,
        joints: robot.joints.into_iter().map(|j| j.name).collect(),
        kind,
        gains,
        alpha1,
        settings: setup.law_settings(),
        provenance,
    })
}

/// The export of a tune result (its JSON text, `source` naming it) in `format`, or the
/// one-line reason it cannot be written.
pub fn text(json: &str, source: &str, format: Format, o: &ExportOptions) -> Result<String> {
    let tuned: Value = serde_json::from_str(json).map_err(|e| {
        Error::input(format!(
            "{source} is not a tune result (what `tune --format json` writes): not JSON ({e})"
        ))
    })?;
    let tuned = match tuned.get("kinds") {
        Some(kinds) => compare_best(&tuned, kinds, source, o.controller)?,
        None if o.controller.is_some() => {
            return Err(Error::input(format!(
                "--controller picks a controller of a compare result, and {source} is not one"
            )))
        }
        None => tuned,
    };
    let (setup, x) = reload(&tuned, source)?;
    let version = tuned["version"].as_str().unwrap_or("?");
    let provenance = format!("{source} (tuned by rise-pso {version})");
    let law = tuned_law(&setup, &x, provenance)?;
    if let Some(why) = refusal(&law, format) {
        return Err(Error::config(format!("cannot export as {format}: {why}")));
    }
    Ok(match format {
        Format::C => c::header(&law),
        Format::Ros2Control => ros2::parameters(&law),
        Format::Mjcf => mjcf_text(&setup, &law, o)?,
    })
}

/// The MJCF of a tuned chain: its own MJCF (or `o.mjcf`) rewritten, or a URDF's chain written.
fn mjcf_text(setup: &Setup, law: &TunedLaw, o: &ExportOptions) -> Result<String> {
    let u = chain_for_mjcf(setup)?;
    let file = match (&o.mjcf, &u.robot) {
        (Some(p), _) => Some(p.clone()),
        (None, crate::config::chain::RobotFile::Mjcf(p)) => Some(p.clone()),
        (None, _) => None,
    };
    let Some(file) = file else {
        let timestep = match law.settings.hold {
            crate::model::controller::Hold::Setpoint => {
                law.settings.sample_period.unwrap_or(law.settings.dt)
            }
            crate::model::controller::Hold::Torque => law.settings.dt,
        };
        return Ok(mjcf::chain_mjcf(law, &u.closed_loop.model, timestep));
    };
    let text = std::fs::read_to_string(&file).map_err(|e| Error::io("cannot read", &file, e))?;
    let actuators = u.mjcf.as_ref().map_or(&[][..], |m| &m.actuators[..]);
    mjcf::rewrite(law, &text, &file.display().to_string(), actuators).map_err(Error::config)
}

/// Refuses, before a tune, a format that cannot express `setup`'s law (its kind, sample
/// period and hold decide; the gains do not).
pub fn check_format(setup: &Setup, format: Format) -> Result<()> {
    let dim = setup.per_joint_dims().map_or(setup.kind().dim(), |d| d[0]);
    let law = tuned_law(setup, &vec![1.0; dim], String::new())?;
    if format == Format::Mjcf {
        chain_for_mjcf(setup)?;
    }
    match refusal(&law, format) {
        Some(why) => Err(Error::config(format!("cannot export as {format}: {why}"))),
        None => Ok(()),
    }
}

/// The chain an MJCF is written for; the paper's arm, which has none, is refused.
fn chain_for_mjcf(setup: &Setup) -> Result<&crate::config::chain::ChainConfig> {
    setup.chain("").map_err(|_| {
        Error::config(
            "cannot export as mjcf: the paper's arm is the paper's closed form, not a file MuJoCo loads: export it as c or ros2-control, or tune its URDF twin tests/data/urdf/paper_arm.urdf",
        )
    })
}

/// Why `format` cannot express `law`, or None.
fn refusal(law: &TunedLaw, format: Format) -> Option<String> {
    match format {
        Format::C => c::refusal(law),
        Format::Ros2Control => ros2::refusal(law),
        Format::Mjcf => mjcf::refusal(law),
    }
}

/// Writes `text` to `out` (refused where it exists, unless `force`), or to stdout.
pub fn write(text: &str, out: Option<&Path>, force: bool) -> Result<()> {
    match out {
        None => crate::report::print_stdout(text),
        Some(p) => {
            check_out(p, force)?;
            crate::files::write_atomic(p, text.as_bytes())
        }
    }
}

/// Refuses an existing output file without `force`.
pub fn check_out(p: &Path, force: bool) -> Result<()> {
    if p.exists() && !force {
        return Err(Error::input(format!(
            "{} exists: give --force to overwrite it",
            p.display()
        )));
    }
    Ok(())
}
