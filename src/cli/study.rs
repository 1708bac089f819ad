//! `rise-pso study`: many independent PSOs, their swarms evaluated in one batch; resumable,
//! shardable, and over a grid of settings with `--sweep`.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use clap::Args;

use super::args::{check_runs, BackendArgs, Format, PsoArgs, ScenarioArgs};
use super::{progress, Backends};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::files::{prepare_dir, write_atomic};
use crate::pso;
use crate::report::study::StudyRecord;
use crate::report::{self, json_line, print_stdout, to_json};
use crate::signals::StopOnSignal;
use crate::study::{
    append_run, drop_unfinished_line, fingerprint, read_runs, run_waves, summarize, DirLock, Shard,
    StudyHead, Summary, Waves, STUDY_FILE,
};

/// `study`'s flags.
// Public fields, so that the Python binding builds the same flags; each documents itself as
// its --help text (a doc comment on a field would change --help).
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

/// What `study` computed: one summary, or one per grid point with `--sweep`.
pub enum Studied {
    /// The study's summary.
    One(Box<Summary>),
    /// Each point's (key, value) pairs and summary, in grid order.
    Sweep(Vec<(Vec<(String, String)>, Summary)>),
}

/// Runs `study` on `base` (what `a.scenario` describes, or a configuration from elsewhere) with
/// the rest of `a`. `stop(kept)` is asked before every iteration (see [`Waves::stop`]); `kept`
/// says what an interruption there keeps (the CLI's signal check puts it in its message).
/// Progress bars unless `quiet`.
pub fn run(
    a: &StudyArgs,
    mut base: Config,
    stop: &dyn Fn(&str) -> Result<()>,
    quiet: bool,
) -> Result<Studied> {
    a.pso.dim_for(base.controller.kind)?;
    a.pso.apply(&mut base.pso)?;
    let axes = parse_sweeps(&a.sweep)?;
    let points = sweep_points(&base, &axes)?;
    check_runs(a.runs, a.pso.seed)?;
    if a.runs_per_batch == 0 {
        return Err(Error::config("--runs-per-batch must be at least 1"));
    }
    let shard = shard_from(a.shard.as_deref())?;
    let backends = Backends::new(&a.backend);
    let ctx = Ctx {
        a,
        backends: &backends,
        shard,
        stop,
        quiet,
    };
    if axes.is_empty() {
        let s = study_point(&ctx, &base, a.out.as_deref())?;
        return Ok(Studied::One(Box::new(s)));
    }
    let mut summaries = Vec::new();
    for (labels, cfg) in points {
        let dir = a
            .out
            .as_ref()
            .map(|d| d.join(report::study::point_dir_name(&labels)));
        let s = study_point(&ctx, &cfg, dir.as_deref())?;
        summaries.push((labels, s));
    }
    // The whole sweep (not a shard of it): each point's best tuning, tracking against
    // chattering.
    if let Some(dir) = a.out.as_deref().filter(|_| shard == Shard::ALL) {
        report::study::write_tradeoff(dir, &Studied::points(&summaries))?;
    }
    Ok(Studied::Sweep(summaries))
}

impl Studied {
    fn points(v: &[(Vec<(String, String)>, Summary)]) -> Vec<(&[(String, String)], Summary)> {
        v.iter().map(|(l, s)| (l.as_slice(), s.clone())).collect()
    }

    /// What `study --format json` prints.
    pub fn json(&self) -> Result<String> {
        match self {
            Studied::One(s) => json_line(s),
            Studied::Sweep(v) => report::study::sweep_json(&Self::points(v)),
        }
    }

    /// What `study` prints.
    pub fn text(&self) -> String {
        match self {
            Studied::One(s) => report::study::summary_text(s),
            Studied::Sweep(v) => report::study::sweep_text(&Self::points(v)),
        }
    }
}

/// Runs `study`.
pub fn exec(a: StudyArgs, quiet: bool) -> Result<()> {
    let base = a.scenario.load_config()?;
    // SIGTERM (a Slurm requeue or preemption) or Ctrl-C: stop before the next iteration, keep
    // the finished runs.
    let signals = StopOnSignal::install()?;
    let s = run(&a, base, &|kept| signals.check(kept), quiet)?;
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

/// What every grid point of one `study` shares.
struct Ctx<'a> {
    a: &'a StudyArgs,
    backends: &'a Backends<'a>,
    shard: Shard,
    stop: &'a dyn Fn(&str) -> Result<()>,
    quiet: bool,
}

/// One study: the runs of the shard not yet in its folder under `out`, then the summary of
/// all runs there.
fn study_point(ctx: &Ctx, cfg: &Config, out: Option<&Path>) -> Result<Summary> {
    let (a, shard) = (ctx.a, ctx.shard);
    let cfg = cfg.clone();
    if a.runs_per_batch.saturating_mul(cfg.pso.particles) > pso::MAX_PARTICLES {
        return Err(Error::config(format!(
            "--runs-per-batch x particles must be at most {}",
            pso::MAX_PARTICLES
        )));
    }

    let ensemble = cfg.ensemble()?;
    let out = out.map(|d| shard.dir(d));
    // Held until this point's runs are written: a second process on the same folder (the same
    // shard started twice) is refused.
    let _lock = match &out {
        Some(dir) => {
            prepare_dir(dir)?;
            let lock = DirLock::acquire(dir)?;
            drop_unfinished_line(dir)?;
            Some(lock)
        }
        None => None,
    };
    let mut ev = ctx.backends.make(ensemble)?;
    // Every setting that shapes a run's result, the backend and precision included.
    let fp = fingerprint(&to_json(&(
        &cfg,
        a.runs,
        a.pso.seed,
        ev.backend(),
        ev.precision(),
    ))?);

    let mut done = Vec::new();
    if let Some(dir) = &out {
        done = read_runs(dir)?;
        if !done.is_empty() && !a.resume {
            return Err(Error::input(format!(
                "{} already holds {} runs of a study; pass --resume to continue it, or choose another --out",
                dir.display(),
                done.len()
            )));
        }
        let head = std::fs::read_to_string(dir.join(STUDY_FILE))
            .ok()
            .and_then(|t| serde_json::from_str::<StudyHead>(&t).ok());
        if let Some(h) = head.filter(|h| h.fingerprint != fp) {
            return Err(Error::input(format!(
                "{} holds a study with other settings (fingerprint {}, this one {fp}); nothing was changed",
                dir.display(),
                h.fingerprint
            )));
        }
        if let Some(r) = done.iter().find(|r| r.fingerprint != fp) {
            return Err(Error::input(format!(
                "{} holds a study with other settings (run {} has fingerprint {}, this one {fp}); nothing was changed",
                dir.display(),
                r.run,
                r.fingerprint
            )));
        }
    }
    if let Some(dir) = &out {
        // Provenance: every setting, the seeds, the backend and adapter, the tool's version.
        let record = StudyRecord {
            version: env!("CARGO_PKG_VERSION"),
            fingerprint: &fp,
            runs: a.runs,
            seed: a.pso.seed,
            backend: ev.backend(),
            precision: ev.precision(),
            adapter: ev.device(),
            shard: (shard != Shard::ALL).then(|| format!("{}/{}", shard.index, shard.of)),
            settings: &cfg,
        };
        let path = dir.join(STUDY_FILE);
        if !path.exists() {
            write_atomic(&path, json_line(&record)?.as_bytes())?;
        }
    }
    let have: HashSet<usize> = done.iter().map(|r| r.run).collect();
    let todo: Vec<(usize, u64)> = (0..a.runs)
        .filter(|i| shard.contains(*i) && !have.contains(i))
        .map(|i| (i, a.pso.seed + i as u64))
        .collect();
    let mut results = done;
    if !todo.is_empty() {
        let bar = progress(ctx.quiet, todo.len() as u64, "study runs");
        let kept = match &out {
            Some(dir) => format!(
                "the finished runs are in {}; run the same command with --resume to go on",
                dir.display()
            ),
            None => "nothing was kept (no --out)".to_string(),
        };
        let stop = || (ctx.stop)(&kept);
        let waves = Waves {
            per_batch: a.runs_per_batch,
            fingerprint: &fp,
            threads: a.backend.threads,
            stop: &stop,
        };
        run_waves(&cfg.pso, &todo, &waves, ev.as_mut(), |r| {
            if let Some(dir) = &out {
                append_run(dir, r)?;
            }
            results.push(r.clone());
            bar.inc(1);
            Ok(())
        })?;
        bar.finish_and_clear();
    }
    let mut summary = summarize(results)?;
    let kind = cfg.controller.kind;
    summary.controller = (!kind.is_rise()).then_some(kind);
    if let Some(dir) = &out {
        report::study::write_outputs(dir, &summary)?;
    }
    Ok(summary)
}

/// `--shard I/N`, else the Slurm array task's position, else every run.
fn shard_from(arg: Option<&str>) -> Result<Shard> {
    if let Some(s) = arg {
        return Shard::parse(s).map_err(|m| Error::config(format!("--shard: {m}")));
    }
    Shard::from_slurm(|k| std::env::var(k).ok())
        .map(|s| s.unwrap_or(Shard::ALL))
        .map_err(|m| Error::config(format!("the Slurm array's shard: {m}")))
}

/// Parses `--sweep KEY=V1,V2,…` axes.
fn parse_sweeps(specs: &[String]) -> Result<Vec<(String, Vec<String>)>> {
    const KEYS: [&str; 11] = [
        "alpha1",
        "start",
        "horizon",
        "dt",
        "particles",
        "iterations",
        "vmax",
        "torque_limit",
        "sample_period",
        "rms_tau",
        "tv_tau",
    ];
    let mut axes: Vec<(String, Vec<String>)> = Vec::new();
    for spec in specs {
        let (k, v) = spec
            .split_once('=')
            .ok_or_else(|| Error::config(format!("--sweep '{spec}' is not KEY=V1,V2,...")))?;
        let k = k.trim();
        if !KEYS.contains(&k) {
            return Err(Error::config(format!(
                "--sweep key '{k}' is not one of {}",
                KEYS.join(", ")
            )));
        }
        if axes.iter().any(|(a, _)| a == k) {
            return Err(Error::config(format!("--sweep key '{k}' given twice")));
        }
        let values: Vec<String> = v.split(',').map(|x| x.trim().to_string()).collect();
        if values.iter().any(String::is_empty) {
            return Err(Error::config(format!(
                "--sweep '{spec}' has an empty value"
            )));
        }
        axes.push((k.to_string(), values));
    }
    Ok(axes)
}

/// Sets one swept setting.
fn apply_sweep(cfg: &mut Config, key: &str, value: &str) -> Result<()> {
    let bad = |what: &str| Error::config(format!("--sweep {key}={value}: not {what}"));
    let float = || value.parse::<f64>().map_err(|_| bad("a number"));
    let count = || value.parse::<usize>().map_err(|_| bad("a whole number"));
    match key {
        "alpha1" => cfg.controller.alpha1 = float()?,
        "horizon" => cfg.scenario.horizon = float()?,
        "dt" => cfg.scenario.dt = float()?,
        "vmax" => cfg.pso.vmax = float()?,
        "particles" => cfg.pso.particles = count()?,
        "iterations" => cfg.pso.iterations = count()?,
        "start" => cfg.scenario.start = value.parse().map_err(|m: String| Error::config(m))?,
        // The same limit on every joint.
        "torque_limit" => cfg.controller.torque_limit = Some([float()?; 3]),
        "sample_period" => cfg.controller.sample_period = Some(float()?),
        "rms_tau" => cfg.cost.rms_tau = float()?,
        "tv_tau" => cfg.cost.tv_tau = float()?,
        _ => return Err(bad("a sweepable key")),
    }
    Ok(())
}

/// A grid point: its (key, value) pairs and its configuration.
type SweepPointConfig = (Vec<(String, String)>, Config);

/// Every point of the grid, all validated.
fn sweep_points(base: &Config, axes: &[(String, Vec<String>)]) -> Result<Vec<SweepPointConfig>> {
    let mut points = vec![(Vec::new(), base.clone())];
    for (k, values) in axes {
        let mut next = Vec::new();
        for (labels, cfg) in &points {
            for v in values {
                let mut c: Config = cfg.clone();
                apply_sweep(&mut c, k, v)?;
                let mut l: Vec<(String, String)> = labels.clone();
                l.push((k.clone(), v.clone()));
                next.push((l, c));
            }
        }
        points = next;
    }
    for (_, c) in &points {
        crate::tune::check_gain_dim(&c.pso)?;
        c.pso.validate(c.pso.dim())?;
        c.ensemble()?;
    }
    Ok(points)
}
