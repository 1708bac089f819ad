//! The file a chain robot comes from (`--urdf`/`--mjcf` over `[robot] urdf`/`mjcf`), and an
//! MJCF's extras: its actuators, timestep and integrator.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::model::mjcf::{self, Actuator, MjcfOptions};
use crate::model::scenario::Integrator;
use crate::model::urdf::UrdfOptions;

/// The file a chain robot was read from.
#[derive(Clone, Debug, PartialEq)]
pub enum RobotFile {
    /// A URDF file.
    Urdf(PathBuf),
    /// A MuJoCo MJCF file.
    Mjcf(PathBuf),
}

impl RobotFile {
    /// The file.
    pub fn path(&self) -> &Path {
        match self {
            RobotFile::Urdf(p) | RobotFile::Mjcf(p) => p,
        }
    }
}

/// What an MJCF file says beyond the chain.
#[derive(Clone, Debug)]
pub struct MjcfExtras {
    /// The actuator on each joint, base to tip.
    pub actuators: Vec<Option<Actuator>>,
    /// `<option timestep>` \[s\].
    pub timestep: f64,
    /// `<option integrator>` as written.
    pub integrator: String,
}

/// The robot's file: the flag's (`--urdf` or `--mjcf`, `flags`) over `[robot]`'s (`urdf` and
/// `mjcf`, `keys`, relative to `dir`).
pub(super) fn robot_file(
    flags: (Option<&Path>, Option<&Path>),
    keys: (Option<&PathBuf>, Option<&PathBuf>),
    dir: &Path,
) -> Result<RobotFile> {
    let in_dir = |p: &PathBuf| {
        if p.is_relative() {
            dir.join(p)
        } else {
            p.clone()
        }
    };
    Ok(match (flags.0, flags.1, keys.0, keys.1) {
        (Some(_), Some(_), _, _) => return Err(Error::config("--urdf or --mjcf, not both")),
        (Some(p), None, _, _) => RobotFile::Urdf(p.to_path_buf()),
        (None, Some(p), _, _) => RobotFile::Mjcf(p.to_path_buf()),
        (None, None, Some(_), Some(_)) => {
            return Err(Error::config("robot.urdf or robot.mjcf, not both"))
        }
        (None, None, Some(p), None) => RobotFile::Urdf(in_dir(p)),
        (None, None, None, Some(p)) => RobotFile::Mjcf(in_dir(p)),
        (None, None, None, None) => {
            return Err(Error::config(
                "no robot file: give --urdf FILE, --mjcf FILE, robot.urdf or robot.mjcf",
            ))
        }
    })
}

/// An MJCF robot, read before the configuration's other sections so that `[scenario] dt`
/// defaults to its timestep where the configuration does not give one.
pub(super) fn read_mjcf(
    path: &Path,
    options: &UrdfOptions,
    gravity: Option<f64>,
    table: &mut toml::Table,
) -> Result<mjcf::MjcfRobot> {
    let robot = mjcf::load(
        path,
        &MjcfOptions {
            tip: options.tip.clone(),
            gravity,
            friction: options.friction,
            armature: options.armature.clone(),
            payload: options.payload,
        },
    )?;
    let scenario = table
        .entry("scenario")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if let Some(s) = scenario.as_table_mut() {
        s.entry("dt").or_insert(toml::Value::Float(robot.timestep));
        if !s.contains_key("integrator") {
            // `implicit` is run as implicitfast: the reports say both (the robot's integrator
            // as written, the settings' as run), docs/menagerie.md says what differs.
            let (integrator, _) = Integrator::of_mjcf(&robot.integrator)
                .map_err(|e| Error::config(format!("{}: {e}", path.display())))?;
            s.insert("integrator".into(), integrator.name().into());
        }
    }
    Ok(robot)
}
