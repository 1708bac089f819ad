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
//! `elements.rs` reads the file's elements; this module makes the chain of them.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};
use crate::model::chain::{Body, ChainModel, JointKind};
use crate::model::inertia;

mod elements;

use elements::{elements, Elements, Joint, Pose};

/// What the URDF does not say: the tip, gravity, whether damping and friction count, the
/// armature and a payload.
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfOptions {
    /// The link the chain ends at (None: the moving joints must form one chain).
    pub tip: Option<String>,
    /// g along −z of the root link [m/s²].
    pub gravity: f64,
    /// Whether the URDF's `<dynamics damping friction>` are part of the plant.
    pub friction: bool,
    /// The armature: one number for every joint, or one per joint (empty: 0).
    pub armature: Vec<f64>,
    /// A point mass at the tip link's origin \[kg\].
    pub payload: f64,
}

impl Default for UrdfOptions {
    fn default() -> Self {
        UrdfOptions {
            tip: None,
            gravity: 9.81,
            friction: true,
            armature: Vec::new(),
            payload: 0.0,
        }
    }
}

/// Reads `path` (see the module's documentation).
pub fn load(path: &Path, options: &UrdfOptions) -> Result<ChainModel> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        action: "cannot read the URDF",
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text, &path.display().to_string(), options)
}

/// Mass, first moment Σ m c and inertia about the frame's origin, in one frame: rigid bodies
/// add up in these.
#[derive(Clone, Copy, Debug)]
struct Lump {
    mass: f64,
    moment: Vector3<f64>,
    inertia_o: Matrix3<f64>,
}

impl Lump {
    const ZERO: Lump = Lump {
        mass: 0.0,
        moment: Vector3::new(0.0, 0.0, 0.0),
        inertia_o: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };
    /// Adds mass m with centre c and inertia `ic` about c (both in this frame).
    fn add(&mut self, m: f64, c: Vector3<f64>, ic: Matrix3<f64>) {
        self.mass += m;
        self.moment += m * c;
        self.inertia_o += ic + m * (Matrix3::identity() * c.norm_squared() - c * c.transpose());
    }
    /// (mass, centre of mass, inertia about it).
    fn finish(&self) -> (f64, Vector3<f64>, Matrix3<f64>) {
        if self.mass == 0.0 {
            return (0.0, Vector3::zeros(), self.inertia_o);
        }
        let c = self.moment / self.mass;
        let ic = self.inertia_o
            - self.mass * (Matrix3::identity() * c.norm_squared() - c * c.transpose());
        (self.mass, c, ic)
    }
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
    let Elements {
        links,
        inertials,
        joints,
    } = elements(&robot).map_err(&err)?;
    let tree = Tree::new(&links, &joints).map_err(&err)?;
    let tip = tree.tip(options.tip.as_ref(), &links).map_err(&err)?;
    let chain = tree.chain_to(&tip).map_err(&err)?;
    let (placed, placement) = tree.place(&chain);
    let mut lumps = vec![Lump::ZERO; chain.len()];
    let mut warnings = Vec::new();
    for l in &links {
        if let (Some((Some(b), pose)), Some(i)) = (placed.get(l), inertials.get(l)) {
            if let Some(w) = inertia::breaks_triangle(&i.inertia) {
                warnings.push(format!("{source}: link '{l}': {w}"));
            }
            lumps[*b].add(
                i.mass,
                pose.r * i.com + pose.p,
                pose.r * i.inertia * pose.r.transpose(),
            );
        }
    }
    let (tip_body, tip_pose) = placed[&tip];
    if options.payload != 0.0 {
        if !options.payload.is_finite() || options.payload < 0.0 {
            return Err(Error::config(format!(
                "robot.payload must be a finite number >= 0, got {}",
                options.payload
            )));
        }
        let b = tip_body.ok_or_else(|| err(format!("the tip link '{tip}' does not move")))?;
        lumps[b].add(options.payload, tip_pose.p, Matrix3::zeros());
    }
    let armature = armature(&options.armature, chain.len())?;
    let bodies = chain
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            body(
                &joints[k],
                &lumps[i],
                &placement[i],
                armature[i],
                options.friction,
            )
            .map_err(&err)
        })
        .collect::<Result<Vec<Body>>>()?;
    let model = ChainModel {
        name,
        root: tree.root,
        tip,
        bodies,
        gravity: options.gravity,
        payload: options.payload,
        tip_origin: tip_pose.p,
        warnings,
    };
    model.validate()?;
    Ok(model)
}

/// Each link's body (None: the base) and its pose in that body's frame.
type Placed = HashMap<String, (Option<usize>, Pose)>;

/// The links' tree: each link's joint from its parent, and the root link.
struct Tree<'a> {
    joints: &'a [Joint],
    parent_joint: HashMap<&'a str, usize>,
    root: String,
}

impl<'a> Tree<'a> {
    /// Refuses a joint that names an undefined link, a link with two parents, and anything
    /// but one root.
    fn new(links: &[String], joints: &'a [Joint]) -> std::result::Result<Tree<'a>, String> {
        let mut parent_joint: HashMap<&str, usize> = HashMap::new();
        for (k, j) in joints.iter().enumerate() {
            for l in [&j.parent, &j.child] {
                if !links.contains(l) {
                    return Err(format!(
                        "joint '{}' names link '{l}', which is not defined",
                        j.name
                    ));
                }
            }
            if parent_joint.insert(j.child.as_str(), k).is_some() {
                return Err(format!("link '{}' is the child of two joints", j.child));
            }
        }
        let roots: Vec<&String> = links
            .iter()
            .filter(|l| !parent_joint.contains_key(l.as_str()))
            .collect();
        let root = match roots.as_slice() {
            [r] => (*r).clone(),
            [] => return Err("the joints form a loop: no root link".into()),
            _ => {
                return Err(format!(
                    "{} root links ({}): a robot is one tree",
                    roots.len(),
                    roots
                        .iter()
                        .map(|s| s.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            }
        };
        Ok(Tree {
            joints,
            parent_joint,
            root,
        })
    }

    /// The path of joints from the root to a link.
    fn path_to(&self, link: &str) -> std::result::Result<Vec<usize>, String> {
        let mut path = Vec::new();
        let mut l = link;
        while let Some(&k) = self.parent_joint.get(l) {
            if path.len() > self.joints.len() {
                return Err("the joints form a loop".into());
            }
            path.push(k);
            l = self.joints[k].parent.as_str();
        }
        path.reverse();
        Ok(path)
    }

    /// The tip link: `tip`, or the deepest moving joint's child if every moving joint is on
    /// its path.
    fn tip(&self, tip: Option<&String>, links: &[String]) -> std::result::Result<String, String> {
        if let Some(t) = tip {
            if !links.contains(t) {
                return Err(format!("the tip link '{t}' is not in the URDF"));
            }
            return Ok(t.clone());
        }
        let joints = self.joints;
        let moving: Vec<usize> = (0..joints.len()).filter(|&k| joints[k].moving()).collect();
        let mut best: Option<(usize, Vec<usize>)> = None;
        for &k in &moving {
            let p = self.path_to(&joints[k].child)?;
            if best.as_ref().is_none_or(|(_, b)| p.len() > b.len()) {
                best = Some((k, p));
            }
        }
        let Some((k, path)) = best else {
            return Err("no moving joint".into());
        };
        if let Some(&off) = moving.iter().find(|m| !path.contains(m)) {
            return Err(format!(
                "the moving joints do not form one chain (joint '{}' is off the path to \
                 '{}'): name the tip link (--tip or robot.tip)",
                joints[off].name, joints[k].child
            ));
        }
        Ok(joints[k].child.clone())
    }

    /// The moving joints from the root to `tip`.
    fn chain_to(&self, tip: &str) -> std::result::Result<Vec<usize>, String> {
        let chain: Vec<usize> = self
            .path_to(tip)?
            .into_iter()
            .filter(|&k| self.joints[k].moving())
            .collect();
        if chain.is_empty() {
            return Err(format!(
                "no moving joint between '{}' and '{tip}'",
                self.root
            ));
        }
        Ok(chain)
    }

    /// Each link's body (None: the base) and its pose in that body's frame, walked from the
    /// root; and each body's frame in its parent body's.
    fn place(&self, chain: &[usize]) -> (Placed, Vec<Pose>) {
        let index_of: HashMap<usize, usize> =
            chain.iter().enumerate().map(|(i, &k)| (k, i)).collect();
        let mut placed = Placed::new();
        placed.insert(self.root.clone(), (None, Pose::IDENTITY));
        let mut placement = vec![Pose::IDENTITY; chain.len()];
        let mut stack = vec![self.root.clone()];
        while let Some(l) = stack.pop() {
            let (body, pose) = placed[&l];
            for (k, j) in self
                .joints
                .iter()
                .enumerate()
                .filter(|(_, j)| j.parent == l)
            {
                let entry = match index_of.get(&k) {
                    Some(&i) => {
                        placement[i] = pose.then(&j.origin);
                        (Some(i), Pose::IDENTITY)
                    }
                    // A fixed joint, or a moving one off the chain locked at q = 0.
                    None => (body, pose.then(&j.origin)),
                };
                placed.insert(j.child.clone(), entry);
                stack.push(j.child.clone());
            }
        }
        (placed, placement)
    }
}

/// `robot.armature` for `n` joints: none, one number for all, or one per joint.
fn armature(armature: &[f64], n: usize) -> Result<Vec<f64>> {
    match armature.len() {
        0 => Ok(vec![0.0; n]),
        1 => Ok(vec![armature[0]; n]),
        m if m == n => Ok(armature.to_vec()),
        m => Err(Error::config(format!(
            "robot.armature has {m} values for {n} joints: give one number or {n}"
        ))),
    }
}

/// The body joint `j` moves: its lumped links at `placement` in the parent body's frame.
fn body(
    j: &Joint,
    lump: &Lump,
    placement: &Pose,
    armature: f64,
    friction: bool,
) -> std::result::Result<Body, String> {
    let (mass, com, inertia) = lump.finish();
    if let Some(p) = inertia::immovable(mass, &com, &inertia) {
        return Err(format!(
            "joint '{}' moves link '{}' (with the links fixed to it), which {p}: give \
             it an <inertial> with a mass and an inertia",
            j.name, j.child
        ));
    }
    Ok(Body {
        joint: j.name.clone(),
        kind: if j.kind == "prismatic" {
            JointKind::Prismatic
        } else {
            JointKind::Revolute
        },
        axis: j.axis,
        rotation: placement.r,
        translation: placement.p,
        mass,
        com,
        inertia,
        armature,
        damping: if friction { j.damping } else { 0.0 },
        friction: if friction { j.friction } else { 0.0 },
        effort: j.effort,
        limits: if j.kind == "continuous" {
            None
        } else {
            j.limits
        },
    })
}
