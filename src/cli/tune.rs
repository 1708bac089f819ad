//! `rise-pso tune`: one PSO.

use clap::Args;

use super::args::{BackendArgs, Format, PsoArgs, ScenarioArgs};
use crate::error::Result;
use crate::ops::export;
use crate::ops::tune::{run, TuneOptions};
use crate::report::print_stdout;

/// `tune`'s flags.
#[allow(missing_docs)]
#[derive(Args, Debug)]
pub struct TuneArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub backend: BackendArgs,
    #[command(flatten)]
    pub pso: PsoArgs,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Also write the tuned law's export in FORMAT (ros2-control, mjcf or c; see `export`).
    #[arg(long, value_name = "FORMAT")]
    pub export: Option<crate::export::Format>,
    /// Where --export writes (default: tuned.yaml, tuned.xml or tuned.h).
    #[arg(long, value_name = "PATH", requires = "export")]
    pub export_out: Option<std::path::PathBuf>,
    /// Overwrite --export-out where it exists.
    #[arg(long, requires = "export")]
    pub force: bool,
}

/// Runs `tune` and prints its report.
pub fn exec(a: TuneArgs, quiet: bool) -> Result<()> {
    let o = TuneOptions {
        scenario: a.scenario.options(),
        backend: a.backend.options(),
        pso: a.pso.options(),
    };
    let setup = super::args::load_setup(&o.scenario)?;
    // Refused before the PSO runs: an output that exists, a law the format cannot express.
    let export = match a.export {
        Some(f) => {
            let out = a
                .export_out
                .clone()
                .unwrap_or_else(|| format!("tuned.{}", f.extension()).into());
            export::check_out(&out, a.force)?;
            export::check_format(&setup, f)?;
            Some((f, out))
        }
        None => None,
    };
    let t = run(&o, setup, &crate::pso::never, quiet)?;
    match a.format {
        Format::Json => print_stdout(&t.json()?)?,
        Format::Text => print_stdout(&t.text())?,
    }
    if let Some((f, out)) = export {
        let opts = export::ExportOptions::default();
        let text = export::text(&t.json()?, "this tune", f, &opts)?;
        export::write(&text, Some(&out), a.force)?;
    }
    Ok(())
}
