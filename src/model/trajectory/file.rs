//! The `file` form of `[scenario.desired]`: a trajectory CSV file read into its spline, a
//! relative path taken from the config file's folder.

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use crate::error::Error;
use crate::model::spline::CubicSpline;

thread_local! {
    /// The folder a relative `file` is taken from while a config file is being parsed.
    static BASE_DIR: RefCell<Option<PathBuf>> = const { RefCell::new(None) };
}

/// Runs `f` (a parse of a config file's text) with a relative `[scenario.desired]` `file`
/// taken from `dir` rather than from the current directory.
pub(crate) fn with_base_dir<R>(dir: &Path, f: impl FnOnce() -> R) -> R {
    struct Restore(Option<PathBuf>);
    impl Drop for Restore {
        fn drop(&mut self) {
            BASE_DIR.set(self.0.take());
        }
    }
    let _restore = Restore(BASE_DIR.replace(Some(dir.to_path_buf())));
    f()
}

pub(super) fn resolve(file: &Path) -> PathBuf {
    BASE_DIR.with_borrow(|base| match base {
        Some(dir) if file.is_relative() => dir.join(file),
        _ => file.to_path_buf(),
    })
}

/// Reads a trajectory CSV file into its spline; the error is one line with the file's name.
pub(super) fn read_csv(path: &Path) -> std::result::Result<CubicSpline, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read trajectory file {}: {e}", path.display()))?;
    let (t, q) =
        parse_csv(&text).map_err(|m| format!("trajectory file {}: {m}", path.display()))?;
    CubicSpline::new(t, q)
        .map(|s| s.with_source(path))
        .map_err(|e| match e {
            Error::Config(m) => format!("trajectory file {}: {m}", path.display()),
            other => other.to_string(),
        })
}

/// Parses trajectory CSV text: the header `t,q1,q2,q3`, then one sample `t,q1,q2,q3` a line
/// (blank lines ignored), every number finite, t strictly increasing, at least 4 samples. The
/// error names the line.
pub fn parse_csv(text: &str) -> std::result::Result<(Vec<f64>, [Vec<f64>; 3]), String> {
    let (t, q) = parse_samples(text, 3)?;
    let [q1, q2, q3]: [Vec<f64>; 3] = q.try_into().map_err(|_| "three joints".to_string())?;
    Ok((t, [q1, q2, q3]))
}

/// [`parse_csv`] for `n` joints: the header `t,q1,..,qN`, samples of n + 1 numbers; the
/// angles joint by joint.
pub fn parse_samples(
    text: &str,
    n: usize,
) -> std::result::Result<(Vec<f64>, Vec<Vec<f64>>), String> {
    let header: Vec<String> = std::iter::once("t".to_string())
        .chain((1..=n).map(|j| format!("q{j}")))
        .collect();
    let names = header.join(",");
    let mut lines = text
        .trim_start_matches('\u{feff}')
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    match lines.next() {
        Some((_, h))
            if h.split(',')
                .map(str::trim)
                .eq(header.iter().map(String::as_str)) => {}
        Some((i, h)) => return Err(format!("line {i}: expected the header {names}, got '{h}'")),
        None => return Err(format!("empty file (expected the header {names})")),
    }
    let mut t = Vec::new();
    let mut q: Vec<Vec<f64>> = vec![Vec::new(); n];
    for (i, l) in lines {
        let v: Vec<f64> = l
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .ok()
            .filter(|v: &Vec<f64>| v.len() == n + 1)
            .ok_or_else(|| format!("line {i}: expected {} numbers {names}, got '{l}'", n + 1))?;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(format!("line {i}: not a finite number: '{l}'"));
        }
        if let Some(&prev) = t.last() {
            if v[0] <= prev {
                return Err(format!(
                    "line {i}: t = {} is not after the previous t = {prev} (t must increase strictly)",
                    v[0]
                ));
            }
        }
        t.push(v[0]);
        for j in 0..n {
            q[j].push(v[j + 1]);
        }
    }
    if t.len() < 4 {
        return Err(format!(
            "{} samples; a cubic spline needs at least 4",
            t.len()
        ));
    }
    Ok((t, q))
}
