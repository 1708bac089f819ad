//! A chain robot's configuration written back as one that reloads to it: the `settings` of
//! the reports for a robot read from a file. The sections read as for the paper's arm
//! (`ChainConfig::base`: the scenario's scalars, the controller's kind and boxes, `[pso]`,
//! `[cost]`) are serialized as they are; over them go the chain's own keys as the
//! configuration gave them ([`ChainSections`], relative paths made absolute), the file's
//! defaults written out where they decide the result (dt, the integrator).

use std::path::Path;

use serde_json::{Map, Value};

use super::robot_file::RobotFile;
use super::Config;
use crate::error::{Error, Result};

/// The chain's own keys as given: `[robot]` (the file, tip, gravity, friction, armature,
/// payload), `[scenario]` desired, disturbance, initial_offset, noise, and `[controller]`
/// torque_limit and per_joint. `[uncertainty]` is written from the set read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ChainSections {
    /// `[robot]`.
    pub robot: toml::Table,
    /// The chain's keys of `[scenario]`.
    pub scenario: toml::Table,
    /// The chain's keys of `[controller]`.
    pub controller: toml::Table,
}

impl ChainSections {
    /// The chain's keys of a configuration `table` as given (its `[robot]` is `robot`), read
    /// in `dir`: a trajectory file's path made absolute.
    pub(super) fn given(robot: &toml::Value, table: &toml::Table, dir: &Path) -> ChainSections {
        let mut s = ChainSections {
            robot: robot.as_table().cloned().unwrap_or_default(),
            ..ChainSections::default()
        };
        let sub = |k: &str| table.get(k).and_then(|v| v.as_table());
        if let Some(sc) = sub("scenario") {
            for k in ["disturbance", "initial_offset", "noise"] {
                if let Some(v) = sc.get(k) {
                    s.scenario.insert(k.into(), v.clone());
                }
            }
            if let Some(v) = sc.get("desired") {
                s.scenario
                    .insert("desired".into(), desired_absolute(v, dir));
            }
        }
        if let Some(v) = sub("controller").and_then(|c| c.get("torque_limit")) {
            s.controller.insert("torque_limit".into(), v.clone());
        }
        s
    }

    /// The keys the robot's reading resolved: the file (absolute, over a flag's or the
    /// table's), the tip, and per_joint (a flag's or the table's).
    pub(super) fn resolved(&mut self, file: &RobotFile, tip: &str, per_joint: bool) {
        self.robot.remove("urdf");
        self.robot.remove("mjcf");
        let key = match file {
            RobotFile::Urdf(_) => "urdf",
            RobotFile::Mjcf(_) => "mjcf",
        };
        self.robot
            .insert(key.into(), absolute(file.path(), Path::new("")).into());
        self.robot.insert("tip".into(), tip.into());
        self.controller.insert("per_joint".into(), per_joint.into());
    }
}

/// `p` taken from `dir` where it is relative, as a string.
fn absolute(p: &Path, dir: &Path) -> String {
    let p = if p.is_relative() {
        dir.join(p)
    } else {
        p.to_path_buf()
    };
    std::fs::canonicalize(&p).unwrap_or(p).display().to_string()
}

/// `[scenario.desired]` as given, its `file` (if any) made absolute.
fn desired_absolute(v: &toml::Value, dir: &Path) -> toml::Value {
    let mut v = v.clone();
    if let Some(t) = v.as_table_mut() {
        if let Some(toml::Value::String(f)) = t.get("file").cloned() {
            t.insert("file".into(), absolute(Path::new(&f), dir).into());
        }
    }
    v
}

/// The base sections with the chain's over them, as JSON: what reloads (as a TOML file or
/// Python's dict) to the same closed loop. `integrator` is always written, since an MJCF
/// file's own would otherwise take its place; an option not set (null) is left out.
pub fn chain_settings(base: &Config, sections: &ChainSections, integrator: &str) -> Result<Value> {
    let bad = |e: serde_json::Error| Error::config(format!("settings: {e}"));
    let mut v = serde_json::to_value(base).map_err(bad)?;
    let map = v
        .as_object_mut()
        .ok_or_else(|| Error::config("settings: not a table"))?;
    map.insert(
        "robot".into(),
        serde_json::to_value(&sections.robot).map_err(bad)?,
    );
    let scenario = section(map, "scenario");
    for k in ["desired", "disturbance", "initial_offset", "noise"] {
        scenario.remove(k);
    }
    for (k, x) in &sections.scenario {
        scenario.insert(k.clone(), serde_json::to_value(x).map_err(bad)?);
    }
    scenario.insert("integrator".into(), integrator.into());
    let controller = section(map, "controller");
    controller.remove("torque_limit");
    for (k, x) in &sections.controller {
        controller.insert(k.clone(), serde_json::to_value(x).map_err(bad)?);
    }
    map.remove("uncertainty");
    // A law other than RISE has its box in `[controller.<kind>]`, which is written; `[pso]`'s
    // bounds (the box as the swarm flies it) are then not a configuration's.
    if !base.controller.kind.is_rise() {
        let pso = section(map, "pso");
        pso.remove("lower");
        pso.remove("upper");
    }
    drop_nulls(&mut v);
    Ok(v)
}

/// Removes the keys whose value is null (an option not set), which TOML has no word for.
fn drop_nulls(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.retain(|_, x| !x.is_null());
            m.values_mut().for_each(drop_nulls);
        }
        Value::Array(a) => a.iter_mut().for_each(drop_nulls),
        _ => {}
    }
}

/// The table `key` of `map` (made one if absent).
fn section<'a>(map: &'a mut Map<String, Value>, key: &str) -> &'a mut Map<String, Value> {
    let v = map
        .entry(key.to_string())
        .or_insert_with(|| Value::Object(Map::new()));
    if !v.is_object() {
        *v = Value::Object(Map::new());
    }
    v.as_object_mut().expect("made a table above")
}
