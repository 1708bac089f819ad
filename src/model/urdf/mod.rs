//! A robot from its URDF file: the serial chain from the root link to a tip link as a
//! [`ChainModel`].
//!
//! What is read (meshes, visuals and collisions are ignored):
//! - joints `revolute`, `continuous` (revolute without position limits), `prismatic` and
//!   `fixed`, with `<origin xyz rpy>`, `<axis xyz>` (default x), `<limit lower upper effort>`
//!   and `<dynamics damping friction>`; any other type is refused;
//! - `<inertial>`: `<mass>`, `<inertia>` and `<origin xyz rpy>`, the centre of mass and the
//!   orientation R of the inertia's axes in the link frame, so that the link-frame inertia
//!   about the centre of mass is R I Rᵀ.
//!
//! The chain runs from the root link (the one link no joint has as child; the fixed base, at
//! the origin) to the tip: `tip`, or, when none is given, the child of the last moving joint if
//! the moving joints form one chain. A link on a fixed joint is lumped into the body it hangs
//! from, with the joint's transform; so is every link behind a moving joint off the chain (a
//! gripper's fingers), locked at q = 0. Links before the first moving joint are the base.
//! `payload` is a point mass at the origin of the tip link's frame.
//!
//! What no physical robot has is refused in one line naming the link or joint
//! ([`crate::model::inertia`]): a link's negative principal moment, a joint's lower limit
//! above its upper one, a moving body (after lumping) without mass or with an inertia that is
//! not positive definite. A link whose principal moments break the triangle inequality is
//! accepted with a warning in [`ChainModel::warnings`].
//!
//! `elements.rs` reads the file's elements; `model::links` makes the chain of them.

use std::path::Path;

use crate::error::{Error, Result};
use crate::model::chain::ChainModel;
use crate::model::links::{self, Words};

mod elements;

use elements::elements;

pub use crate::model::links::UrdfOptions;

/// Reads `path` (see the module's documentation).
pub fn load(path: &Path, options: &UrdfOptions) -> Result<ChainModel> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        action: "cannot read the URDF",
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text, &path.display().to_string(), options)
}

/// Parses URDF text; `source` names it in errors.
pub fn parse(text: &str, source: &str, options: &UrdfOptions) -> Result<ChainModel> {
    let err = |m: String| Error::input(format!("{source}: {m}"));
    let doc = roxmltree::Document::parse(text).map_err(|e| err(format!("not XML: {e}")))?;
    let robot = doc.root_element();
    if !robot.has_tag_name("robot") {
        return Err(err(format!(
            "the root element is <{}>, not <robot>",
            robot.tag_name().name()
        )));
    }
    let name = robot.attribute("name").unwrap_or("robot").to_string();
    let elements = elements(&robot).map_err(&err)?;
    let words = Words {
        file: "URDF",
        link: "link",
    };
    links::assemble(name, &elements, options, words, source)
}
