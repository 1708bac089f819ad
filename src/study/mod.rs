//! Many independent PSO runs, their swarms evaluated together: one batch per iteration holds
//! every swarm of a wave (R × P gain sets), which is what fills a GPU.
//!
//! Each run is the same as a lone `tune` with its seed: the swarms never share anything but
//! the batch. Finished runs are appended to `runs.jsonl` one line each, so a killed study
//! resumes from the runs it finished.

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::eval::cpu::f64_reference;
use crate::eval::Evaluator;
use crate::model::controller::Kind;
use crate::model::cost::Metrics;
use crate::pso::{PsoSettings, Swarm};

mod shards;
pub use shards::{
    collect, index_list, Collected, DirLock, Shard, StudyHead, LOCK_FILE, SHARDS_DIR,
};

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
    /// The metrics of the best gains on each plant (`model::cost`), computed by the study's
    /// evaluator; absent when every evaluation diverged, and in runs written before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<Vec<Metrics>>,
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

/// Runs `runs` (index, seed) PSOs, `waves.per_batch` swarms at a time sharing one evaluation
/// per iteration; `done(result)` is called as each wave finishes, in run order.
pub fn run_waves(
    settings: &PsoSettings,
    runs: &[(usize, u64)],
    waves: &Waves,
    evaluator: &mut dyn Evaluator,
    mut done: impl FnMut(&RunResult) -> Result<()>,
) -> Result<()> {
    let dim = settings.dim();
    evaluator.check_dim(dim)?;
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
            let mut costs = evaluator.evaluate_positions(&positions, dim)?;
            if let Some(r) = reference.as_mut().filter(|_| settings.verify_best) {
                verify_candidates(&swarms, &active, &mut costs, dim, r.as_mut())?;
            }
            for (&i, c) in active.iter().zip(costs.chunks_exact(settings.particles)) {
                swarms[i].tell(c);
            }
        }
        let results: Vec<_> = swarms.into_iter().map(|s| s.into_result()).collect();
        let bests: Vec<f64> = results.iter().flat_map(|r| r.best.clone()).collect();
        let f64_costs = reference
            .as_mut()
            .map(|r| r.evaluate_positions(&bests, dim))
            .transpose()?;
        let m = evaluator.plants();
        let metrics = evaluator.evaluate_positions_metrics(&bests, dim)?;
        for (k, (&(run, seed), r)) in wave.iter().zip(results).enumerate() {
            let metrics = r
                .best_cost
                .is_finite()
                .then(|| metrics[k * m..(k + 1) * m].to_vec());
            done(&RunResult {
                run,
                seed,
                fingerprint: fingerprint.to_string(),
                best: r.best,
                best_cost: r.best_cost,
                history: r.history,
                best_cost_f64: f64_costs.as_ref().map(|c| c[k]),
                metrics,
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
        for (&k, c) in at.iter().zip(verifier.evaluate_positions(&x, dim)?) {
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
    /// The controller, when it is not the paper's RISE: it names the gains of `results`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<Kind>,
    /// The names of the gains of `results` when the controller's alone do not say them (a
    /// URDF robot's per-joint gains: ks_1..ks_N, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain_names: Option<Vec<String>>,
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
        controller: None,
        gain_names: None,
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

    pub(super) fn fake_study(dir: &Path, fp: &str, runs: usize, have: &[usize]) {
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
                    metrics: None,
                },
            )
            .unwrap();
        }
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
            metrics: None,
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
            metrics: None,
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
