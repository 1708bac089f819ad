//! An MJCF file as an owned element tree, its `<include file>`s spliced in place, and the
//! attribute parsers the reader shares (numbers, lists, booleans), each error one line naming
//! the element.

use std::path::{Path, PathBuf};

/// One element: its tag, its attributes in the file's order, its child elements.
#[derive(Clone, Debug)]
pub(super) struct El {
    pub(super) tag: String,
    pub(super) attrs: Vec<(String, String)>,
    pub(super) children: Vec<El>,
}

/// How deep includes may nest (a file that includes itself is refused before this).
const MAX_INCLUDE_DEPTH: usize = 32;

impl El {
    /// The attribute `key`, if given.
    pub(super) fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// The child elements tagged `tag`.
    pub(super) fn all<'a>(&'a self, tag: &'a str) -> impl Iterator<Item = &'a El> + 'a {
        self.children.iter().filter(move |c| c.tag == tag)
    }

    /// `<tag name="...">` or `<tag>`, for errors.
    pub(super) fn what(&self) -> String {
        match self.attr("name") {
            Some(n) => format!("<{} name=\"{n}\">", self.tag),
            None => format!("<{}>", self.tag),
        }
    }
}

/// The `<mujoco>` root of `text` (read from `source`, its includes relative to `base_dir`),
/// every `<include file>` replaced by the children of the included file's `<mujoco>`.
pub(super) fn document(text: &str, source: &str, base_dir: &Path) -> Result<El, String> {
    let mut open = vec![PathBuf::from(source)];
    let root = parse_root(text, "")?;
    splice(root, base_dir, &mut open)
}

fn parse_root(text: &str, source: &str) -> Result<El, String> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        if source.is_empty() {
            format!("not XML: {e}")
        } else {
            format!("{source}: not XML: {e}")
        }
    })?;
    let root = doc.root_element();
    if !root.has_tag_name("mujoco") {
        return Err(format!(
            "{}the root element is <{}>, not <mujoco>",
            if source.is_empty() {
                String::new()
            } else {
                format!("{source}: ")
            },
            root.tag_name().name()
        ));
    }
    Ok(owned(&root))
}

fn owned(n: &roxmltree::Node) -> El {
    El {
        tag: n.tag_name().name().to_string(),
        attrs: n
            .attributes()
            .map(|a| (a.name().to_string(), a.value().to_string()))
            .collect(),
        children: n
            .children()
            .filter(|c| c.is_element())
            .map(|c| owned(&c))
            .collect(),
    }
}

/// `el` with its includes (and theirs) spliced in; `open` is the chain of files being read.
fn splice(el: El, dir: &Path, open: &mut Vec<PathBuf>) -> Result<El, String> {
    let mut children = Vec::with_capacity(el.children.len());
    for c in el.children {
        if c.tag != "include" {
            children.push(splice(c, dir, open)?);
            continue;
        }
        let file = c
            .attr("file")
            .ok_or_else(|| "an <include> without file=\"...\"".to_string())?;
        let path = dir.join(file);
        if open.contains(&path) || open.len() > MAX_INCLUDE_DEPTH {
            return Err(format!("<include file=\"{file}\">: it includes itself"));
        }
        let text = std::fs::read_to_string(&path).map_err(|e| {
            format!(
                "<include file=\"{file}\">: cannot read {}: {e}",
                path.display()
            )
        })?;
        let root = parse_root(&text, &path.display().to_string())
            .map_err(|e| format!("<include file=\"{file}\">: {e}"))?;
        open.push(path.clone());
        let inner_dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
        let root = splice(root, &inner_dir, open)?;
        open.pop();
        children.extend(root.children);
    }
    Ok(El { children, ..el })
}

/// A finite number.
pub(super) fn number(s: &str, what: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("{what}: '{s}' is not a finite number")),
    }
}

/// Finite numbers separated by white space, as many as the text holds.
pub(super) fn numbers(s: &str, what: &str) -> Result<Vec<f64>, String> {
    s.split_whitespace().map(|t| number(t, what)).collect()
}

/// Exactly `N` numbers.
pub(super) fn exactly<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let v = numbers(s, what)?;
    v.try_into()
        .map_err(|_| format!("{what}: '{s}' is not {N} numbers"))
}

/// `true` or `false`.
pub(super) fn boolean(s: &str, what: &str) -> Result<bool, String> {
    match s.trim() {
        "true" => Ok(true),
        "false" => Ok(false),
        _ => Err(format!("{what}: '{s}' is not true or false")),
    }
}

/// `limited`-like attributes: `true`, `false` or `auto` (None).
pub(super) fn tristate(s: Option<&str>, what: &str) -> Result<Option<bool>, String> {
    match s.map(str::trim) {
        None | Some("auto") => Ok(None),
        Some(v) => boolean(v, what).map(Some),
    }
}
