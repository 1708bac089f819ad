//! MJCF `<default>` classes: the top-level unnamed default is class `main`; a nested
//! `<default class>` starts from its parent's values. A class holds its joint attributes and
//! its one default actuator (every actuator element in a default sets it, in MuJoCo's general
//! form).

use std::collections::HashMap;

use super::actuator::{General, KINDS};
use super::xml::El;

/// One class, its parent's values applied.
#[derive(Clone, Debug, Default)]
pub(super) struct Class {
    /// The `<joint>` attributes.
    pub(super) joint: HashMap<String, String>,
    /// The default actuator.
    pub(super) actuator: General,
}

/// The classes by name.
#[derive(Debug)]
pub(super) struct Classes(HashMap<String, Class>);

/// The class `main` is.
pub(super) const MAIN: &str = "main";

impl Classes {
    /// The classes of the `<default>`s among `root`'s children.
    pub(super) fn read(root: &El) -> Result<Classes, String> {
        let mut classes = HashMap::new();
        classes.insert(MAIN.to_string(), Class::default());
        for d in root.all("default") {
            if let Some(c) = d.attr("class").filter(|c| *c != MAIN) {
                return Err(format!(
                    "the top-level <default> is class '{MAIN}', not '{c}'"
                ));
            }
            let main = classes.remove(MAIN).unwrap_or_default();
            read_into(d, MAIN, main, &mut classes)?;
        }
        Ok(Classes(classes))
    }

    /// The class `name`, or a one-line refusal naming `what` (the element that names it).
    pub(super) fn get(&self, name: &str, what: &str) -> Result<&Class, String> {
        self.0
            .get(name)
            .ok_or_else(|| format!("{what}: class '{name}' is not defined"))
    }
}

/// Reads the default `d`, named `name`, starting from `inherited`, and its nested defaults.
fn read_into(
    d: &El,
    name: &str,
    inherited: Class,
    classes: &mut HashMap<String, Class>,
) -> Result<(), String> {
    let mut class = inherited;
    for c in &d.children {
        match c.tag.as_str() {
            "joint" => {
                for (k, v) in &c.attrs {
                    class.joint.insert(k.clone(), v.clone());
                }
            }
            t if KINDS.contains(&t) => {
                class.actuator = class
                    .actuator
                    .apply(c)
                    .map_err(|e| format!("<default class=\"{name}\">: {e}"))?;
            }
            _ => {}
        }
    }
    let nested: Vec<&El> = d.all("default").collect();
    if classes.insert(name.to_string(), class.clone()).is_some() && name != MAIN {
        return Err(format!("class '{name}' is defined twice"));
    }
    for n in nested {
        let child = n
            .attr("class")
            .ok_or_else(|| format!("a <default> inside class '{name}' without class=\"...\""))?;
        read_into(n, child, class.clone(), classes)?;
    }
    Ok(())
}
