//! Many independent PSO runs, their swarms evaluated together: one batch per iteration holds
//! every swarm of a wave (R × P gain sets), which is what fills a GPU.
//!
//! Each run is the same as a lone `tune` with its seed: the swarms never share anything but
//! the batch. Finished runs are appended to `runs.jsonl` one line each, so a killed study
//! resumes from the runs it finished.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::eval::{f64_reference, Evaluator};
use crate::pso::{check_gain_dim, positions_to_gains, PsoSettings, Swarm};

/// One finished run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// Index of the run in the study, 0..runs.
    pub run: usize,
    /// The PSO's seed: the study's seed + `run`.
    pub seed: u64,
    /// A fingerprint of every setting that shapes the result; a resume checks it.
    pub fingerprint: String,
    /// The best gains (ks, β1, α2 and, when tuned, α1).
    pub best: Vec<f64>,
    /// Best cost; `None` in JSON when it is +∞ (every evaluation diverged).
    #[serde(with = "inf_as_null")]
    pub best_cost: f64,
    /// The best cost after each iteration (`null` in JSON for +∞).
    #[serde(with = "inf_as_null_vec")]
    pub history: Vec<f64>,
    /// With an f32 backend: the best gains' cost on the f64 CPU reference (null when +∞;
    /// absent with an f64 backend, and in runs written before it existed).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        with = "opt_inf_as_null"
    )]
    pub best_cost_f64: Option<f64>,
}

/// serde for an `f64` that may be +∞: `null` in JSON.
pub mod inf_as_null {
    use serde::{Deserialize, Deserializer, Serializer};
    /// A finite number as itself, +∞ as `null`.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }
    /// `null` back to +∞.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
    }
}

/// For an optional field: absent = None (with `default`), null = Some(+∞).
pub mod opt_inf_as_null {
    use serde::{Deserializer, Serializer};
    /// `Some(x)` as [`inf_as_null`](super::inf_as_null) writes `x`.
    pub fn serialize<S: Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(x) => super::inf_as_null::serialize(x, s),
            None => s.serialize_none(),
        }
    }
    /// A present value (`null` = +∞) as `Some`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        super::inf_as_null::deserialize(d).map(Some)
    }
}

/// serde for a `Vec<f64>` whose entries may be +∞: `null` in JSON.
pub mod inf_as_null_vec {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    /// Each entry as [`inf_as_null`](super::inf_as_null) writes it.
    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        let o: Vec<Option<f64>> = v.iter().map(|x| x.is_finite().then_some(*x)).collect();
        o.serialize(s)
    }
    /// Each `null` back to +∞.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let o = Vec::<Option<f64>>::deserialize(d)?;
        Ok(o.into_iter().map(|x| x.unwrap_or(f64::INFINITY)).collect())
    }
}

/// Which runs this process does: index ≡ shard (mod of).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// I: this shard takes the runs whose index is I mod N.
    pub index: usize,
    /// N: the number of shards.
    pub of: usize,
}

impl Shard {
    /// The whole study: shard 0 of 1.
    pub const ALL: Shard = Shard { index: 0, of: 1 };

    /// Parses `I/N`.
    pub fn parse(s: &str) -> std::result::Result<Shard, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("shard '{s}' is not I/N"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("shard index '{i}' is not a number"))?;
        let of: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("shard count '{n}' is not a number"))?;
        Shard::new(index, of)
    }

    /// Shard I of N; refused unless 0 ≤ I < N.
    pub fn new(index: usize, of: usize) -> std::result::Result<Shard, String> {
        if of == 0 || index >= of {
            return Err(format!("shard {index}/{of}: need 0 <= I < N"));
        }
        Ok(Shard { index, of })
    }

    /// Whether run `run` is this shard's.
    pub fn contains(&self, run: usize) -> bool {
        run % self.of == self.index
    }

    /// The shard of a Slurm array task: its position in the array,
    /// `(SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN) / SLURM_ARRAY_TASK_STEP` (step 1 when unset),
    /// of `SLURM_ARRAY_TASK_COUNT`. So `--array=0-7`, `1-8` and `10-24:2` all give shards
    /// 0..N; a `%` throttle changes none of the variables. `Ok(None)` outside an array (no
    /// `SLURM_ARRAY_TASK_ID`); a variable that is set but malformed, an ID outside MIN..=MAX
    /// or off the step, or an array that is not one evenly stepped range is an error.
    pub fn from_slurm(
        var: impl Fn(&str) -> Option<String>,
    ) -> std::result::Result<Option<Shard>, String> {
        let Some(id) = var("SLURM_ARRAY_TASK_ID") else {
            return Ok(None);
        };
        let get = |name: &str, value: Option<String>| -> std::result::Result<usize, String> {
            let v = value.ok_or_else(|| {
                format!("SLURM_ARRAY_TASK_ID is set but {name} is not (pass --shard I/N)")
            })?;
            v.trim()
                .parse::<usize>()
                .map_err(|_| format!("{name}='{v}' is not a whole number"))
        };
        let id = get("SLURM_ARRAY_TASK_ID", Some(id))?;
        let min = get("SLURM_ARRAY_TASK_MIN", var("SLURM_ARRAY_TASK_MIN"))?;
        let max = get("SLURM_ARRAY_TASK_MAX", var("SLURM_ARRAY_TASK_MAX"))?;
        let count = get("SLURM_ARRAY_TASK_COUNT", var("SLURM_ARRAY_TASK_COUNT"))?;
        let step = match var("SLURM_ARRAY_TASK_STEP") {
            Some(v) => get("SLURM_ARRAY_TASK_STEP", Some(v))?,
            None => 1,
        };
        if step == 0 {
            return Err("SLURM_ARRAY_TASK_STEP=0: the step must be at least 1".into());
        }
        if min > max {
            return Err(format!(
                "SLURM_ARRAY_TASK_MIN={min} is above SLURM_ARRAY_TASK_MAX={max}"
            ));
        }
        if id < min || id > max {
            return Err(format!(
                "SLURM_ARRAY_TASK_ID={id} is outside the array's range {min}..={max}"
            ));
        }
        if (id - min) % step != 0 || (max - min) / step + 1 != count {
            return Err(format!(
                "the array ({min}-{max}:{step}, {count} tasks, this one {id}) is not one evenly \
                 stepped range: submit --array=A-B[:S] or pass --shard I/N"
            ));
        }
        Shard::new((id - min) / step, count).map(Some)
    }
}

/// How [`run_waves`] groups and labels its runs.
pub struct Waves<'a> {
    /// Swarms evaluated together in one batch per iteration.
    pub per_batch: usize,
    /// Recorded in every [`RunResult`].
    pub fingerprint: &'a str,
    /// CPU threads of the f64 reference (with an f32 evaluator).
    pub threads: Option<usize>,
    /// Asked before every iteration; an error stops the study there (a signal, a
    /// KeyboardInterrupt): the waves already done have been handed to `done`, the wave in
    /// flight is dropped.
    pub stop: &'a dyn Fn() -> Result<()>,
}

/// Never stops.
pub fn never() -> Result<()> {
    Ok(())
}

/// Runs `runs` (index, seed) PSOs, `waves.per_batch` swarms at a time sharing one evaluation
/// per iteration; `done(result)` is called as each wave finishes, in run order.
pub fn run_waves(
    settings: &PsoSettings,
    runs: &[(usize, u64)],
    waves: &Waves,
    evaluator: &mut dyn Evaluator,
    mut done: impl FnMut(&RunResult) -> Result<()>,
) -> Result<()> {
    let dim = check_gain_dim(settings)?;
    let fingerprint = waves.fingerprint;
    // With an f32 evaluator: the f64 reference, made once, which checks would-be bests
    // (`verify_best`) and gives each run's best its reference cost.
    let mut reference = f64_reference(evaluator, waves.threads)?;
    for wave in runs.chunks(waves.per_batch.max(1)) {
        let mut swarms = wave
            .iter()
            .map(|&(_, seed)| Swarm::new(settings, seed))
            .collect::<Result<Vec<_>>>()?;
        // Swarms that stall stop early; the others go on sharing the batch.
        while swarms.iter().any(|s| !s.is_done()) {
            (waves.stop)()?;
            let active: Vec<usize> = (0..swarms.len())
                .filter(|&i| !swarms[i].is_done())
                .collect();
            let positions: Vec<f64> = active
                .iter()
                .flat_map(|&i| swarms[i].positions().iter().copied())
                .collect();
            let mut costs = evaluator.evaluate(&positions_to_gains(&positions, dim))?;
            if let Some(r) = reference.as_mut().filter(|_| settings.verify_best) {
                verify_candidates(&swarms, &active, &mut costs, dim, r)?;
            }
            for (&i, c) in active.iter().zip(costs.chunks_exact(settings.particles)) {
                swarms[i].tell(c);
            }
        }
        let results: Vec<_> = swarms.into_iter().map(|s| s.into_result()).collect();
        let bests: Vec<f64> = results.iter().flat_map(|r| r.best.clone()).collect();
        let f64_costs = reference
            .as_mut()
            .map(|r| r.evaluate(&positions_to_gains(&bests, dim)))
            .transpose()?;
        for (k, (&(run, seed), r)) in wave.iter().zip(results).enumerate() {
            done(&RunResult {
                run,
                seed,
                fingerprint: fingerprint.to_string(),
                best: r.best,
                best_cost: r.best_cost,
                history: r.history,
                best_cost_f64: f64_costs.as_ref().map(|c| c[k]),
            })?;
        }
    }
    Ok(())
}

/// Replaces the costs of every swarm's [`Swarm::candidates`] by the verifier's, in one batch
/// over the swarms: as [`crate::pso::minimize_verified`] does for one swarm.
fn verify_candidates(
    swarms: &[Swarm],
    active: &[usize],
    costs: &mut [f64],
    dim: usize,
    verifier: &mut dyn Evaluator,
) -> Result<()> {
    let n = costs.len() / active.len().max(1);
    let (mut at, mut x) = (Vec::new(), Vec::new());
    for (k, &i) in active.iter().enumerate() {
        let (idx, xi) = swarms[i].candidates(&costs[k * n..(k + 1) * n]);
        at.extend(idx.iter().map(|j| k * n + j));
        x.extend(xi);
    }
    if !at.is_empty() {
        for (&k, c) in at
            .iter()
            .zip(verifier.evaluate(&positions_to_gains(&x, dim))?)
        {
            costs[k] = c;
        }
    }
    Ok(())
}

/// What a study reports over its runs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// The runs summarized.
    pub runs: usize,
    /// A partial merge (`merge --allow-partial`): the study's run count R, of which `runs` are here.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub of: Option<usize>,
    /// A partial merge: the indices of the runs that are not here.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub missing: Option<Vec<usize>>,
    /// The study's settings fingerprint, the same for every run.
    pub fingerprint: String,
    /// The lowest final cost over the runs (`None`: every run diverged).
    pub best: Option<f64>,
    /// The median final cost (`None` when it touches a diverged run).
    pub median: Option<f64>,
    /// The mean final cost of the runs that did not diverge.
    pub mean: Option<f64>,
    /// The highest final cost (`None` when a run diverged).
    pub worst: Option<f64>,
    /// The standard deviation of the final costs that did not diverge.
    pub std: Option<f64>,
    /// Runs whose every evaluation diverged (final cost +∞).
    pub diverged: usize,
    /// Per run: the first iteration (1-based) whose best cost is within 1 % of the run's final.
    pub iterations_to_1pct: Vec<usize>,
    /// Per iteration over the runs: the median and the 10 % / 90 % quantiles of the best cost.
    pub median_history: Vec<Option<f64>>,
    /// The 10 % quantile of the best cost per iteration.
    pub q10_history: Vec<Option<f64>>,
    /// The 90 % quantile of the best cost per iteration.
    pub q90_history: Vec<Option<f64>>,
    /// Every run, by index.
    pub results: Vec<RunResult>,
}

/// The q-quantile (linear interpolation) of ascending values; +∞ where it touches a +∞.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let w = pos - lo as f64;
    if w == 0.0 {
        return sorted[lo];
    }
    let hi = lo + 1;
    if sorted[hi].is_infinite() {
        return f64::INFINITY;
    }
    sorted[lo] + w * (sorted[hi] - sorted[lo])
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The summary of finished runs (sorted by index; a repeated index counts once); refused
/// when there is none or when they come from different settings.
pub fn summarize(mut results: Vec<RunResult>) -> Result<Summary> {
    results.sort_by_key(|r| r.run);
    results.dedup_by_key(|r| r.run);
    let Some(first) = results.first() else {
        return Err(Error::input("no finished runs to summarize"));
    };
    let fingerprint = first.fingerprint.clone();
    if let Some(r) = results.iter().find(|r| r.fingerprint != fingerprint) {
        return Err(Error::input(format!(
            "run {} comes from a different configuration (fingerprint {} vs {fingerprint})",
            r.run, r.fingerprint
        )));
    }
    let mut finals: Vec<f64> = results.iter().map(|r| r.best_cost).collect();
    finals.sort_by(f64::total_cmp);
    let ok: Vec<f64> = finals.iter().copied().filter(|x| x.is_finite()).collect();
    let mean = (!ok.is_empty()).then(|| ok.iter().sum::<f64>() / ok.len() as f64);
    let std =
        mean.map(|m| (ok.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / ok.len() as f64).sqrt());
    let iterations_to_1pct = results
        .iter()
        .map(|r| {
            let target = r.best_cost * 1.01;
            r.history
                .iter()
                .position(|h| *h <= target)
                .map_or(r.history.len(), |k| k + 1)
        })
        .collect();
    let iters = results.iter().map(|r| r.history.len()).max().unwrap_or(0);
    let mut median_history = Vec::with_capacity(iters);
    let mut q10_history = Vec::with_capacity(iters);
    let mut q90_history = Vec::with_capacity(iters);
    for k in 0..iters {
        let mut col: Vec<f64> = results
            .iter()
            .filter_map(|r| r.history.get(k).copied())
            .collect();
        col.sort_by(f64::total_cmp);
        median_history.push(finite(quantile(&col, 0.5)));
        q10_history.push(finite(quantile(&col, 0.1)));
        q90_history.push(finite(quantile(&col, 0.9)));
    }
    Ok(Summary {
        runs: results.len(),
        of: None,
        missing: None,
        fingerprint,
        best: finals.first().copied().and_then(finite),
        median: finite(quantile(&finals, 0.5)),
        mean,
        worst: finals.last().copied().and_then(finite),
        std,
        diverged: finals.len() - ok.len(),
        iterations_to_1pct,
        median_history,
        q10_history,
        q90_history,
        results,
    })
}

/// The runs already in `dir/runs.jsonl`. A last line cut short by a kill is ignored; any other
/// unreadable line is an error.
pub fn read_runs(dir: &Path) -> Result<Vec<RunResult>> {
    let path = dir.join(RUNS_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(Error::io("cannot read", &path, e)),
    };
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<RunResult>(line) {
            Ok(r) => out.push(r),
            Err(_) if i + 1 == lines.len() && !complete => {}
            Err(e) => {
                return Err(Error::input(format!(
                    "{} line {}: {e}",
                    path.display(),
                    i + 1
                )));
            }
        }
    }
    Ok(out)
}

/// The file of finished runs in a study folder, one JSON line each.
pub const RUNS_FILE: &str = "runs.jsonl";
/// The study's provenance (settings, seeds, backend), written once beside `runs.jsonl`.
pub const STUDY_FILE: &str = "study.json";
/// The folder under a study's `--out` that holds one folder per shard, `I-of-N`.
pub const SHARDS_DIR: &str = "shards";
/// The file whose lock marks a study folder as in use.
pub const LOCK_FILE: &str = "lock";

impl Shard {
    /// Where this shard keeps its files under a study's `--out DIR`: DIR itself for the whole
    /// study, `DIR/shards/I-of-N/` for a shard, so every task of an array can share one DIR.
    pub fn dir(&self, out: &Path) -> PathBuf {
        if *self == Shard::ALL {
            out.to_path_buf()
        } else {
            out.join(SHARDS_DIR)
                .join(format!("{}-of-{}", self.index, self.of))
        }
    }
}

/// An exclusive claim on a study folder while this process works in it: an advisory lock
/// (`flock`) on `DIR/lock`, which the kernel releases when the process ends, however it ends,
/// so a killed or requeued task never leaves a stale claim behind. The file names its holder.
#[derive(Debug)]
pub struct DirLock {
    _file: std::fs::File,
}

impl DirLock {
    /// Claims `dir` (which must exist), or says who holds it.
    pub fn acquire(dir: &Path) -> Result<DirLock> {
        let path = dir.join(LOCK_FILE);
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| Error::io("cannot open", &path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                let holder = holder.trim();
                return Err(Error::input(format!(
                    "{} is in use by another study process ({}); run each shard once at a time",
                    dir.display(),
                    if holder.is_empty() {
                        "holder unknown"
                    } else {
                        holder
                    }
                )));
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(Error::io("cannot lock", &path, e));
            }
        }
        let who = holder_description();
        file.set_len(0)
            .and_then(|_| file.write_all(who.as_bytes()))
            .and_then(|_| file.sync_data())
            .map_err(|e| Error::io("cannot write", &path, e))?;
        Ok(DirLock { _file: file })
    }
}

/// `pid 123 on host n1, Slurm job 45_2`: who holds a lock.
fn holder_description() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "unknown".into());
    let mut who = format!("pid {} on host {host}", std::process::id());
    if let Ok(job) = std::env::var("SLURM_JOB_ID") {
        who.push_str(&format!(", Slurm job {job}"));
        if let (Ok(a), Ok(t)) = (
            std::env::var("SLURM_ARRAY_JOB_ID"),
            std::env::var("SLURM_ARRAY_TASK_ID"),
        ) {
            who.push_str(&format!(" (array {a}_{t})"));
        }
    }
    who + "\n"
}

/// What `study.json` says that a merge needs: which study, how many runs.
#[derive(Clone, Debug, Deserialize)]
pub struct StudyHead {
    /// The study's settings fingerprint.
    pub fingerprint: String,
    /// R, the study's run count.
    pub runs: usize,
}

/// The runs of one study gathered from its folders (see [`collect`]).
#[derive(Clone, Debug)]
pub struct Collected {
    /// Every finished run found, by index.
    pub results: Vec<RunResult>,
    /// The study's run count R.
    pub of: usize,
    /// The indices in 0..R with no finished run.
    pub missing: Vec<usize>,
}

/// The study folders at and under `path`: `path` itself when it holds `study.json` or
/// `runs.jsonl`, and every `path/shards/*/` that does.
fn study_folders(path: &Path) -> Result<Vec<PathBuf>> {
    if !path.is_dir() {
        return Err(Error::input(format!(
            "{} is not a directory",
            path.display()
        )));
    }
    let is_study = |d: &Path| d.join(STUDY_FILE).is_file() || d.join(RUNS_FILE).is_file();
    let mut found = Vec::new();
    if is_study(path) {
        found.push(path.to_path_buf());
    }
    let shards = path.join(SHARDS_DIR);
    if shards.is_dir() {
        let mut sub: Vec<PathBuf> = std::fs::read_dir(&shards)
            .map_err(|e| Error::io("cannot read", &shards, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|d| d.is_dir() && is_study(d))
            .collect();
        sub.sort();
        found.extend(sub);
    }
    if found.is_empty() {
        return Err(Error::input(format!(
            "{} holds no study (no {STUDY_FILE} or {RUNS_FILE} in it or in {SHARDS_DIR}/*/)",
            path.display()
        )));
    }
    Ok(found)
}

/// `3, 5-7, 9`: run indices, ascending, with runs of consecutive ones as ranges.
pub fn index_list(v: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        parts.push(if j == i {
            v[i].to_string()
        } else {
            format!("{}-{}", v[i], v[j])
        });
        i = j + 1;
    }
    parts.join(", ")
}

/// Gathers one study's runs from study folders and folders of shards (`merge`'s input).
/// Refuses folders that hold no study, folders of different studies (other settings or run
/// counts: each is named), and a run found twice; reports which of the runs 0..R are missing.
pub fn collect(paths: &[PathBuf]) -> Result<Collected> {
    if paths.is_empty() {
        return Err(Error::input("nothing to merge: name a study folder"));
    }
    let mut folders = Vec::new();
    for p in paths {
        folders.extend(study_folders(p)?);
    }
    let mut head: Option<(PathBuf, StudyHead)> = None;
    let mut seen: std::collections::BTreeMap<usize, PathBuf> = Default::default();
    let mut results = Vec::new();
    for dir in &folders {
        let path = dir.join(STUDY_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            Error::io(
                "cannot read (a study folder has one; is this a study?)",
                &path,
                e,
            )
        })?;
        let h: StudyHead = serde_json::from_str(&text)
            .map_err(|e| Error::input(format!("{}: not a study record: {e}", path.display())))?;
        match &head {
            None => head = Some((dir.clone(), h.clone())),
            Some((d0, h0)) if h0.fingerprint != h.fingerprint || h0.runs != h.runs => {
                return Err(Error::input(format!(
                    "{} and {} hold different studies (fingerprint {}, {} runs against {}, {} runs); merge one study at a time",
                    d0.display(),
                    dir.display(),
                    h0.fingerprint,
                    h0.runs,
                    h.fingerprint,
                    h.runs
                )));
            }
            Some(_) => {}
        }
        for r in read_runs(dir)? {
            if r.fingerprint != h.fingerprint {
                return Err(Error::input(format!(
                    "{}: run {} has fingerprint {}, its study {}",
                    dir.display(),
                    r.run,
                    r.fingerprint,
                    h.fingerprint
                )));
            }
            if r.run >= h.runs {
                return Err(Error::input(format!(
                    "{}: run {} is beyond the study's {} runs",
                    dir.display(),
                    r.run,
                    h.runs
                )));
            }
            if let Some(other) = seen.insert(r.run, dir.clone()) {
                return Err(Error::input(format!(
                    "run {} is in {} and in {}: a run may be merged once",
                    r.run,
                    other.display(),
                    dir.display()
                )));
            }
            results.push(r);
        }
    }
    let of = head.map_or(0, |(_, h)| h.runs);
    let missing = (0..of).filter(|i| !seen.contains_key(i)).collect();
    results.sort_by_key(|r| r.run);
    Ok(Collected {
        results,
        of,
        missing,
    })
}

/// Cuts a last line that a kill left unfinished off `dir/runs.jsonl`, so the runs appended
/// by a resumed study start on a line of their own. Call it with the folder's [`DirLock`] held.
pub fn drop_unfinished_line(dir: &Path) -> Result<()> {
    let path = dir.join(RUNS_FILE);
    let text = match std::fs::read(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(Error::io("cannot read", &path, e)),
    };
    if text.is_empty() || text.ends_with(b"\n") {
        return Ok(());
    }
    let keep = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    std::fs::OpenOptions::new()
        .write(true)
        .open(&path)
        .and_then(|f| f.set_len(keep as u64).and_then(|_| f.sync_data()))
        .map_err(|e| Error::io("cannot truncate", &path, e))
}

/// Appends one finished run as one line, flushed to disk before the next run starts.
pub fn append_run(dir: &Path, r: &RunResult) -> Result<()> {
    let path = dir.join(RUNS_FILE);
    let line = serde_json::to_string(r)
        .map_err(|e| Error::input(format!("cannot serialize run: {e}")))?
        + "\n";
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .map_err(|e| Error::io("cannot open", &path, e))?;
    f.write_all(line.as_bytes())
        .and_then(|_| f.sync_data())
        .map_err(|e| Error::io("cannot append to", &path, e))
}

/// A stable fingerprint (FNV-1a, hex) of a settings text.
pub fn fingerprint(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_runs() {
        let shards: Vec<Shard> = (0..3).map(|i| Shard::new(i, 3).unwrap()).collect();
        for run in 0..20 {
            assert_eq!(shards.iter().filter(|s| s.contains(run)).count(), 1);
        }
        assert!(Shard::parse("3/3").is_err());
        assert!(Shard::parse("0/0").is_err());
        assert!(Shard::parse("1-3").is_err());
        assert_eq!(Shard::parse("2/5").unwrap(), Shard { index: 2, of: 5 });
    }

    #[test]
    fn shards_from_slurm_array_positions() {
        let env = |pairs: &[(&str, &str)]| {
            let m: std::collections::HashMap<String, String> = pairs
                .iter()
                .map(|(k, v)| (format!("SLURM_ARRAY_TASK_{k}"), v.to_string()))
                .collect();
            Shard::from_slurm(move |k| m.get(k).cloned())
        };
        let range = |id: &str, min: &str, max: &str, step: Option<&str>, count: &str| {
            let mut v = vec![("ID", id), ("MIN", min), ("MAX", max), ("COUNT", count)];
            if let Some(s) = step {
                v.push(("STEP", s));
            }
            env(&v)
        };
        assert_eq!(env(&[]), Ok(None));
        // --array=0-7: the ID is the position.
        for i in 0..8 {
            let s = range(&i.to_string(), "0", "7", Some("1"), "8").unwrap();
            assert_eq!(s, Some(Shard { index: i, of: 8 }));
        }
        // --array=1-8 (STEP unset counts as 1): task 1 is shard 0, task 8 shard 7.
        assert_eq!(
            range("1", "1", "8", None, "8"),
            Ok(Some(Shard { index: 0, of: 8 }))
        );
        assert_eq!(
            range("8", "1", "8", None, "8"),
            Ok(Some(Shard { index: 7, of: 8 }))
        );
        // --array=10-24:2 has 8 tasks, 10, 12, …, 24.
        let stepped: Vec<usize> = (10..=24)
            .step_by(2)
            .map(|id| {
                range(&id.to_string(), "10", "24", Some("2"), "8")
                    .unwrap()
                    .unwrap()
                    .index
            })
            .collect();
        assert_eq!(stepped, (0..8).collect::<Vec<_>>());
        // Malformed, out of range, off the step, not one range.
        for bad in [
            range("x", "0", "7", None, "8"),
            range("3", "0", "7", Some("-1"), "8"),
            range("3", "0", "7", Some("0"), "8"),
            range("3", "", "7", None, "8"),
            range("9", "0", "7", None, "8"),
            range("0", "1", "8", None, "8"),
            range("11", "10", "24", Some("2"), "8"),
            range("3", "1", "7", Some("1"), "3"),
            range("3", "5", "1", None, "3"),
            env(&[("ID", "1"), ("COUNT", "3")]),
        ] {
            let e = bad.unwrap_err();
            assert!(
                !e.contains('\n') && e.contains("SLURM") || e.contains("array"),
                "{e}"
            );
        }
    }

    #[test]
    fn a_locked_folder_is_refused_and_freed_on_drop() {
        let d = tempfile::tempdir().unwrap();
        let held = DirLock::acquire(d.path()).unwrap();
        let e = DirLock::acquire(d.path()).unwrap_err().to_string();
        assert!(
            e.contains("in use") && e.contains(&format!("pid {}", std::process::id())),
            "{e}"
        );
        drop(held);
        DirLock::acquire(d.path()).unwrap();
        assert!(DirLock::acquire(&d.path().join("no/such")).is_err());
    }

    fn fake_study(dir: &Path, fp: &str, runs: usize, have: &[usize]) {
        std::fs::create_dir_all(dir).unwrap();
        std::fs::write(
            dir.join(STUDY_FILE),
            format!(r#"{{"fingerprint":"{fp}","runs":{runs},"seed":1}}"#),
        )
        .unwrap();
        for &i in have {
            append_run(
                dir,
                &RunResult {
                    run: i,
                    seed: i as u64,
                    fingerprint: fp.into(),
                    best: vec![1.0, 2.0, 3.0],
                    best_cost: i as f64,
                    history: vec![i as f64],
                    best_cost_f64: None,
                },
            )
            .unwrap();
        }
    }

    #[test]
    fn collect_finds_shards_and_refuses_what_is_not_one_study() {
        let t = tempfile::tempdir().unwrap();
        let out = t.path().join("out");
        for (i, have) in [[0usize, 3], [1, 4], [2, 5]].iter().enumerate() {
            fake_study(&Shard::new(i, 3).unwrap().dir(&out), "f", 6, have);
        }
        let c = collect(std::slice::from_ref(&out)).unwrap();
        assert_eq!(
            c.results.iter().map(|r| r.run).collect::<Vec<_>>(),
            (0..6).collect::<Vec<_>>()
        );
        assert_eq!((c.of, c.missing.len()), (6, 0));
        // The old form: each shard folder named.
        let dirs: Vec<PathBuf> = (0..3)
            .map(|i| Shard::new(i, 3).unwrap().dir(&out))
            .collect();
        assert_eq!(collect(&dirs).unwrap().results.len(), 6);

        // A shard that never finished: missing runs named, in ranges.
        let gap = t.path().join("gap");
        fake_study(
            &Shard::new(0, 2).unwrap().dir(&gap),
            "f",
            9,
            &[0, 2, 4, 6, 8],
        );
        fake_study(&Shard::new(1, 2).unwrap().dir(&gap), "f", 9, &[1]);
        let c = collect(std::slice::from_ref(&gap)).unwrap();
        assert_eq!(c.missing, vec![3, 5, 7]);
        assert_eq!(index_list(&[3, 5, 6, 7, 9]), "3, 5-7, 9");

        // Refusals: the same folder twice, another study, an empty or foreign folder.
        let e = collect(&[out.clone(), out.clone()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("run 0 is in"), "{e}");
        let other = t.path().join("other");
        fake_study(&Shard::new(1, 3).unwrap().dir(&other), "g", 6, &[1]);
        let e = collect(&[dirs[0].clone(), Shard::new(1, 3).unwrap().dir(&other)])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("different studies") && e.contains("other"),
            "{e}"
        );
        let empty = t.path().join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        assert!(collect(std::slice::from_ref(&empty))
            .unwrap_err()
            .to_string()
            .contains("holds no study"));
        let foreign = t.path().join("foreign");
        std::fs::create_dir_all(&foreign).unwrap();
        std::fs::write(foreign.join(RUNS_FILE), "{}\n").unwrap();
        assert!(collect(&[foreign]).is_err());
        assert!(collect(&[t.path().join("none")]).is_err());
        let beyond = t.path().join("beyond");
        fake_study(&beyond, "f", 2, &[0, 2]);
        assert!(collect(&[beyond])
            .unwrap_err()
            .to_string()
            .contains("beyond"));
    }

    #[test]
    fn an_unfinished_last_line_is_cut_before_appending() {
        let d = tempfile::tempdir().unwrap();
        fake_study(d.path(), "f", 4, &[0, 1]);
        let path = d.path().join(RUNS_FILE);
        let whole = std::fs::read(&path).unwrap();
        let mut cut = whole.clone();
        cut.extend_from_slice(br#"{"run":2,"seed":2,"fing"#);
        std::fs::write(&path, &cut).unwrap();
        assert_eq!(read_runs(d.path()).unwrap().len(), 2);
        drop_unfinished_line(d.path()).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), whole);
        drop_unfinished_line(d.path()).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), whole);
        fake_study(d.path(), "f", 4, &[2]);
        assert_eq!(read_runs(d.path()).unwrap().len(), 3);
        drop_unfinished_line(&d.path().join("none")).unwrap();
    }

    #[test]
    fn quantiles() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert!((quantile(&v, 0.1) - 1.4).abs() < 1e-12);
        assert_eq!(quantile(&[1.0, f64::INFINITY], 0.5), f64::INFINITY);
    }

    #[test]
    fn summary_statistics() {
        let run = |i: usize, h: Vec<f64>| RunResult {
            run: i,
            seed: i as u64,
            fingerprint: "x".into(),
            best: vec![0.0; 3],
            best_cost: *h.last().unwrap(),
            history: h,
            best_cost_f64: None,
        };
        let s = summarize(vec![
            run(1, vec![4.0, 2.0, 2.0]),
            run(0, vec![3.0, 1.0, 1.0]),
            run(2, vec![9.0, 9.0, 3.0]),
        ])
        .unwrap();
        assert_eq!(s.runs, 3);
        assert_eq!(
            (s.best, s.median, s.worst),
            (Some(1.0), Some(2.0), Some(3.0))
        );
        assert_eq!(s.mean, Some(2.0));
        assert!((s.std.unwrap() - (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(s.iterations_to_1pct, vec![2, 2, 3]);
        assert_eq!(s.median_history, vec![Some(4.0), Some(2.0), Some(2.0)]);
        assert_eq!(s.results[0].run, 0);
        let mut other = run(3, vec![1.0]);
        other.fingerprint = "y".into();
        assert!(summarize(vec![run(0, vec![1.0]), other]).is_err());
    }

    /// runs.jsonl keeps an absent f64 check absent and a diverged one +∞, and reads lines
    /// written before the field existed.
    #[test]
    fn f64_check_round_trips() {
        let r = |c: Option<f64>| RunResult {
            run: 0,
            seed: 1,
            fingerprint: "x".into(),
            best: vec![1.0, 2.0, 3.0],
            best_cost: 0.5,
            history: vec![0.5],
            best_cost_f64: c,
        };
        for c in [None, Some(0.25), Some(f64::INFINITY)] {
            let line = serde_json::to_string(&r(c)).unwrap();
            assert_eq!(line.contains("best_cost_f64"), c.is_some(), "{line}");
            let back: RunResult = serde_json::from_str(&line).unwrap();
            assert_eq!(back, r(c));
        }
        let old = r#"{"run":0,"seed":1,"fingerprint":"x","best":[1.0,2.0,3.0],"best_cost":0.5,"history":[0.5]}"#;
        assert_eq!(serde_json::from_str::<RunResult>(old).unwrap(), r(None));
    }
}
