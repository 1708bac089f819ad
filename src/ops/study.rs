//! `study`: many independent PSOs, their swarms evaluated in one batch; resumable (a lock,
//! a fingerprint of the settings, the runs already in the folder skipped), shardable, and over
//! a grid of settings with a sweep.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use super::options::{check_runs, BackendOptions, PsoOptions, ScenarioOptions};
use super::setup::{Setup, Which};
use super::{progress, Backends};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::eval::Evaluator;
use crate::files::{prepare_dir, write_atomic};
use crate::pso;
use crate::report::study::StudyRecord;
use crate::report::{self, json_line, to_json};
use crate::study::{
    append_run, drop_unfinished_line, fingerprint, read_runs, run_waves, summarize, DirLock,
    RunResult, Shard, StudyHead, Summary, Waves, STUDY_FILE,
};

/// What `study` takes.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// What is simulated.
    pub scenario: ScenarioOptions,
    /// Which backend evaluates.
    pub backend: BackendOptions,
    /// The PSO's overrides and the first seed S.
    pub pso: PsoOptions,
    /// Independent runs; run i uses seed S + i.
    pub runs: usize,
    /// Swarms evaluated together in one batch per iteration.
    pub runs_per_batch: usize,
    /// The study's folder: runs.jsonl, summary.json (a shard's under shards/I-of-N/).
    pub out: Option<PathBuf>,
    /// Continue the study in `out`, skipping the runs already there.
    pub resume: bool,
    /// Only the runs with index = I (mod N), as "I/N"; None: the Slurm array task's, or all.
    pub shard: Option<String>,
    /// Grid axes, "KEY=V1,V2,…".
    pub sweep: Vec<String>,
}

/// What `study` computed: one summary, or one per grid point with `--sweep`.
pub enum Studied {
    /// The study's summary.
    One(Box<Summary>),
    /// Each point's (key, value) pairs and summary, in grid order.
    Sweep(Vec<(Vec<(String, String)>, Summary)>),
}

/// Runs `study` on `setup` (what `a.scenario` describes, or a setup from elsewhere) with the
/// rest of `a`. `stop(kept)` is asked before every iteration (see [`Waves::stop`]); `kept`
/// says what an interruption there keeps (the CLI's signal check puts it in its message).
/// Progress bars unless `quiet`.
pub fn run(
    a: &StudyOptions,
    mut setup: Setup,
    stop: &dyn Fn(&str) -> Result<()>,
    quiet: bool,
) -> Result<Studied> {
    setup.apply_pso(&a.pso)?;
    let axes = parse_sweeps(&a.sweep)?;
    let points = sweep_points(&setup, &axes)?;
    let shard = check_study(a)?;
    if let Some(w) = setup.stiffness_warning() {
        a.backend.notify.warn(&w);
    }
    let backends = Backends::new(&a.backend);
    let ctx = Ctx {
        a,
        backends: &backends,
        shard,
        stop,
        quiet,
    };
    if axes.is_empty() {
        let s = study_point(&ctx, &setup, a.out.as_deref())?;
        return Ok(Studied::One(Box::new(s)));
    }
    let mut summaries = Vec::new();
    for (labels, point) in points {
        let dir = a
            .out
            .as_ref()
            .map(|d| d.join(report::study::point_dir_name(&labels)));
        let s = study_point(&ctx, &point, dir.as_deref())?;
        summaries.push((labels, s));
    }
    // The whole sweep (not a shard of it): each point's best tuning, tracking against
    // chattering.
    if let Some(dir) = a.out.as_deref().filter(|_| shard == Shard::ALL) {
        // The gains' names (the paper arm's RISE: its three gains, as they always were;
        // alpha1, when tuned, is not a column).
        let mut names = setup.gain_names(setup.config().pso.dim());
        if !setup.per_joint() {
            names.truncate(3);
        }
        report::study::write_tradeoff(dir, &names, &Studied::points(&summaries))?;
    }
    Ok(Studied::Sweep(summaries))
}

/// A grid point: its (key, value) pairs and its setup.
type SweepPoint = (Vec<(String, String)>, Setup);

/// Every point of the grid, all validated: each key swept in the sections every robot reads
/// alike ([`apply_sweep`]), then taken into the robot's closed loop ([`Setup::with_config`]).
fn sweep_points(setup: &Setup, axes: &[(String, Vec<String>)]) -> Result<Vec<SweepPoint>> {
    let mut points = vec![(Vec::new(), setup.config().clone())];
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
    points
        .into_iter()
        .map(|(labels, c)| {
            // A swept torque limit is taken into the chain; errors name the last key swept.
            let (k, v) = labels.last().cloned().unwrap_or_default();
            let key = match labels.iter().any(|(k, _)| k == "torque_limit") {
                true => "torque_limit",
                false => &k,
            };
            let point = setup.with_config(c, key, &v)?;
            Ok((labels, point))
        })
        .collect()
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

/// What every grid point of one `study` shares.
struct Ctx<'a> {
    a: &'a StudyOptions,
    backends: &'a Backends<'a>,
    shard: Shard,
    stop: &'a dyn Fn(&str) -> Result<()>,
    quiet: bool,
}

/// One study: the runs of the shard not yet in its folder under `out`, then the summary of
/// all runs there.
fn study_point(ctx: &Ctx, setup: &Setup, out: Option<&Path>) -> Result<Summary> {
    let (a, shard) = (ctx.a, ctx.shard);
    let cfg = setup.config();
    if a.runs_per_batch.saturating_mul(cfg.pso.particles) > pso::MAX_PARTICLES {
        return Err(Error::config(format!(
            "--runs-per-batch x particles must be at most {}",
            pso::MAX_PARTICLES
        )));
    }
    // Every input refused before the folder is touched.
    let plants = setup.plants(Which::Fitness)?;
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
    let mut ev = ctx.backends.make(plants.as_ref())?;
    let fp = study_fingerprint(a, setup, ev.as_ref())?;
    let gain_names = setup.per_joint_names(cfg.pso.dim());
    let mut done = Vec::new();
    if let Some(dir) = &out {
        done = read_runs(dir)?;
        check_folder(dir, &done, &fp, a.resume)?;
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
            settings: setup.settings()?,
            robot: &setup.robot(),
            gain_names: gain_names.as_deref(),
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
        let (pso, note) = setup.pso_for(ev.as_ref());
        if let Some(w) = &note {
            a.backend.notify.warn(w);
        }
        run_waves(&pso, &todo, &waves, ev.as_mut(), |r| {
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
    summary.gain_names = gain_names;
    if let Some(dir) = &out {
        report::study::write_outputs(dir, &summary)?;
    }
    Ok(summary)
}

/// Every setting that shapes a run's result, the backend and precision included; for a robot
/// read from a file also its closed loop as read ([`Setup::fingerprint_extra`]).
fn study_fingerprint(a: &StudyOptions, setup: &Setup, ev: &dyn Evaluator) -> Result<String> {
    let cfg = setup.config();
    let head = (cfg, a.runs, a.pso.seed, ev.backend(), ev.precision());
    Ok(match setup.fingerprint_extra() {
        None => fingerprint(&to_json(&head)?),
        Some(read) => fingerprint(&to_json(&(head.0, head.1, head.2, head.3, head.4, read))?),
    })
}

/// Refuses a folder that holds runs without `resume`, or runs or a head of other settings
/// than `fp`'s.
fn check_folder(dir: &Path, done: &[RunResult], fp: &str, resume: bool) -> Result<()> {
    if !done.is_empty() && !resume {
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
    Ok(())
}

/// The run count, batch size and shard of `a` checked; the shard this process runs.
fn check_study(a: &StudyOptions) -> Result<Shard> {
    check_runs(a.runs, a.pso.seed)?;
    if a.runs_per_batch == 0 {
        return Err(Error::config("--runs-per-batch must be at least 1"));
    }
    shard_from(a.shard.as_deref())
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
