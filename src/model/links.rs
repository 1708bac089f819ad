//! A robot as links and joints, what a URDF file says and an MJCF file is converted to
//! ([`crate::model::urdf`], [`crate::model::mjcf`]): the tree of links, the chain from the root
//! to a tip, and the links off it lumped into the bodies they hang from.
//!
//! The chain runs from the root link (the one link no joint has as child; the fixed base, at
//! the origin) to the tip: `tip`, or, when none is given, the child of the last moving joint if
//! the moving joints form one chain. A link on a fixed joint is lumped into the body it hangs
//! from, with the joint's transform; so is every link behind a moving joint off the chain (a
//! gripper's fingers), locked at q = 0. Links before the first moving joint are the base.
//! `payload` is a point mass at the origin of the tip link's frame.

use std::collections::HashMap;

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};
use crate::model::chain::{Body, ChainModel, JointKind};
use crate::model::inertia;

/// What the file does not say (a URDF) or what is taken over it: the tip, gravity, whether
/// damping and friction count, the armature and a payload (`model::urdf` names it so).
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

/// How errors name a file's parts: URDF's links, MJCF's bodies.
#[derive(Clone, Copy, Debug)]
pub struct Words {
    /// The format, as "not in the URDF".
    pub file: &'static str,
    /// What a joint moves: "link" or "body".
    pub link: &'static str,
}

/// A rigid transform: a frame's orientation and origin in its parent's frame.
#[derive(Clone, Copy, Debug)]
pub struct Pose {
    pub r: Matrix3<f64>,
    pub p: Vector3<f64>,
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        r: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        p: Vector3::new(0.0, 0.0, 0.0),
    };
    pub fn then(&self, o: &Pose) -> Pose {
        Pose {
            r: self.r * o.r,
            p: self.r * o.p + self.p,
        }
    }
}

/// A link's inertial.
#[derive(Clone, Copy, Debug)]
pub struct Inertial {
    pub mass: f64,
    /// The centre of mass and the inertia about it, in the link frame (R I Rᵀ).
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

/// A joint between two links; `kind` is URDF's type (`revolute`, `continuous`,
/// `prismatic`, `fixed`).
pub struct Joint {
    pub name: String,
    pub kind: String,
    pub parent: String,
    pub child: String,
    pub origin: Pose,
    pub axis: Vector3<f64>,
    pub effort: Option<f64>,
    pub limits: Option<(f64, f64)>,
    pub damping: f64,
    pub friction: f64,
    /// The armature (0 in a URDF, which has none).
    pub armature: f64,
}

impl Joint {
    pub fn moving(&self) -> bool {
        self.kind != "fixed"
    }
}

/// A robot as links: its links in the order of the file, the inertials of those that
/// have one, and its `<joint>`s.
pub struct Elements {
    pub links: Vec<String>,
    pub inertials: HashMap<String, Inertial>,
    pub joints: Vec<Joint>,
}

/// Mass, first moment Σ m c and inertia about the frame's origin, in one frame: rigid bodies
/// add up in these.
#[derive(Clone, Copy, Debug)]
pub struct Lump {
    /// The mass \[kg\].
    pub mass: f64,
    /// Σ m c [kg m].
    pub moment: Vector3<f64>,
    /// The inertia about the frame's origin [kg m²].
    pub inertia_o: Matrix3<f64>,
}

impl Lump {
    /// Nothing.
    pub const ZERO: Lump = Lump {
        mass: 0.0,
        moment: Vector3::new(0.0, 0.0, 0.0),
        inertia_o: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };
    /// Adds mass m with centre c and inertia `ic` about c (both in this frame).
    pub fn add(&mut self, m: f64, c: Vector3<f64>, ic: Matrix3<f64>) {
        self.mass += m;
        self.moment += m * c;
        self.inertia_o += ic + m * (Matrix3::identity() * c.norm_squared() - c * c.transpose());
    }
    /// (mass, centre of mass, inertia about it).
    pub fn finish(&self) -> (f64, Vector3<f64>, Matrix3<f64>) {
        if self.mass == 0.0 {
            return (0.0, Vector3::zeros(), self.inertia_o);
        }
        let c = self.moment / self.mass;
        let ic = self.inertia_o
            - self.mass * (Matrix3::identity() * c.norm_squared() - c * c.transpose());
        (self.mass, c, ic)
    }
}

/// Where the links go: the tip, the chain's joints, each link's body and pose there, and
/// each body's frame in its parent body's.
pub struct Placement<'a> {
    tree: Tree<'a>,
    /// The tip link.
    pub tip: String,
    /// The moving joints from the root to the tip (indices into the joints).
    pub chain: Vec<usize>,
    /// Each link's body (None: the base) and its pose in that body's frame.
    pub placed: Placed,
    placement: Vec<Pose>,
}

/// The placement of `elements`' links with the chain ending at `tip` (None: the moving
/// joints must form one chain); errors are one line without the file's name.
pub fn place<'a>(
    elements: &'a Elements,
    tip: Option<&String>,
    words: Words,
) -> std::result::Result<Placement<'a>, String> {
    let tree = Tree::new(&elements.links, &elements.joints)?;
    let tip = tree.tip(tip, &elements.links, words)?;
    let chain = tree.chain_to(&tip)?;
    let (placed, placement) = tree.place(&chain);
    Ok(Placement {
        tree,
        tip,
        chain,
        placed,
        placement,
    })
}

/// The chain of `links` (see the module's documentation); `name` is the robot's, `source`
/// names the file in errors and warnings.
pub fn assemble(
    name: String,
    elements: &Elements,
    options: &UrdfOptions,
    words: Words,
    source: &str,
) -> Result<ChainModel> {
    let err = |m: String| Error::input(format!("{source}: {m}"));
    let Elements {
        links,
        inertials,
        joints,
    } = elements;
    let Placement {
        tree,
        tip,
        chain,
        placed,
        placement,
    } = place(elements, options.tip.as_ref(), words).map_err(&err)?;
    let mut lumps = vec![Lump::ZERO; chain.len()];
    let mut warnings = Vec::new();
    for l in links {
        if let (Some((Some(b), pose)), Some(i)) = (placed.get(l), inertials.get(l)) {
            if let Some(w) = inertia::breaks_triangle(&i.inertia) {
                warnings.push(format!("{source}: {} '{l}': {w}", words.link));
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
        let b =
            tip_body.ok_or_else(|| err(format!("the tip {} '{tip}' does not move", words.link)))?;
        lumps[b].add(options.payload, tip_pose.p, Matrix3::zeros());
    }
    let own: Vec<f64> = chain.iter().map(|&k| joints[k].armature).collect();
    let armature = armature(&options.armature, &own)?;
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
                words,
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
pub type Placed = HashMap<String, (Option<usize>, Pose)>;

/// The links' tree: each link's joint from its parent, and the root link.
pub(crate) struct Tree<'a> {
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
    fn tip(
        &self,
        tip: Option<&String>,
        links: &[String],
        words: Words,
    ) -> std::result::Result<String, String> {
        if let Some(t) = tip {
            if !links.contains(t) {
                return Err(format!(
                    "the tip {} '{t}' is not in the {}",
                    words.link, words.file
                ));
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
                 '{}'): name the tip {} (--tip or robot.tip)",
                joints[off].name, joints[k].child, words.link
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

/// `robot.armature` for joints whose own armatures are `own`: none (their own), one number
/// for all, or one per joint.
fn armature(armature: &[f64], own: &[f64]) -> Result<Vec<f64>> {
    let n = own.len();
    match armature.len() {
        0 => Ok(own.to_vec()),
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
    words: Words,
) -> std::result::Result<Body, String> {
    let (mass, com, inertia) = lump.finish();
    if let Some(p) = inertia::immovable(mass, &com, &inertia) {
        return Err(format!(
            "joint '{}' moves {l} '{}' (with the {l}s fixed to it), which {p}: give \
             it an <inertial> with a mass and an inertia",
            j.name,
            j.child,
            l = words.link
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
