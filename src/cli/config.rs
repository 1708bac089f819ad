//! `rise-pso config`: the paper's defaults as commented TOML.

use clap::Args;

use std::path::PathBuf;

use crate::config::Config;
use crate::error::{Error, Result};
use crate::model::mjcf::MjcfOptions;
use crate::model::urdf::UrdfOptions;
use crate::report::print_stdout;

/// The flags of `rise-pso config`.
#[derive(Args, Debug)]
pub struct ConfigArgs {
    /// Print the paper's defaults as TOML.
    #[arg(long)]
    print_default: bool,
    /// With --print-default: a commented template for this URDF robot instead (its joints,
    /// the limits read, lists of one value per joint).
    #[arg(long, value_name = "FILE")]
    urdf: Option<PathBuf>,
    /// With --print-default: a commented template for this MuJoCo MJCF robot instead (its
    /// joints, the limits read, the file's timestep and gravity).
    #[arg(long, value_name = "FILE", conflicts_with = "urdf")]
    mjcf: Option<PathBuf>,
    /// The link (URDF) or body (MJCF) the robot's chain ends at.
    #[arg(long, value_name = "LINK")]
    tip: Option<String>,
}

/// Prints [`Config::default`](crate::config::Config::default) as commented TOML; without
/// `--print-default` there is nothing to do, which is an input error.
pub fn exec(a: ConfigArgs) -> Result<()> {
    if !a.print_default {
        return Err(Error::input(
            "nothing to do: use `rise-pso config --print-default`",
        ));
    }
    if let Some(urdf) = &a.urdf {
        let options = UrdfOptions {
            tip: a.tip.clone(),
            ..UrdfOptions::default()
        };
        let model = crate::model::urdf::load(urdf, &options)?;
        super::args::warn(&model.warnings);
        return print_stdout(&crate::config::template::urdf(urdf, &model));
    }
    if let Some(mjcf) = &a.mjcf {
        let options = MjcfOptions {
            tip: a.tip.clone(),
            friction: true,
            ..MjcfOptions::default()
        };
        let robot = crate::model::mjcf::load(mjcf, &options)?;
        super::args::warn(&robot.model.warnings);
        let (integrator, _) = crate::model::scenario::Integrator::of_mjcf(&robot.integrator)
            .map_err(|e| Error::config(format!("{}: {e}", mjcf.display())))?;
        return print_stdout(&crate::config::template::mjcf(
            mjcf,
            &robot.model,
            robot.timestep,
            integrator,
        ));
    }
    if a.tip.is_some() {
        return Err(Error::config("--tip needs --urdf FILE or --mjcf FILE"));
    }
    let text = Config::default()
        .to_commented_toml()
        .map_err(|e| Error::config(format!("cannot serialize defaults: {e}")))?;
    print_stdout(&text)
}
