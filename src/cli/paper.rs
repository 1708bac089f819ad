//! `rise-pso paper`: the paper's Tables 2 and 3 regenerated, for both initial states, and
//! their sensitivity to α1.

use std::path::PathBuf;

use clap::Args;

use super::args::{BackendArgs, Format};
use crate::error::Result;
use crate::files::prepare_dir;
use crate::ops::paper::{base_config, run, PaperOptions};
use crate::report::print_stdout;

// Each field documents itself as its --help text (a doc comment on a field would change
// --help).
#[allow(missing_docs)]
#[derive(Args, Debug)]
pub struct PaperArgs {
    /// Seed of the PSO's random stream.
    #[arg(long, default_value_t = 7, allow_negative_numbers = true)]
    pub seed: u64,
    /// The scalar a of α1 = a·I.
    #[arg(long, allow_negative_numbers = true)]
    pub alpha1: Option<f64>,
    #[command(flatten)]
    pub backend: BackendArgs,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Also write paper.json, table3.csv and history.csv into DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Runs `paper`, writes `--out`'s files and prints its report.
pub fn exec(a: PaperArgs, quiet: bool) -> Result<()> {
    let base = base_config(a.alpha1)?;
    let out_dir = a.out.as_deref().map(prepare_dir).transpose()?;
    let o = PaperOptions {
        seed: a.seed,
        backend: a.backend.options(),
    };
    let p = run(&o, base, &crate::pso::never, quiet)?;
    if let Some(dir) = out_dir {
        p.write(&dir)?;
    }
    match a.format {
        Format::Json => print_stdout(&p.json()?),
        Format::Text => print_stdout(&p.text()),
    }
}
