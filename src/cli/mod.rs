//! The command line: parse (clap), build the validated setup, call the library, hand the
//! result to [`crate::report`]. The flag groups the commands share are in [`args`].

use std::cell::RefCell;
use std::collections::HashSet;
use std::path::PathBuf;
use std::sync::Arc;

use clap::{Args, Parser, Subcommand};

use self::args::{check_runs, Format, PsoArgs, ScenarioArgs};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::eval::cpu::CpuEvaluator;
use crate::eval::gpu::{list_adapters, GpuContext, GpuEvaluator, GpuOptions, Precision};
use crate::eval::{Ensemble, Evaluator};
use crate::files::{prepare_dir, write_atomic};
use crate::model::rise::Gains;
use crate::model::uncertainty::Uncertainty;
use crate::pso;
use crate::report::robust::RobustReport;
use crate::report::study::StudyRecord;
use crate::report::{self, json_line, print_stdout, to_json};
use crate::study::{append_run, fingerprint, read_runs, run_waves, summarize, Shard, Summary};

pub mod args;
pub mod bench;
pub mod config;
pub mod devices;
pub mod evaluate;
pub mod paper;
pub mod simulate;
pub mod tune;

pub use args::{Backend, BackendArgs};

#[derive(Parser, Debug)]
#[command(
    name = "rise-pso",
    version,
    about = "Tune a RISE controller for a 3-DOF planar arm by particle swarm optimization"
)]
pub struct Cli {
    /// No progress bars on stderr (they are also hidden when stderr is not a terminal).
    #[arg(long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

/// A progress bar on stderr, or a hidden one with --quiet or when stderr is not a terminal.
fn progress(quiet: bool, len: u64, what: &str) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if quiet || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{msg} [{bar:40}] {pos}/{len} {elapsed_precise} (eta {eta})",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print the MRSE (eq. 10) of gain sets as CSV: ks,beta1,alpha2,mrse.
    Evaluate(evaluate::EvaluateArgs),
    /// Simulate one gain set and write its trajectory as CSV.
    Simulate(simulate::SimulateArgs),
    /// Run one PSO and print the best gains, cost and history.
    Tune(tune::TuneArgs),
    /// Regenerate the paper's Tables 2 and 3 for both initial states.
    Paper(paper::PaperArgs),
    /// Print the default configuration (the paper's settings) as TOML.
    Config(config::ConfigArgs),
    /// List the GPU adapters wgpu finds, best first.
    Devices(devices::DevicesArgs),
    /// Measure a backend's throughput in particle-steps per second.
    Bench(bench::BenchArgs),
    /// Run many independent PSOs (seeds S, S+1, ...), their swarms evaluated in one batch.
    Study(StudyArgs),
    /// Combine the runs.jsonl of study shards into one summary.
    Merge(MergeArgs),
    /// Tune on the nominal arm and on an uncertainty set (--uncertainty) with the same seeds,
    /// then evaluate both, plant by plant, on held-out plants (--test).
    Robust(RobustArgs),
}

/// Runs the command line; returns the process exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    2
                } else {
                    0
                };
            }
            // One line: clap's first line names the flag and the problem.
            let text = e.render().to_string();
            let line = text
                .lines()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("error: bad arguments");
            eprintln!("rise-pso: {}", line.trim_start_matches("error: "));
            return 2;
        }
    };
    match run(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("rise-pso: {e}");
            1
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let q = cli.quiet;
    match cli.command {
        Command::Evaluate(a) => evaluate::exec(a),
        Command::Simulate(a) => simulate::exec(a),
        Command::Tune(a) => tune::exec(a, q),
        Command::Paper(a) => paper::exec(a, q),
        Command::Config(a) => config::exec(a),
        Command::Devices(a) => devices::exec(a),
        Command::Bench(a) => bench::exec(a),
        Command::Study(a) => study_cmd(a, q),
        Command::Merge(a) => merge(a),
        Command::Robust(a) => robust_cmd(a, q),
    }
}

/// One evaluator of the backend `b` asks for (see [`Backends::make`]).
pub fn make_evaluator(b: &BackendArgs, cl: Ensemble) -> Result<Box<dyn Evaluator>> {
    Backends::new(b).make(cl)
}

/// The evaluators of one command (paper's two rows, robust's three plant sets, a sweep's
/// points): on the GPU all on one context, so the device is opened and the shader compiled
/// once; `--backend auto` decides once and says so once.
pub struct Backends<'a> {
    args: &'a BackendArgs,
    gpu: RefCell<Option<Arc<GpuContext>>>,
    /// What `auto` chose, after the first evaluator.
    chosen: RefCell<Option<Backend>>,
}

impl<'a> Backends<'a> {
    pub fn new(args: &'a BackendArgs) -> Backends<'a> {
        Backends {
            args,
            gpu: RefCell::new(None),
            chosen: RefCell::new(None),
        }
    }

    fn gpu(&self, cl: Ensemble) -> Result<GpuEvaluator> {
        let b = self.args;
        let shared = self.gpu.borrow().clone();
        let ctx = match shared {
            Some(ctx) => ctx,
            None => {
                let ctx = Arc::new(GpuContext::new(
                    b.adapter.as_deref(),
                    b.precision == Precision::F64,
                )?);
                *self.gpu.borrow_mut() = Some(ctx.clone());
                ctx
            }
        };
        GpuEvaluator::on(
            ctx,
            cl,
            GpuOptions {
                precision: b.precision,
                adapter: b.adapter.clone(),
                workgroup_size: b.workgroup_size,
                loops_per_invocation: b.loops_per_invocation,
                ..GpuOptions::default()
            },
        )
    }

    /// Builds the evaluator the `--backend` asks for, saying on stderr which one `auto` chose.
    ///
    /// `auto` takes a real GPU (discrete, integrated or virtual) when one is found; a software
    /// adapter (lavapipe, llvmpipe) is no faster than the CPU backend, so `auto` then uses
    /// `cpu`.
    pub fn make(&self, cl: Ensemble) -> Result<Box<dyn Evaluator>> {
        let b = self.args;
        let chosen = *self.chosen.borrow();
        match chosen.unwrap_or(b.backend) {
            Backend::Cpu => Ok(Box::new(CpuEvaluator::with_ensemble(cl, b.threads)?)),
            Backend::Gpu => Ok(Box::new(self.gpu(cl)?)),
            Backend::Auto => {
                let found = list_adapters();
                let real = found.iter().any(|a| a.device_type != "Cpu")
                    && (b.precision == Precision::F32
                        || found.iter().any(|a| a.f64 && a.device_type != "Cpu"));
                if real || b.adapter.is_some() {
                    match self.gpu(cl.clone()) {
                        Ok(e) => {
                            eprintln!("rise-pso: backend auto -> {}", e.describe());
                            *self.chosen.borrow_mut() = Some(Backend::Gpu);
                            return Ok(Box::new(e));
                        }
                        Err(err) => eprintln!("rise-pso: backend auto: {err}; using cpu"),
                    }
                }
                let e = CpuEvaluator::with_ensemble(cl, b.threads)?;
                let why = if found.is_empty() {
                    "no GPU adapter found".to_string()
                } else if real {
                    "the GPU failed".to_string()
                } else {
                    format!(
                        "only software adapters found ({}); --backend gpu uses them",
                        found[0].name
                    )
                };
                eprintln!("rise-pso: backend auto -> {} ({why})", e.describe());
                *self.chosen.borrow_mut() = Some(Backend::Cpu);
                Ok(Box::new(e))
            }
        }
    }
}

#[derive(Args, Debug)]
pub struct StudyArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    backend: BackendArgs,
    #[command(flatten)]
    pso: PsoArgs,
    /// Independent runs; run i uses seed S + i.
    #[arg(long, allow_negative_numbers = true)]
    runs: usize,
    /// Swarms evaluated together in one batch per iteration.
    #[arg(long, default_value_t = 64, allow_negative_numbers = true)]
    runs_per_batch: usize,
    /// Append each finished run to DIR/runs.jsonl and write DIR/summary.json.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Continue the study in --out DIR, skipping the runs already there.
    #[arg(long, requires = "out")]
    resume: bool,
    /// Only the runs with index = I (mod N); default from SLURM_ARRAY_TASK_ID/COUNT.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// A grid axis, KEY=V1,V2,… (repeatable; keys: alpha1, start, horizon, dt, particles,
    /// iterations, vmax): one study per grid point, in DIR/KEY=V_… with --out.
    #[arg(long, value_name = "KEY=V1,V2")]
    sweep: Vec<String>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

fn study_cmd(a: StudyArgs, quiet: bool) -> Result<()> {
    let mut base = a.scenario.load_config()?;
    a.pso.apply(&mut base.pso)?;
    let axes = parse_sweeps(&a.sweep)?;
    let points = sweep_points(&base, &axes)?;
    check_runs(a.runs, a.pso.seed)?;
    if a.runs_per_batch == 0 {
        return Err(Error::config("--runs-per-batch must be at least 1"));
    }
    let shard = shard_from(a.shard.as_deref())?;
    let backends = Backends::new(&a.backend);
    if axes.is_empty() {
        let s = study_point(&a, &backends, &base, a.out.clone(), shard, quiet)?;
        return print_summary(&s, a.format);
    }
    let mut summaries = Vec::new();
    for (labels, cfg) in &points {
        let dir = a
            .out
            .as_ref()
            .map(|d| d.join(report::study::point_dir_name(labels)));
        summaries.push((
            labels.as_slice(),
            study_point(&a, &backends, cfg, dir, shard, quiet)?,
        ));
    }
    match a.format {
        Format::Json => print_stdout(&report::study::sweep_json(&summaries)?),
        Format::Text => print_stdout(&report::study::sweep_text(&summaries)),
    }
}

/// A study's summary on stdout, as text or JSON (`study` and `merge`).
fn print_summary(s: &Summary, format: Format) -> Result<()> {
    match format {
        Format::Json => print_stdout(&json_line(s)?),
        Format::Text => print_stdout(&report::study::summary_text(s)),
    }
}

/// One study: the runs of `shard` not yet in `out`, then the summary of all runs there.
fn study_point(
    a: &StudyArgs,
    backends: &Backends,
    cfg: &Config,
    out: Option<PathBuf>,
    shard: Shard,
    quiet: bool,
) -> Result<Summary> {
    let cfg = cfg.clone();
    if a.runs_per_batch.saturating_mul(cfg.pso.particles) > pso::MAX_PARTICLES {
        return Err(Error::config(format!(
            "--runs-per-batch x particles must be at most {}",
            pso::MAX_PARTICLES
        )));
    }

    let ensemble = cfg.ensemble()?;
    if let Some(dir) = &out {
        prepare_dir(dir)?;
    }
    let mut ev = backends.make(ensemble)?;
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
            settings: &cfg,
        };
        let path = dir.join("study.json");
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
        let bar = progress(quiet, todo.len() as u64, "study runs");
        run_waves(
            &cfg.pso,
            &todo,
            a.runs_per_batch,
            &fp,
            ev.as_mut(),
            a.backend.threads,
            |r| {
                if let Some(dir) = &out {
                    append_run(dir, r)?;
                }
                results.push(r.clone());
                bar.inc(1);
                Ok(())
            },
        )?;
        bar.finish_and_clear();
    }
    let summary = summarize(results)?;
    if let Some(dir) = &out {
        report::study::write_outputs(dir, &summary)?;
    }
    Ok(summary)
}

/// `--shard I/N`, else the SLURM array's task, else every run.
fn shard_from(arg: Option<&str>) -> Result<Shard> {
    if let Some(s) = arg {
        return Shard::parse(s).map_err(Error::config);
    }
    match (
        std::env::var("SLURM_ARRAY_TASK_ID"),
        std::env::var("SLURM_ARRAY_TASK_COUNT"),
    ) {
        (Ok(i), Ok(n)) => Shard::parse(&format!("{i}/{n}"))
            .map_err(|m| Error::config(format!("from SLURM_ARRAY_TASK_ID/COUNT: {m}"))),
        _ => Ok(Shard::ALL),
    }
}

/// Parses `--sweep KEY=V1,V2,…` axes.
fn parse_sweeps(specs: &[String]) -> Result<Vec<(String, Vec<String>)>> {
    const KEYS: [&str; 7] = [
        "alpha1",
        "start",
        "horizon",
        "dt",
        "particles",
        "iterations",
        "vmax",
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
        pso::check_gain_dim(&c.pso)?;
        c.pso.validate(c.pso.dim())?;
        c.ensemble()?;
    }
    Ok(points)
}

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

fn merge(a: MergeArgs) -> Result<()> {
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

#[derive(Args, Debug)]
pub struct RobustArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    #[command(flatten)]
    backend: BackendArgs,
    #[command(flatten)]
    pso: PsoArgs,
    /// Held-out plants (an uncertainty file) on which every result is evaluated.
    #[arg(long, value_name = "FILE")]
    test: PathBuf,
    /// Seeds S..S+R-1 (S = --seed), each tuned both ways.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true)]
    runs: usize,
    /// Write robust.json, heldout.csv and the figure heldout-cdf.{svg,png} into DIR.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

fn robust_cmd(a: RobustArgs, quiet: bool) -> Result<()> {
    let mut cfg = a.scenario.load_config()?;
    if cfg.uncertainty.is_none() {
        return Err(Error::config(
            "robust needs a training set: --uncertainty FILE or [uncertainty] in the config",
        ));
    }
    a.pso.apply(&mut cfg.pso)?;
    cfg.pso.validate(a.pso.dim())?;
    check_runs(a.runs, a.pso.seed)?;
    let test_set = Uncertainty::load(&a.test)?;
    let train = cfg.ensemble()?;
    let test = Config {
        uncertainty: Some(test_set.clone()),
        ..cfg.clone()
    }
    .ensemble()?;
    let nominal = Ensemble::nominal(cfg.closed_loop()?);
    let out_dir = a.out.as_deref().map(prepare_dir).transpose()?;
    let (train_plants, test_plants) = (train.plants(), test.plants());
    let aggregate = train.aggregate.to_string();
    let backends = Backends::new(&a.backend);
    let mut ev_nominal = backends.make(nominal)?;
    let mut ev_train = backends.make(train)?;
    let mut ev_test = backends.make(test)?;
    let seeds: Vec<u64> = (0..a.runs as u64).map(|i| a.pso.seed + i).collect();
    let train_name = format!("robust-tuned ({aggregate} of {train_plants})");
    let bar = progress(quiet, 1, "robust comparison");
    let methods = crate::robust::compare(
        &cfg.pso,
        &seeds,
        Some((
            "paper's gains",
            Gains {
                alpha1: Some(cfg.controller.alpha1),
                ..Gains::PAPER
            },
        )),
        crate::robust::Evaluators {
            nominal: ev_nominal.as_mut(),
            train: ev_train.as_mut(),
            test: ev_test.as_mut(),
        },
        &train_name,
    )?;
    bar.finish_and_clear();
    let rep = RobustReport {
        version: env!("CARGO_PKG_VERSION"),
        backend: ev_test.backend(),
        precision: ev_test.precision(),
        adapter: ev_test.device(),
        seeds,
        train_plants,
        test_plants,
        aggregate,
        settings: &cfg,
        test_set: &test_set,
        methods: &methods,
    };
    let text = report::robust::text(&rep);
    if let Some(dir) = &out_dir {
        report::robust::write_outputs(dir, &rep, &text)?;
    }
    match a.format {
        Format::Json => print_stdout(&json_line(&rep)?),
        Format::Text => print_stdout(&text),
    }
}
