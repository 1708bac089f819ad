//! The whole configuration: robot, scenario, controller and PSO settings, each with the
//! paper's defaults. Loaded from TOML; command-line flags override it.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::rise::ControllerParams;
use crate::model::robot::RobotParams;
use crate::model::scenario::Scenario;
use crate::pso::PsoSettings;
use crate::sim::ClosedLoop;

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub robot: RobotParams,
    pub scenario: Scenario,
    pub controller: ControllerParams,
    pub pso: PsoSettings,
}

impl Config {
    /// Reads a TOML file; a missing field takes the paper's default, an unknown one is an error.
    pub fn load(path: &Path) -> Result<Config> {
        let text =
            std::fs::read_to_string(path).map_err(|e| Error::io("cannot read config", path, e))?;
        Config::parse(&text).map_err(|msg| Error::config(format!("{}: {msg}", path.display())))
    }

    /// Parses TOML text; the error is one line, with its line number.
    pub fn parse(text: &str) -> std::result::Result<Config, String> {
        toml::from_str::<Config>(text).map_err(|e| {
            let msg = e.message().trim().replace('\n', " ");
            match e.span() {
                Some(span) => {
                    let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                    format!("line {line}: {msg}")
                }
                None => msg,
            }
        })
    }

    /// The validated closed loop this configuration describes.
    pub fn closed_loop(&self) -> Result<ClosedLoop> {
        ClosedLoop::new(&self.robot, &self.scenario, &self.controller)
    }
}
