//! `rise-pso study`: many independent PSOs, their swarms evaluated in one batch; resumable,
//! shardable, and over a grid of settings with `--sweep`.

use std::path::PathBuf;

use clap::Args;

use super::args::{BackendArgs, Format, PsoArgs, ScenarioArgs};
use crate::error::Result;
use crate::ops::study::{run, StudyOptions};
use crate::report::{self, json_line, print_stdout};
use crate::signals::StopOnSignal;
use crate::study::Summary;

/// `study`'s flags.
// Each field documents itself as its --help text (a doc comment on a field would change
// --help).
#[allow(missing_docs)]
#[derive(Args, Debug)]
pub struct StudyArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub backend: BackendArgs,
    #[command(flatten)]
    pub pso: PsoArgs,
    /// Independent runs; run i uses seed S + i.
    #[arg(long, allow_negative_numbers = true)]
    pub runs: usize,
    /// Swarms evaluated together in one batch per iteration.
    #[arg(long, default_value_t = 64, allow_negative_numbers = true)]
    pub runs_per_batch: usize,
    /// Append each finished run to DIR/runs.jsonl and write DIR/summary.json; a shard writes
    /// into DIR/shards/I-of-N/ instead, so every task of an array can share one DIR.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Continue the study in --out DIR, skipping the runs already there.
    #[arg(long, requires = "out")]
    pub resume: bool,
    /// Only the runs with index = I (mod N); default inside a Slurm array: the task's position
    /// (SLURM_ARRAY_TASK_ID - MIN) / STEP of SLURM_ARRAY_TASK_COUNT.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// A grid axis, KEY=V1,V2,… (repeatable; keys: alpha1, start, horizon, dt, particles,
    /// iterations, vmax): one study per grid point, in DIR/KEY=V_… with --out.
    #[arg(long, value_name = "KEY=V1,V2")]
    pub sweep: Vec<String>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

impl StudyArgs {
    /// The flags as the operation's options.
    pub fn options(&self) -> StudyOptions {
        StudyOptions {
            scenario: self.scenario.options(),
            backend: self.backend.options(),
            pso: self.pso.options(),
            runs: self.runs,
            runs_per_batch: self.runs_per_batch,
            out: self.out.clone(),
            resume: self.resume,
            shard: self.shard.clone(),
            sweep: self.sweep.clone(),
        }
    }
}

/// Runs `study`.
pub fn exec(a: StudyArgs, quiet: bool) -> Result<()> {
    let o = a.options();
    let setup = super::args::load_setup(&o.scenario)?;
    // SIGTERM (a Slurm requeue or preemption) or Ctrl-C: stop before the next iteration, keep
    // the finished runs.
    let signals = StopOnSignal::install()?;
    let s = run(&o, setup, &|kept| signals.check(kept), quiet)?;
    match a.format {
        Format::Json => print_stdout(&s.json()?),
        Format::Text => print_stdout(&s.text()),
    }
}

/// A study's summary on stdout, as text or JSON (`study` and `merge`).
pub(super) fn print_summary(s: &Summary, format: Format) -> Result<()> {
    match format {
        Format::Json => print_stdout(&json_line(s)?),
        Format::Text => print_stdout(&report::study::summary_text(s)),
    }
}
