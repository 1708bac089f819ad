//! `rise-pso merge`: the runs of study shards, combined into one summary.

use std::path::PathBuf;

use clap::Args;

use super::args::Format;
use super::study::print_summary;
use crate::error::{Error, Result};
use crate::files::prepare_dir;
use crate::report;
use crate::study::{read_runs, summarize};

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Study output directories (each with a runs.jsonl).
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
    /// Also write the merged summary.json into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

pub fn exec(a: MergeArgs) -> Result<()> {
    let mut all = Vec::new();
    for d in &a.dirs {
        let runs = read_runs(d)?;
        if runs.is_empty() {
            return Err(Error::input(format!(
                "{} holds no runs.jsonl with finished runs",
                d.display()
            )));
        }
        all.extend(runs);
    }
    all.sort_by_key(|r| r.run);
    for w in all.windows(2) {
        if w[0].run == w[1].run && w[0] != w[1] {
            return Err(Error::input(format!(
                "run {} appears twice with different results",
                w[0].run
            )));
        }
    }
    let summary = summarize(all)?;
    if let Some(dir) = &a.out {
        prepare_dir(dir)?;
        report::study::write_outputs(dir, &summary)?;
    }
    print_summary(&summary, a.format)
}
