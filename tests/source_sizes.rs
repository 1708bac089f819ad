//! The size limits of the library's source, so that no file or function grows past what one
//! reads at a sitting without this test failing:
//!
//! - no file under `src/` has more than [`MAX_FILE_LINES`] lines before its first
//!   `#[cfg(test)]` (a unit-test module at the end does not count);
//! - no function under `src/` is more than [`MAX_FN_LINES`] lines long, from its `fn` line to
//!   its closing brace (found by matching braces, skipping comments, strings and character
//!   literals).
//!
//! Exempt: `src/sim_f32/kernel.rs` and `src/sim_f32/arm.rs`, the f32 twins of
//! `shaders/closed_loop.wgsl` and `shaders/arm.wgsl`, written function for function as the
//! shaders are (docs/design.md, "The CPU's f32 path"). The test names every offender, not
//! only the first.

use std::fs;
use std::path::{Path, PathBuf};

/// Lines a file may have before its first `#[cfg(test)]`.
const MAX_FILE_LINES: usize = 600;
/// Lines a function may have, its signature and closing brace included.
const MAX_FN_LINES: usize = 120;
/// Files under `src/` the limits do not apply to.
const EXEMPT: [&str; 2] = ["src/sim_f32/kernel.rs", "src/sim_f32/arm.rs"];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file under `dir`, as paths from the repository's root, sorted.
fn rust_files(root: &Path, dir: &Path, out: &mut Vec<String>) {
    let mut kids: Vec<PathBuf> = fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|d| d.expect("a directory entry").path())
        .collect();
    kids.sort();
    for p in kids {
        if p.is_dir() {
            rust_files(root, &p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            let rel = p.strip_prefix(root).expect("under the root");
            out.push(rel.to_string_lossy().replace('\\', "/"));
        }
    }
}

/// Lines before the first line that starts with `#[cfg(test)]` (all of them without one).
fn lines_before_tests(text: &str) -> usize {
    text.lines()
        .position(|l| l.trim_start().starts_with("#[cfg(test)]"))
        .unwrap_or_else(|| text.lines().count())
}

/// Whether `line` starts an item `fn` (after its visibility and qualifiers), and its name.
fn fn_name(line: &str) -> Option<&str> {
    let mut rest = line.trim_start();
    loop {
        let before = rest;
        for q in ["pub ", "const ", "unsafe ", "async ", "default ", "extern "] {
            if let Some(r) = rest.strip_prefix(q) {
                rest = r.trim_start();
            }
        }
        if rest.starts_with("pub(") {
            let close = rest.find(')')?;
            rest = rest[close + 1..].trim_start();
        }
        if rest.starts_with('"') {
            // extern "C"
            let close = rest[1..].find('"')?;
            rest = rest[close + 2..].trim_start();
        }
        if rest == before {
            break;
        }
    }
    let name = rest.strip_prefix("fn ")?;
    let end = name
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(name.len());
    (end > 0).then(|| &name[..end])
}

/// The text's code as one character per character with comments, string and character
/// literals blanked (newlines kept), so that braces can be counted.
fn code_only(text: &str) -> Vec<char> {
    let c: Vec<char> = text.chars().collect();
    let mut out = c.clone();
    let blank = |out: &mut Vec<char>, from: usize, to: usize| {
        for x in &mut out[from..to] {
            if *x != '\n' {
                *x = ' ';
            }
        }
    };
    let mut i = 0;
    while i < c.len() {
        let next = c.get(i + 1).copied();
        if c[i] == '/' && next == Some('/') {
            let end = (i..c.len()).find(|&k| c[k] == '\n').unwrap_or(c.len());
            blank(&mut out, i, end);
            i = end;
        } else if c[i] == '/' && next == Some('*') {
            let (mut depth, mut k) = (1, i + 2);
            while k < c.len() && depth > 0 {
                if c[k] == '/' && c.get(k + 1) == Some(&'*') {
                    depth += 1;
                    k += 2;
                } else if c[k] == '*' && c.get(k + 1) == Some(&'/') {
                    depth -= 1;
                    k += 2;
                } else {
                    k += 1;
                }
            }
            blank(&mut out, i, k);
            i = k;
        } else if c[i] == 'r'
            && (next == Some('"') || next == Some('#'))
            && (i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_'))
        {
            // A raw string r"..." or r#"..."#.
            let hashes = c[i + 1..].iter().take_while(|&&x| x == '#').count();
            if c.get(i + 1 + hashes) != Some(&'"') {
                i += 1;
                continue;
            }
            let mut k = i + 2 + hashes;
            while k < c.len() {
                if c[k] == '"'
                    && c[k + 1..]
                        .iter()
                        .take(hashes)
                        .filter(|&&x| x == '#')
                        .count()
                        == hashes
                {
                    k += 1 + hashes;
                    break;
                }
                k += 1;
            }
            blank(&mut out, i, k.min(c.len()));
            i = k;
        } else if c[i] == '"' {
            let mut k = i + 1;
            while k < c.len() && c[k] != '"' {
                k += if c[k] == '\\' { 2 } else { 1 };
            }
            blank(&mut out, i, (k + 1).min(c.len()));
            i = k + 1;
        } else if c[i] == '\'' {
            // A character literal ('x', '\n', '\u{7b}'); otherwise a lifetime or a label.
            let end = if next == Some('\\') {
                (i + 2..c.len()).find(|&k| c[k] == '\'')
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(e) => {
                    blank(&mut out, i, e + 1);
                    i = e + 1;
                }
                None => i += 1,
            }
        } else {
            i += 1;
        }
    }
    out
}

/// Every function of `text` longer than `max` lines: (first line, name, lines), lines 1-based.
fn long_fns(text: &str, max: usize) -> Vec<(usize, String, usize)> {
    let code: String = code_only(text).into_iter().collect();
    let lines: Vec<&str> = code.lines().collect();
    let mut out = Vec::new();
    for (start, line) in lines.iter().enumerate() {
        let Some(name) = fn_name(line) else {
            continue;
        };
        // The body's opening brace, unless a `;` outside the signature's parentheses and
        // brackets (`[T; N]`) ends a declaration first (a trait's).
        let (mut depth, mut nest, mut opened, mut end) = (0usize, 0i32, false, None);
        'scan: for (k, l) in lines.iter().enumerate().skip(start) {
            for ch in l.chars() {
                match ch {
                    '(' | '[' if !opened => nest += 1,
                    ')' | ']' if !opened => nest -= 1,
                    ';' if !opened && nest == 0 => break 'scan,
                    '{' => {
                        opened = true;
                        depth += 1;
                    }
                    '}' if opened => {
                        depth -= 1;
                        if depth == 0 {
                            end = Some(k);
                            break 'scan;
                        }
                    }
                    _ => {}
                }
            }
        }
        if let Some(e) = end {
            let n = e - start + 1;
            if n > max {
                out.push((start + 1, name.to_string(), n));
            }
        }
    }
    out
}

/// Every offender of `src/` against the limits, one line each.
fn offenders(max_file: usize, max_fn: usize) -> Vec<String> {
    let root = root();
    let mut files = Vec::new();
    rust_files(&root, &root.join("src"), &mut files);
    assert!(files.len() > 50, "src/ read: {files:?}");
    let mut out = Vec::new();
    for f in files.iter().filter(|f| !EXEMPT.contains(&f.as_str())) {
        let text = fs::read_to_string(root.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        let n = lines_before_tests(&text);
        if n > max_file {
            out.push(format!(
                "{f}: {n} lines before its tests (at most {max_file})"
            ));
        }
        for (line, name, n) in long_fns(&text, max_fn) {
            out.push(format!(
                "{f}:{line}: fn {name} is {n} lines (at most {max_fn})"
            ));
        }
    }
    out
}

#[test]
fn no_source_file_or_function_is_above_its_limit() {
    for e in EXEMPT {
        assert!(root().join(e).is_file(), "the exempt {e} is not there");
    }
    let found = offenders(MAX_FILE_LINES, MAX_FN_LINES);
    assert!(
        found.is_empty(),
        "{} above the limits (split them):\n{}",
        found.len(),
        found.join("\n")
    );
}

#[test]
fn a_long_function_is_caught_and_braces_in_literals_are_not_counted() {
    let body = |n: usize, filler: &str| -> String {
        let mut s = String::from("pub(crate) fn long<T>(x: T) -> T\nwhere\n    T: Copy,\n{\n");
        for _ in 0..n {
            s.push_str(filler);
            s.push('\n');
        }
        s.push_str("    x\n}\n");
        s
    };
    // 4 lines of signature, the filler, the tail and the closing brace.
    let at = |n: usize, filler: &str| long_fns(&body(n, filler), MAX_FN_LINES);
    assert_eq!(at(MAX_FN_LINES - 6, "    let a = 1;"), vec![]);
    assert_eq!(
        at(MAX_FN_LINES - 5, "    let a = 1;"),
        vec![(1, "long".to_string(), MAX_FN_LINES + 1)]
    );
    // Braces in strings, raw strings, characters and comments do not close the body early.
    for filler in [
        r#"    let s = "}}}";"#,
        r##"    let s = r#"}"#;"##,
        "    let c = '}';",
        "    let c = '\\u{7d}';",
        "    // }",
        "    /* } */",
        "    let f = |v: &'static str| v.len();",
    ] {
        assert_eq!(
            at(MAX_FN_LINES, filler).len(),
            1,
            "a long fn with {filler:?} lines"
        );
    }
    // A declaration without a body is no function body.
    assert_eq!(
        long_fns("trait T {\n    fn f(&self);\n}\n", 0).len(),
        0,
        "a trait's declaration"
    );
    // A `;` in the signature's types does not end it.
    assert_eq!(
        long_fns("fn f(x: [u8; 3]) -> [u8; 3] {\n    x\n}\n", 2),
        vec![(1, "f".to_string(), 3)]
    );
    // The file limit counts up to the first #[cfg(test)].
    assert_eq!(lines_before_tests("a\nb\n#[cfg(test)]\nmod tests {}\n"), 2);
    assert_eq!(lines_before_tests("a\nb\n"), 2);
    // And the real tree: with the limits lowered, something is over them.
    let lowered = offenders(100, 30);
    assert!(
        lowered
            .iter()
            .any(|o| o.contains(" lines before its tests")),
        "{lowered:?}"
    );
    assert!(lowered.iter().any(|o| o.contains(": fn ")), "{lowered:?}");
}
