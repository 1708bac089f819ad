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

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::error::{Error, Result};
use crate::model::chain::{Body, ChainModel, JointKind};
use crate::model::inertia;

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

/// A rigid transform: a frame's orientation and origin in its parent's frame.
#[derive(Clone, Copy, Debug)]
struct Pose {
    r: Matrix3<f64>,
    p: Vector3<f64>,
}

impl Pose {
    const IDENTITY: Pose = Pose {
        r: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        p: Vector3::new(0.0, 0.0, 0.0),
    };
    fn then(&self, o: &Pose) -> Pose {
        Pose {
            r: self.r * o.r,
            p: self.r * o.p + self.p,
        }
    }
}

/// R = Rz(yaw) Ry(pitch) Rx(roll), URDF's fixed-axis roll-pitch-yaw.
fn rpy(v: [f64; 3]) -> Matrix3<f64> {
    let [r, p, y] = v;
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sy, cy) = y.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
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

struct Inertial {
    mass: f64,
    /// The centre of mass and the inertia about it, in the link frame (R I Rᵀ).
    com: Vector3<f64>,
    inertia: Matrix3<f64>,
}

struct Joint {
    name: String,
    kind: String,
    parent: String,
    child: String,
    origin: Pose,
    axis: Vector3<f64>,
    effort: Option<f64>,
    limits: Option<(f64, f64)>,
    damping: f64,
    friction: f64,
}

impl Joint {
    fn moving(&self) -> bool {
        self.kind != "fixed"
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
    let mut links: Vec<String> = Vec::new();
    let mut inertials: HashMap<String, Inertial> = HashMap::new();
    let mut joints: Vec<Joint> = Vec::new();
    for node in robot.children().filter(|n| n.is_element()) {
        match node.tag_name().name() {
            "link" => {
                let link = attr(&node, "name", "link").map_err(&err)?.to_string();
                if links.contains(&link) {
                    return Err(err(format!("link '{link}' is defined twice")));
                }
                if let Some(i) = child(&node, "inertial") {
                    inertials.insert(link.clone(), inertial(&i, &link).map_err(&err)?);
                }
                links.push(link);
            }
            "joint" => joints.push(joint(&node).map_err(&err)?),
            _ => {}
        }
    }
    if links.is_empty() {
        return Err(err("no <link>".into()));
    }
    // The tree: each link's joint from its parent.
    let mut parent_joint: HashMap<&str, usize> = HashMap::new();
    for (k, j) in joints.iter().enumerate() {
        for l in [&j.parent, &j.child] {
            if !links.contains(l) {
                return Err(err(format!(
                    "joint '{}' names link '{l}', which is not defined",
                    j.name
                )));
            }
        }
        if parent_joint.insert(j.child.as_str(), k).is_some() {
            return Err(err(format!(
                "link '{}' is the child of two joints",
                j.child
            )));
        }
    }
    let roots: Vec<&String> = links
        .iter()
        .filter(|l| !parent_joint.contains_key(l.as_str()))
        .collect();
    let root = match roots.as_slice() {
        [r] => (*r).clone(),
        [] => return Err(err("the joints form a loop: no root link".into())),
        _ => {
            return Err(err(format!(
                "{} root links ({}): a robot is one tree",
                roots.len(),
                roots
                    .iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )))
        }
    };
    // The path of joints from the root to a link.
    let path_to = |link: &str| -> Result<Vec<usize>> {
        let mut path = Vec::new();
        let mut l = link;
        while let Some(&k) = parent_joint.get(l) {
            if path.len() > joints.len() {
                return Err(err("the joints form a loop".into()));
            }
            path.push(k);
            l = joints[k].parent.as_str();
        }
        path.reverse();
        Ok(path)
    };
    let tip = match &options.tip {
        Some(t) => {
            if !links.contains(t) {
                return Err(err(format!("the tip link '{t}' is not in the URDF")));
            }
            t.clone()
        }
        None => {
            // The deepest moving joint's child, if every moving joint is on its path.
            let moving: Vec<usize> = (0..joints.len()).filter(|&k| joints[k].moving()).collect();
            let mut best: Option<(usize, Vec<usize>)> = None;
            for &k in &moving {
                let p = path_to(&joints[k].child)?;
                if best.as_ref().is_none_or(|(_, b)| p.len() > b.len()) {
                    best = Some((k, p));
                }
            }
            let Some((k, path)) = best else {
                return Err(err("no moving joint".into()));
            };
            if let Some(&off) = moving.iter().find(|m| !path.contains(m)) {
                return Err(err(format!(
                    "the moving joints do not form one chain (joint '{}' is off the path to \
                     '{}'): name the tip link (--tip or robot.tip)",
                    joints[off].name, joints[k].child
                )));
            }
            joints[k].child.clone()
        }
    };
    let chain_path = path_to(&tip)?;
    let chain: Vec<usize> = chain_path
        .iter()
        .copied()
        .filter(|&k| joints[k].moving())
        .collect();
    if chain.is_empty() {
        return Err(err(format!("no moving joint between '{root}' and '{tip}'")));
    }
    let index_of: HashMap<usize, usize> = chain.iter().enumerate().map(|(i, &k)| (k, i)).collect();

    // Each link's body (None: the base) and its pose in that body's frame, walked from the root.
    let mut placed: HashMap<String, (Option<usize>, Pose)> = HashMap::new();
    placed.insert(root.clone(), (None, Pose::IDENTITY));
    let mut placement = vec![Pose::IDENTITY; chain.len()];
    let mut stack = vec![root.clone()];
    while let Some(l) = stack.pop() {
        let (body, pose) = placed[&l];
        for (k, j) in joints.iter().enumerate().filter(|(_, j)| j.parent == l) {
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
    let n = chain.len();
    let armature = match options.armature.len() {
        0 => vec![0.0; n],
        1 => vec![options.armature[0]; n],
        m if m == n => options.armature.clone(),
        m => {
            return Err(Error::config(format!(
                "robot.armature has {m} values for {n} joints: give one number or {n}"
            )))
        }
    };
    let bodies = chain
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            let j = &joints[k];
            let (mass, com, inertia) = lumps[i].finish();
            if let Some(p) = inertia::immovable(mass, &com, &inertia) {
                return Err(err(format!(
                    "joint '{}' moves link '{}' (with the links fixed to it), which {p}: give \
                     it an <inertial> with a mass and an inertia",
                    j.name, j.child
                )));
            }
            Ok(Body {
                joint: j.name.clone(),
                kind: if j.kind == "prismatic" {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                },
                axis: j.axis,
                rotation: placement[i].r,
                translation: placement[i].p,
                mass,
                com,
                inertia,
                armature: armature[i],
                damping: if options.friction { j.damping } else { 0.0 },
                friction: if options.friction { j.friction } else { 0.0 },
                effort: j.effort,
                limits: if j.kind == "continuous" {
                    None
                } else {
                    j.limits
                },
            })
        })
        .collect::<Result<Vec<Body>>>()?;
    let model = ChainModel {
        name,
        root,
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

fn attr<'a>(
    n: &roxmltree::Node<'a, '_>,
    key: &str,
    what: &str,
) -> std::result::Result<&'a str, String> {
    n.attribute(key)
        .ok_or_else(|| format!("a <{what}> without {key}=\"...\""))
}

fn child<'a, 'b>(n: &roxmltree::Node<'a, 'b>, tag: &str) -> Option<roxmltree::Node<'a, 'b>> {
    n.children().find(|c| c.has_tag_name(tag))
}

fn number(s: &str, what: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("{what}: '{s}' is not a finite number")),
    }
}

fn triple(s: &str, what: &str) -> std::result::Result<[f64; 3], String> {
    let v: Vec<&str> = s.split_whitespace().collect();
    if v.len() != 3 {
        return Err(format!("{what}: '{s}' is not three numbers"));
    }
    Ok([
        number(v[0], what)?,
        number(v[1], what)?,
        number(v[2], what)?,
    ])
}

fn optional(
    n: &roxmltree::Node,
    key: &str,
    what: &str,
) -> std::result::Result<Option<f64>, String> {
    n.attribute(key).map(|s| number(s, what)).transpose()
}

/// `<origin xyz rpy>` (identity when absent).
fn origin(n: &roxmltree::Node, what: &str) -> std::result::Result<Pose, String> {
    let Some(o) = child(n, "origin") else {
        return Ok(Pose::IDENTITY);
    };
    let xyz = o
        .attribute("xyz")
        .map(|s| triple(s, &format!("{what} origin xyz")))
        .transpose()?
        .unwrap_or([0.0; 3]);
    let angles = o
        .attribute("rpy")
        .map(|s| triple(s, &format!("{what} origin rpy")))
        .transpose()?
        .unwrap_or([0.0; 3]);
    Ok(Pose {
        r: rpy(angles),
        p: Vector3::from(xyz),
    })
}

fn inertial(n: &roxmltree::Node, link: &str) -> std::result::Result<Inertial, String> {
    let what = format!("link '{link}'");
    let pose = origin(n, &what)?;
    let mass = match child(n, "mass") {
        Some(m) => number(attr(&m, "value", "mass")?, &format!("{what} mass"))?,
        None => 0.0,
    };
    if mass < 0.0 {
        return Err(format!("{what}: mass {mass} < 0"));
    }
    let i = match child(n, "inertia") {
        Some(i) => {
            let g = |k: &str| -> std::result::Result<f64, String> {
                Ok(optional(&i, k, &format!("{what} inertia {k}"))?.unwrap_or(0.0))
            };
            let (xx, xy, xz, yy, yz, zz) = (
                g("ixx")?,
                g("ixy")?,
                g("ixz")?,
                g("iyy")?,
                g("iyz")?,
                g("izz")?,
            );
            Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
        }
        None => Matrix3::zeros(),
    };
    if let Some(p) = inertia::negative(&i) {
        return Err(format!("{what}: {p}"));
    }
    Ok(Inertial {
        mass,
        com: pose.p,
        inertia: pose.r * i * pose.r.transpose(),
    })
}

fn joint(n: &roxmltree::Node) -> std::result::Result<Joint, String> {
    let name = attr(n, "name", "joint")?.to_string();
    let what = format!("joint '{name}'");
    let kind = attr(n, "type", "joint")?.to_string();
    if !matches!(
        kind.as_str(),
        "revolute" | "continuous" | "prismatic" | "fixed"
    ) {
        return Err(format!(
            "{what}: type '{kind}' is not supported (revolute, continuous, prismatic, fixed)"
        ));
    }
    let link_of = |tag: &str| -> std::result::Result<String, String> {
        let c = child(n, tag).ok_or_else(|| format!("{what}: no <{tag}>"))?;
        Ok(attr(&c, "link", tag)?.to_string())
    };
    let axis = match child(n, "axis").and_then(|a| a.attribute("xyz")) {
        Some(s) => Vector3::from(triple(s, &format!("{what} axis"))?),
        None => Vector3::new(1.0, 0.0, 0.0),
    };
    let norm = axis.norm();
    if kind != "fixed" && (norm.is_nan() || norm <= 1e-9) {
        return Err(format!("{what}: the axis is zero"));
    }
    let (effort, limits) = match child(n, "limit") {
        Some(l) => {
            let lower = optional(&l, "lower", &format!("{what} limit lower"))?;
            let upper = optional(&l, "upper", &format!("{what} limit upper"))?;
            let limits = match (lower, upper) {
                (None, None) => None,
                (lo, hi) => Some((lo.unwrap_or(0.0), hi.unwrap_or(0.0))),
            };
            if let Some((lo, hi)) = limits.filter(|_| kind != "continuous" && kind != "fixed") {
                if lo > hi {
                    return Err(format!(
                        "{what}: the lower limit {lo} is above the upper limit {hi} (an absent \
                         one is 0)"
                    ));
                }
            }
            let effort = optional(&l, "effort", &format!("{what} limit effort"))?;
            if effort.is_some_and(|e| e < 0.0) {
                return Err(format!("{what}: effort < 0"));
            }
            (effort, limits)
        }
        None => (None, None),
    };
    let (damping, friction) = match child(n, "dynamics") {
        Some(d) => (
            optional(&d, "damping", &format!("{what} damping"))?.unwrap_or(0.0),
            optional(&d, "friction", &format!("{what} friction"))?.unwrap_or(0.0),
        ),
        None => (0.0, 0.0),
    };
    Ok(Joint {
        origin: origin(n, &what)?,
        parent: link_of("parent")?,
        child: link_of("child")?,
        name,
        kind,
        axis: if norm > 0.0 { axis / norm } else { axis },
        effort,
        limits,
        damping,
        friction,
    })
}
