//! The WGSL kernels, assembled from named modules (`shaders/*.wgsl`) by a small
//! preprocessor, as vello's shader build does.
//!
//! A module is a file of `shaders/` known by its name (without `.wgsl`). Three directives, each
//! alone on its line:
//! - `#import NAME` inserts module NAME there, once per kernel (a second import of the same
//!   module inserts nothing, so modules can import what they use);
//! - `#ifdef NAME` / `#ifndef NAME` … `#else` … `#endif` keep the lines of the branch whose
//!   condition holds, NAME being one of the defines the kernel is assembled with (`F64` for the
//!   f64 prelude, `LANES4` for four closed loops per invocation).
//!
//! Everything else is WGSL and is copied as it is.

use std::collections::HashSet;

use crate::error::{Error, Result};

/// Every module, by name.
pub const MODULES: &[(&str, &str)] = &[
    ("prelude", include_str!("../../../shaders/prelude.wgsl")),
    (
        "prelude_f32",
        include_str!("../../../shaders/prelude_f32.wgsl"),
    ),
    (
        "prelude_f64",
        include_str!("../../../shaders/prelude_f64.wgsl"),
    ),
    ("lanes", include_str!("../../../shaders/lanes.wgsl")),
    ("lanes1", include_str!("../../../shaders/lanes1.wgsl")),
    ("lanes2", include_str!("../../../shaders/lanes2.wgsl")),
    ("segment", include_str!("../../../shaders/segment.wgsl")),
    ("records", include_str!("../../../shaders/records.wgsl")),
    ("reference", include_str!("../../../shaders/reference.wgsl")),
    ("j3", include_str!("../../../shaders/j3.wgsl")),
    ("planar3r", include_str!("../../../shaders/planar3r.wgsl")),
    ("deviation", include_str!("../../../shaders/deviation.wgsl")),
    ("rise", include_str!("../../../shaders/rise.wgsl")),
    ("rk4", include_str!("../../../shaders/rk4.wgsl")),
    ("state", include_str!("../../../shaders/state.wgsl")),
    ("dispatch", include_str!("../../../shaders/dispatch.wgsl")),
    (
        "closed_loop",
        include_str!("../../../shaders/closed_loop.wgsl"),
    ),
    ("arm", include_str!("../../../shaders/arm.wgsl")),
    ("chain", include_str!("../../../shaders/chain.wgsl")),
    (
        "sin_cos_check",
        include_str!("../../../shaders/sin_cos_check.wgsl"),
    ),
];

/// The source of kernel `root` with `defines` set: its module with every import expanded and
/// every conditional resolved.
pub fn assemble(root: &str, defines: &[&str]) -> Result<String> {
    let mut out = String::new();
    let mut done = HashSet::new();
    let mut stack = Vec::new();
    expand(root, defines, &mut done, &mut stack, &mut out)?;
    Ok(out)
}

fn module(name: &str) -> Result<&'static str> {
    MODULES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, src)| *src)
        .ok_or_else(|| Error::device(format!("shader: no module named '{name}'")))
}

/// Appends module `name` (unless already there) to `out`; `stack` is the chain of imports
/// that led here, to refuse a circle.
fn expand<'a>(
    name: &'a str,
    defines: &[&str],
    done: &mut HashSet<&'a str>,
    stack: &mut Vec<&'a str>,
    out: &mut String,
) -> Result<()> {
    if stack.contains(&name) {
        return Err(Error::device(format!(
            "shader: circular import {} -> {name}",
            stack.join(" -> ")
        )));
    }
    if !done.insert(name) {
        return Ok(());
    }
    let src = module(name)?;
    stack.push(name);
    // One entry per open #if: (whether its enclosing lines are kept, whether this branch is).
    let mut conds: Vec<(bool, bool)> = Vec::new();
    let keep = |c: &[(bool, bool)]| c.last().is_none_or(|&(outer, this)| outer && this);
    for (i, line) in src.lines().enumerate() {
        let at = || format!("shader module '{name}', line {}", i + 1);
        let t = line.trim();
        let Some(directive) = t.strip_prefix('#') else {
            if keep(&conds) {
                out.push_str(line);
                out.push('\n');
            }
            continue;
        };
        let mut words = directive.split_whitespace();
        let (word, arg) = (words.next().unwrap_or(""), words.next());
        if words.next().is_some() {
            return Err(Error::device(format!("{}: '{t}' has too many words", at())));
        }
        match (word, arg) {
            ("import", Some(m)) => {
                if keep(&conds) {
                    expand(m, defines, done, stack, out)?;
                }
            }
            ("ifdef", Some(d)) | ("ifndef", Some(d)) => {
                let set = defines.contains(&d);
                conds.push((keep(&conds), set == (word == "ifdef")));
            }
            ("else", None) => match conds.last_mut() {
                Some(c) => c.1 = !c.1,
                None => return Err(Error::device(format!("{}: #else without #ifdef", at()))),
            },
            ("endif", None) => {
                if conds.pop().is_none() {
                    return Err(Error::device(format!("{}: #endif without #ifdef", at())));
                }
            }
            _ => return Err(Error::device(format!("{}: unknown directive '{t}'", at()))),
        }
    }
    if !conds.is_empty() {
        return Err(Error::device(format!(
            "shader module '{name}': #ifdef without #endif"
        )));
    }
    stack.pop();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kernel_assembles_without_directives() {
        for root in ["closed_loop", "arm", "chain", "sin_cos_check"] {
            for defines in [&[][..], &["F64"], &["LANES4"], &["F64", "LANES4"]] {
                let src = assemble(root, defines).unwrap();
                assert!(src.lines().all(|l| !l.trim_start().starts_with('#')));
                // The precision and the lanes the defines ask for, once each.
                let f64 = defines.contains(&"F64");
                assert_eq!(src.contains("alias real = f64;"), f64, "{root} {defines:?}");
                assert_eq!(src.matches("alias real =").count(), 1);
                assert_eq!(src.matches("alias lane =").count(), 1);
            }
        }
    }

    #[test]
    fn a_module_is_inserted_once() {
        let src = assemble("arm", &[]).unwrap();
        assert_eq!(src.matches("struct J3 {").count(), 1);
        assert_eq!(src.matches("fn closed_loop_arm(").count(), 1);
        // The arm kernel has the paper's modules but not the paper's entry point.
        assert!(!src.contains("fn closed_loop("));
    }

    #[test]
    fn bad_modules_are_refused() {
        assert!(assemble("nope", &[]).is_err());
    }
}
