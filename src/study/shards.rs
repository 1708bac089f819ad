//! Shards of a study: which runs a process does (`--shard I/N`, or a Slurm array task's
//! position), where a shard keeps its files under a shared `--out`, the lock that keeps a shard
//! from being run twice at once, and the gathering of a study's runs from its shards (`merge`).

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::{read_runs, RunResult, RUNS_FILE, STUDY_FILE};
use crate::error::{Error, Result};
use crate::model::controller::Kind;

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
    /// Its settings, of which a merge reads the controller's kind.
    #[serde(default)]
    pub settings: HeadSettings,
    /// The gains' names when the kind's alone do not say them (per-joint gains).
    #[serde(default)]
    pub gain_names: Option<Vec<String>>,
}

/// The part of a study's settings a merge reads.
#[derive(Clone, Debug, Default, Deserialize)]
pub struct HeadSettings {
    /// `[controller]`.
    #[serde(default)]
    pub controller: HeadController,
}

/// The part of `[controller]` a merge reads.
#[derive(Clone, Debug, Default, Deserialize)]
pub struct HeadController {
    /// The control law (RISE in a record that does not say).
    #[serde(default)]
    pub kind: Kind,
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
    /// The study's controller.
    pub kind: Kind,
    /// The gains' names when the kind's alone do not say them (per-joint gains).
    pub gain_names: Option<Vec<String>>,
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
    let kind = head
        .as_ref()
        .map_or(Kind::Rise, |(_, h)| h.settings.controller.kind);
    let gain_names = head.as_ref().and_then(|(_, h)| h.gain_names.clone());
    let of = head.map_or(0, |(_, h)| h.runs);
    let missing = (0..of).filter(|i| !seen.contains_key(i)).collect();
    results.sort_by_key(|r| r.run);
    Ok(Collected {
        results,
        of,
        missing,
        kind,
        gain_names,
    })
}

#[cfg(test)]
mod tests {
    use super::super::tests::fake_study;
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
}
