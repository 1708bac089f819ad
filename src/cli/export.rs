//! `rise-pso export`: a tune (compare, study) result's law as a ros2_control parameter file, an MJCF or a C
//! header.

use std::path::PathBuf;

use clap::Args;

use crate::error::Result;
use crate::export::Format;
use crate::ops::export::{check_out, read, text, write, ExportOptions};

/// The flags of `rise-pso export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// What `tune --format json` wrote, a `compare --format json` result (with --controller),
    /// or a study's folder (`study --out DIR`, or its study.json): its best finished run.
    #[arg(value_name = "TUNED.json")]
    tuned: PathBuf,
    /// ros2-control (a joint_trajectory_controller parameter file: PD, position), mjcf (the
    /// robot's MJCF with the tuned actuators: PD, position) or c (a C99 header of the sampled
    /// law: every law).
    #[arg(long, value_name = "FORMAT")]
    format: Format,
    /// Write the export to PATH instead of printing it.
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Overwrite --out where it exists.
    #[arg(long)]
    force: bool,
    /// mjcf: write the gains into this MJCF instead of the robot's own file.
    #[arg(long, value_name = "FILE")]
    mjcf: Option<PathBuf>,
    /// Of a `compare --format json` result: the controller whose best gains are exported.
    #[arg(long, value_name = "KIND")]
    controller: Option<crate::model::controller::Kind>,
}

/// Reads the tune result, writes the export.
pub fn exec(a: ExportArgs) -> Result<()> {
    if let Some(p) = &a.out {
        check_out(p, a.force)?;
    }
    let (json, source) = read(&a.tuned)?;
    let o = ExportOptions {
        mjcf: a.mjcf,
        controller: a.controller,
    };
    let s = text(&json, &source, a.format, &o)?;
    write(&s, a.out.as_deref(), a.force)
}
