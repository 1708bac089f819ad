//! docs/design.md's layout section against the tree, so that the list cannot go stale
//! silently. The rule, as the section states it:
//!
//! - a line that starts in the first column names one or more paths from the repository's root
//!   (the text up to the first two spaces, separated by ", "; a bare name after the first is in
//!   the first one's folder), then says what they hold; the lines indented under it belong to it;
//! - a name `NAME.rs`, `NAME.wgsl` or `NAME/` in a line's text is in that line's folder (a path
//!   with a `/` inside it that starts with a top-level folder of the repository is from the root);
//! - every path and name so given exists (a name ending in `/` as a folder, any other as a file);
//! - every `.rs` file under `src/` (a folder's `mod.rs`, which its folder's line stands for, and
//!   a unit-test `tests.rs` aside), every folder under `src/` and every file of `shaders/` is
//!   named.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

/// The folders a path in the text may start from.
const ROOTS: [&str; 9] = [
    "src/",
    "shaders/",
    "tests/",
    "benches/",
    "docs/",
    "configs/",
    "examples/",
    "python/",
    ".ci/",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The lines of the first code block after `## Layout`.
fn layout_block(doc: &str) -> Result<Vec<&str>, String> {
    let mut lines = doc.lines().skip_while(|l| l.trim_end() != "## Layout");
    if lines.next().is_none() {
        return Err("no `## Layout` section".into());
    }
    let mut lines = lines.skip_while(|l| !l.starts_with("```"));
    if lines.next().is_none() {
        return Err("no code block in the layout section".into());
    }
    let block: Vec<&str> = lines.take_while(|l| !l.starts_with("```")).collect();
    if block.is_empty() {
        return Err("the layout's code block is empty".into());
    }
    Ok(block)
}

/// One line of the layout with the lines indented under it.
struct Entry {
    /// The paths it names, from the root (a folder with its trailing `/`).
    paths: Vec<String>,
    /// What it says about them.
    text: String,
}

impl Entry {
    /// The folder its bare names are in: the first path's, or the first path if a folder.
    fn folder(&self) -> &str {
        let first = &self.paths[0];
        if first.ends_with('/') {
            first
        } else {
            first.rfind('/').map_or("", |i| &first[..=i])
        }
    }
}

fn entries(block: &[&str]) -> Result<Vec<Entry>, String> {
    let mut out: Vec<Entry> = Vec::new();
    for line in block {
        if line.trim().is_empty() {
            continue;
        }
        if line.starts_with(' ') {
            let last = out
                .last_mut()
                .ok_or_else(|| format!("an indented first line: {line:?}"))?;
            last.text.push(' ');
            last.text.push_str(line.trim());
            continue;
        }
        let (names, text) = match line.find("  ") {
            Some(i) => (&line[..i], line[i..].trim()),
            None => (line.trim_end(), ""),
        };
        let mut paths: Vec<String> = Vec::new();
        for name in names.split(", ") {
            let name = name.trim();
            if name.is_empty() {
                return Err(format!("an empty name in {line:?}"));
            }
            let path = match paths.first() {
                Some(first) if !name.trim_end_matches('/').contains('/') => {
                    let dir = if first.ends_with('/') {
                        first.as_str()
                    } else {
                        first.rfind('/').map_or("", |i| &first[..=i])
                    };
                    format!("{dir}{name}")
                }
                _ => name.to_string(),
            };
            paths.push(path);
        }
        out.push(Entry {
            paths,
            text: text.to_string(),
        });
    }
    Ok(out)
}

/// The paths, from the root, that a line's text names.
fn named_in_text(e: &Entry) -> Vec<String> {
    let mut out = Vec::new();
    for word in e.text.split_whitespace() {
        let w = word
            .trim_matches(|c: char| "()[]{},;:`'\"*".contains(c))
            .trim_end_matches(['.', ',', ';', ':', ')']);
        let is_file = w.ends_with(".rs") || w.ends_with(".wgsl");
        let is_folder = w.ends_with('/') && w.len() > 1;
        if ROOTS.iter().any(|r| w.starts_with(r)) && w.trim_end_matches('/').contains('/') {
            out.push(w.to_string());
        } else if (is_file || is_folder) && !w.starts_with('/') && !w.contains("..") {
            out.push(format!("{}{w}", e.folder()));
        }
    }
    out
}

/// Every file and folder the rule asks to be named, as paths from the root.
fn must_be_named(root: &Path) -> Vec<String> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<String>) {
        let mut kids: Vec<PathBuf> = fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|d| d.expect("a directory entry").path())
            .collect();
        kids.sort();
        for p in kids {
            let rel = p.strip_prefix(root).expect("under the root");
            let rel = rel.to_string_lossy().replace('\\', "/");
            if p.is_dir() {
                out.push(format!("{rel}/"));
                walk(root, &p, out);
            } else {
                let name = p.file_name().expect("a file name").to_string_lossy();
                if name.ends_with(".rs") && name != "mod.rs" && name != "tests.rs" {
                    out.push(rel);
                }
            }
        }
    }
    let mut out = Vec::new();
    walk(root, &root.join("src"), &mut out);
    let mut shaders: Vec<String> = fs::read_dir(root.join("shaders"))
        .expect("shaders/")
        .map(|d| d.expect("a directory entry").path())
        .filter(|p| p.is_file())
        .map(|p| format!("shaders/{}", p.file_name().unwrap().to_string_lossy()))
        .collect();
    shaders.sort();
    out.extend(shaders);
    out
}

/// What is wrong with `doc`'s layout against the tree at `root`, one line each.
fn problems(doc: &str, root: &Path) -> Vec<String> {
    let entries = match layout_block(doc).and_then(|b| entries(&b)) {
        Ok(e) => e,
        Err(e) => return vec![e],
    };
    let mut named: BTreeSet<String> = BTreeSet::new();
    let mut out = Vec::new();
    for e in &entries {
        let given = e.paths.iter().map(|p| (p.clone(), "a line"));
        let in_text = named_in_text(e).into_iter().map(|p| (p, "the text"));
        for (p, at) in given.chain(in_text) {
            let full = root.join(p.trim_end_matches('/'));
            let exists = if p.ends_with('/') {
                full.is_dir()
            } else {
                full.is_file()
            };
            if !exists {
                out.push(format!(
                    "`{p}` (in {at} of the entry for `{}`) does not exist",
                    e.paths[0]
                ));
            }
            named.insert(p);
        }
    }
    for p in must_be_named(root) {
        if !named.contains(&p) {
            out.push(format!(
                "`{p}` is named nowhere (give it a line, or name it in its folder's line)"
            ));
        }
    }
    out
}

fn design() -> String {
    fs::read_to_string(root().join("docs/design.md")).expect("docs/design.md")
}

#[test]
fn the_design_docs_layout_names_every_file_and_only_files_that_exist() {
    let found = problems(&design(), &root());
    assert!(
        found.is_empty(),
        "docs/design.md's layout section is stale:\n{}",
        found.join("\n")
    );
}

#[test]
fn a_stale_layout_is_caught() {
    let doc = design();
    // A line for a file that is not there.
    let extra = doc.replacen(
        "src/files.rs ",
        "src/no_such_file.rs         gone\nsrc/files.rs ",
        1,
    );
    assert_ne!(extra, doc, "the layout has a line for src/files.rs");
    let found = problems(&extra, &root());
    assert!(
        found.iter().any(|p| p.contains("`src/no_such_file.rs`")),
        "{found:?}"
    );
    // A file that the list no longer names: drop src/files.rs's line.
    let dropped: String = doc
        .lines()
        .filter(|l| !l.starts_with("src/files.rs "))
        .map(|l| format!("{l}\n"))
        .collect();
    let found = problems(&dropped, &root());
    assert!(
        found
            .iter()
            .any(|p| p.contains("`src/files.rs` is named nowhere")),
        "{found:?}"
    );
    // A name in a folder's text that is not in that folder.
    let wrong = doc.replacen("swarm.rs (the PSO", "swarms.rs (the PSO", 1);
    assert_ne!(wrong, doc);
    let found = problems(&wrong, &root());
    assert!(
        found.iter().any(|p| p.contains("`src/drive/swarms.rs`")),
        "{found:?}"
    );
    assert!(
        found
            .iter()
            .any(|p| p.contains("`src/drive/swarm.rs` is named nowhere")),
        "{found:?}"
    );
    // No layout section at all.
    assert_eq!(
        problems("# a doc\n", &root()),
        vec!["no `## Layout` section"]
    );
}
