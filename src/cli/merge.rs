//! `rise-pso merge`: the runs of a study's shards, combined into one summary; refused unless
//! they are exactly the runs 0..R−1 of one study (or `--allow-partial`).

use std::path::PathBuf;

use clap::Args;

use super::args::Format;
use super::study::print_summary;
use crate::error::{Error, Result};
use crate::files::prepare_dir;
use crate::report;
use crate::study::{collect, index_list, summarize};

/// `merge`'s flags.
#[derive(Args, Debug)]
pub struct MergeArgs {
    /// Study output directories: a study's --out DIR (every DIR/shards/I-of-N/ in it is
    /// found) or shard folders, each with a study.json and runs.jsonl.
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
    /// Also write the merged summary.json, study-history.csv and Fig. 3 into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Merge the runs that are there even if some are missing; the summary says
    /// "of": R and lists the "missing" runs.
    #[arg(long)]
    allow_partial: bool,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

/// Runs `merge`.
pub fn exec(a: MergeArgs) -> Result<()> {
    let c = collect(&a.dirs)?;
    let names = || {
        a.dirs
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(" ")
    };
    if c.results.is_empty() {
        return Err(Error::input(format!(
            "{}: no finished run of the study's {} is there",
            names(),
            c.of
        )));
    }
    if !c.missing.is_empty() && !a.allow_partial {
        return Err(Error::input(format!(
            "{}: {} of the study's {} runs are there; missing runs: {} (merge what is there with --allow-partial)",
            names(),
            c.results.len(),
            c.of,
            index_list(&c.missing)
        )));
    }
    let kind = c.kind;
    let mut summary = summarize(c.results)?;
    summary.controller = (!kind.is_rise()).then_some(kind);
    summary.gain_names = c.gain_names;
    if !c.missing.is_empty() {
        summary.of = Some(c.of);
        summary.missing = Some(c.missing);
    }
    if let Some(dir) = &a.out {
        prepare_dir(dir)?;
        report::study::write_outputs(dir, &summary)?;
    }
    print_summary(&summary, a.format)
}
