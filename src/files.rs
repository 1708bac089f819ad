//! Files: the outputs a user keeps, written whole or not at all, and the gains CSV a user gives.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::model::controller::Gains;
use crate::model::controller::Kind;

/// Writes `contents` to `path` through a temporary file in the same directory and a rename, so
/// a reader never sees a half-written file.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io("cannot write", path, e)
    })
}

/// Creates an output directory (and its parents) before any long work starts.
pub fn prepare_dir(dir: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(dir)
        .map_err(|e| Error::io("cannot create output directory", dir, e))?;
    if !dir.is_dir() {
        return Err(Error::input(format!(
            "{} is not a directory",
            dir.display()
        )));
    }
    Ok(dir.to_path_buf())
}

/// Reads a gains CSV file with header `ks,beta1,alpha2`.
pub fn read_gains_file(path: &Path) -> Result<Vec<Gains>> {
    read_gains_file_of(path, Kind::Rise)
}

/// Reads a gains CSV file of a controller kind: its header names the kind's gains (`kp,kd`
/// for PD; RISE's is `ks,beta1,alpha2`, with `,alpha1` when α1 is in the file).
pub fn read_gains_file_of(path: &Path, kind: Kind) -> Result<Vec<Gains>> {
    let text =
        std::fs::read_to_string(path).map_err(|e| Error::io("cannot read gains file", path, e))?;
    let parsed = match kind {
        Kind::Rise => parse_gains_csv(&text),
        k => parse_kind_csv(&text, k),
    };
    parsed.map_err(|m| Error::input(format!("{}: {m}", path.display())))
}

/// Reads a CSV file of gain rows whose header is one of `headers` (a URDF robot's per-joint
/// gains: `ks_1,...,alpha2_N`, or with `alpha1_1..alpha1_N`): the rows one after another and
/// the values per row.
pub fn read_rows_file(path: &Path, headers: &[Vec<String>]) -> Result<(Vec<f64>, usize)> {
    let text =
        std::fs::read_to_string(path).map_err(|e| Error::io("cannot read gains file", path, e))?;
    let bad = |m: String| Error::input(format!("{}: {m}", path.display()));
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let expected = || {
        headers
            .iter()
            .map(|h| h.join(","))
            .collect::<Vec<_>>()
            .join(" or ")
    };
    let header: Vec<String> = match lines.next() {
        Some((_, h)) => h.split(',').map(|c| c.trim().to_string()).collect(),
        None => return Err(bad(format!("empty file (expected header {})", expected()))),
    };
    if !headers.contains(&header) {
        return Err(bad(format!(
            "line 1: expected header {}, got '{}'",
            expected(),
            header.join(",")
        )));
    }
    let dim = header.len();
    let mut rows = Vec::new();
    for (i, l) in lines {
        let v = l
            .split(',')
            .map(|c| c.trim().parse::<f64>())
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|_| bad(format!("line {}: not numbers: '{l}'", i + 1)))?;
        if v.len() != dim {
            return Err(bad(format!(
                "line {}: {} values, the header has {dim}",
                i + 1,
                v.len()
            )));
        }
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            return Err(bad(format!(
                "line {}: gains must be finite, got '{x}'",
                i + 1
            )));
        }
        rows.extend(v);
    }
    if rows.is_empty() {
        return Err(bad("no gain sets after the header".into()));
    }
    Ok((rows, dim))
}

/// Gains CSV text of a kind other than RISE: its names as the header, one gain set a line.
fn parse_kind_csv(text: &str, kind: Kind) -> std::result::Result<Vec<Gains>, String> {
    let names = kind.gain_names().join(",");
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let header: Vec<String> = match lines.next() {
        Some((_, h)) => h.split(',').map(|c| c.trim().to_string()).collect(),
        None => return Err(format!("empty file (expected header {names})")),
    };
    if header != kind.gain_names() {
        return Err(format!(
            "line 1: expected header {names} ({} gains), got '{}'",
            kind.name(),
            header.join(",")
        ));
    }
    let gains = lines
        .map(|(i, l)| {
            let v = l
                .split(',')
                .map(|c| c.trim().parse::<f64>())
                .collect::<std::result::Result<Vec<_>, _>>()
                .map_err(|_| format!("line {}: not numbers: '{l}'", i + 1))?;
            kind.gains(&v).map_err(|m| format!("line {}: {m}", i + 1))
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    if gains.is_empty() {
        return Err("no gain sets after the header".into());
    }
    Ok(gains)
}

/// Parses gains CSV text: a header `ks,beta1,alpha2` (or `ks,beta1,alpha2,alpha1`) and one
/// gain set a line, blank lines ignored; the error names the line.
pub fn parse_gains_csv(text: &str) -> std::result::Result<Vec<Gains>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let header: Vec<String> = match lines.next() {
        Some((_, h)) => h.split(',').map(|c| c.trim().to_string()).collect(),
        None => return Err("empty file (expected header ks,beta1,alpha2)".into()),
    };
    let with_alpha1 = header == ["ks", "beta1", "alpha2", "alpha1"];
    if header != ["ks", "beta1", "alpha2"] && !with_alpha1 {
        return Err(format!(
            "line 1: expected header ks,beta1,alpha2 (or ks,beta1,alpha2,alpha1), got '{}'",
            header.join(",")
        ));
    }
    let gains = lines
        .map(|(i, l)| {
            let g = l
                .parse::<Gains>()
                .map_err(|m| format!("line {}: {m}", i + 1))?;
            if l.split(',').count() != header.len() {
                return Err(format!(
                    "line {}: {} values, but the header has {}",
                    i + 1,
                    l.split(',').count(),
                    header.len()
                ));
            }
            Ok(g)
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    if gains.is_empty() {
        return Err("no gain sets after the header".into());
    }
    Ok(gains)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_csv() {
        let g = parse_gains_csv("ks,beta1,alpha2\n1,2,3\n\n4, 5 ,6\n").unwrap();
        assert_eq!(
            g,
            vec![Gains::new(1.0, 2.0, 3.0), Gains::new(4.0, 5.0, 6.0)]
        );
        assert!(parse_gains_csv("").is_err());
        assert!(parse_gains_csv("a,b,c\n1,2,3").is_err());
        assert!(parse_gains_csv("ks,beta1,alpha2\n").is_err());
        let e = parse_gains_csv("ks,beta1,alpha2\n1,2,3\n1,2\n").unwrap_err();
        assert!(e.starts_with("line 3"), "{e}");
        assert!(parse_gains_csv("ks,beta1,alpha2\n1,nan,3\n").is_err());
        let g = parse_gains_csv("ks,beta1,alpha2,alpha1\n1,2,3,4\n").unwrap();
        assert_eq!(g[0].alpha1, Some(4.0));
        assert!(parse_gains_csv("ks,beta1,alpha2,alpha1\n1,2,3\n").is_err());
        assert!(parse_gains_csv("ks,beta1,alpha2\n1,2,3,4\n").is_err());
    }

    #[test]
    fn atomic_write_replaces_whole_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.csv");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "two");
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
        assert!(write_atomic(&d.path().join("no/such/dir/x"), b"z").is_err());
    }
}
