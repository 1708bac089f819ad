//! A robot from its MuJoCo MJCF file: the serial chain from the world to a tip body as a
//! [`ChainModel`], read the way a URDF is ([`crate::model::urdf`]; both are assembled by
//! `model::links`), with its actuators, timestep and integrator.
//!
//! What is read (geoms, meshes, materials, sites, cameras, lights, keyframes, sensors and
//! contacts are ignored): `<include file>` (spliced in place, relative to the including file's
//! folder); `<compiler angle eulerseq autolimits>` (angles in degrees unless `angle="radian"`);
//! `<option gravity timestep integrator>` (gravity along −z); `<default>` classes (the top one
//! is `main`, nested ones inherit; an element's class is its `class`, else the nearest
//! `childclass` above it, else `main`) for `<joint>` and the actuators; `<worldbody>` with its
//! `<frame>`s and `<body>`s (pos, quat, euler, axisangle, xyaxes, zaxis), `<inertial>` (pos,
//! an orientation, mass, diaginertia or fullinertia), `<joint>` (hinge, slide; axis, pos, range,
//! armature, damping, frictionloss, actuatorfrcrange) and `<freejoint>`; `<actuator>`'s
//! `<general>`, `<motor>`, `<position>`, `<velocity>` on joints.
//!
//! A body's frame in the chain is its joint's: a joint at `pos` ≠ 0 moves the body's frame
//! there, its inertial and children shifted by −pos. Joint armature, damping and
//! frictionloss become the body's armature a, damping b and Coulomb friction f (MuJoCo
//! implements frictionloss as a constraint; here it is f sgn(q̇)). A joint's torque limit is
//! the smallest of |gear| × its actuators' force ranges and its own actuatorfrcrange (a range's
//! smaller bound in size, with a warning where it is not symmetric).
//!
//! Refused in one line naming the element: not XML, not `<mujoco>`, an unknown tip or class,
//! a free or ball joint or two joints in a body on the chain, a moving body (or one lumped into
//! it) without `<inertial>` but with geoms, a negative mass or inertia, an actuator on no joint
//! of the model or through a tendon, site or body, a `<tendon>` or `<equality>` touching the
//! chain, and joint stiffness, ref or a body's gravcomp on the chain (not modelled).

mod actuator;
mod bodies;
mod checks;
mod defaults;
mod orient;
mod xml;

use std::path::Path;

use nalgebra::Vector3;

use crate::error::{Error, Result};
use crate::model::chain::ChainModel;
use crate::model::links::{self, Elements, Joint, Pose, Words};
use crate::model::urdf::UrdfOptions;

pub use actuator::Actuator;
use bodies::{Context, JointType, MBody};
use defaults::Classes;
use orient::Angles;
use xml::El;

/// What the MJCF does not say, or what is taken over it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MjcfOptions {
    /// The body the chain ends at (None: the moving joints must form one chain).
    pub tip: Option<String>,
    /// g along −z [m/s²] (None: the model's `<option gravity>`).
    pub gravity: Option<f64>,
    /// Whether joint damping and frictionloss are part of the plant.
    pub friction: bool,
    /// The armature: empty for the model's, else one number for every joint or one per joint.
    pub armature: Vec<f64>,
    /// A point mass at the origin of the tip body's joint frame \[kg\].
    pub payload: f64,
}

/// What an MJCF file holds for a chain robot.
#[derive(Clone, Debug)]
pub struct MjcfRobot {
    /// The chain.
    pub model: ChainModel,
    /// `<option timestep>` \[s\] (0.002 where absent).
    pub timestep: f64,
    /// `<option integrator>` as written (`Euler` where absent).
    pub integrator: String,
    /// The actuator on each chain joint, base to tip (None: the joint has none).
    pub actuators: Vec<Option<Actuator>>,
    /// What was accepted but odd, one line each (also in `model.warnings`).
    pub warnings: Vec<String>,
}

/// Reads `path` (see the module's documentation); includes are taken from its folder.
pub fn load(path: &Path, options: &MjcfOptions) -> Result<MjcfRobot> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        action: "cannot read the MJCF",
        path: path.to_path_buf(),
        source,
    })?;
    let dir = path.parent().unwrap_or(Path::new(""));
    parse(&text, &path.display().to_string(), dir, options)
}

/// The compiler's settings and the options.
struct Settings {
    angles: Angles,
    autolimits: bool,
    gravity: f64,
    timestep: f64,
    integrator: String,
}

fn settings(root: &El) -> std::result::Result<Settings, String> {
    let mut s = Settings {
        angles: Angles::default(),
        autolimits: true,
        gravity: 9.81,
        timestep: 0.002,
        integrator: "Euler".into(),
    };
    for c in root.all("compiler") {
        match c.attr("angle").map(str::trim) {
            None => {}
            Some("degree") => s.angles.scale = std::f64::consts::PI / 180.0,
            Some("radian") => s.angles.scale = 1.0,
            Some(a) => return Err(format!("<compiler>: angle '{a}' is not degree or radian")),
        }
        if let Some(seq) = c.attr("eulerseq") {
            let chars: Vec<char> = seq.trim().chars().collect();
            s.angles.eulerseq = match chars.as_slice() {
                [a, b, c] if chars.iter().all(|c| "xyzXYZ".contains(*c)) => [*a, *b, *c],
                _ => {
                    return Err(format!(
                        "<compiler>: eulerseq '{seq}' is not three of x, y, z, X, Y, Z"
                    ))
                }
            };
        }
        if let Some(a) = c.attr("autolimits") {
            s.autolimits = xml::boolean(a, "<compiler> autolimits")?;
        }
        if c.attr("inertiafromgeom").map(str::trim) == Some("true") {
            return Err(
                "<compiler inertiafromgeom=\"true\">: MuJoCo would take every body's \
                        inertia from its geoms, which are not read"
                    .into(),
            );
        }
    }
    for o in root.all("option") {
        if let Some(g) = o.attr("gravity") {
            let [x, y, z] = xml::exactly::<3>(g, "<option> gravity")?;
            if x != 0.0 || y != 0.0 || z > 0.0 {
                return Err(format!(
                    "<option> gravity '{g}': only gravity along -z is modelled"
                ));
            }
            s.gravity = -z;
        }
        if let Some(t) = o.attr("timestep") {
            s.timestep = xml::number(t, "<option> timestep")?;
            if s.timestep <= 0.0 {
                return Err(format!("<option> timestep {t} must be > 0"));
            }
        }
        if let Some(i) = o.attr("integrator") {
            s.integrator = i.trim().to_string();
        }
    }
    Ok(s)
}

/// Parses MJCF text; `source` names it in errors, includes are taken from `base_dir`.
pub fn parse(
    text: &str,
    source: &str,
    base_dir: &Path,
    options: &MjcfOptions,
) -> Result<MjcfRobot> {
    let err = |m: String| Error::input(format!("{source}: {m}"));
    let root = xml::document(text, source, base_dir).map_err(&err)?;
    let s = settings(&root).map_err(&err)?;
    let classes = Classes::read(&root).map_err(&err)?;
    let cx = Context {
        classes: &classes,
        angles: s.angles.clone(),
        autolimits: s.autolimits,
    };
    let world = root
        .all("worldbody")
        .next()
        .ok_or_else(|| err("no <worldbody>".into()))?;
    let bodies = bodies::bodies(world, &cx).map_err(&err)?;
    let actuators = checks::actuators(&root, &classes, &bodies, s.autolimits).map_err(&err)?;
    let elements = elements(&bodies).map_err(&err)?;
    let words = Words {
        file: "MJCF",
        link: "body",
    };
    let placement = links::place(&elements, options.tip.as_ref(), words).map_err(&err)?;
    let chain = checks::Chain::of(&bodies, &placement, &elements).map_err(&err)?;
    chain.check(&bodies, &root).map_err(&err)?;
    let tip = placement.tip.clone();
    drop(placement);
    let mut warnings = Vec::new();
    let mut elements = elements;
    let mut on_joints = Vec::new();
    for (i, &b) in chain.moving.iter().enumerate() {
        let j = &bodies[b].joints[0];
        let acts: Vec<&Actuator> = actuators.iter().filter(|a| a.joint == j.name).collect();
        let (effort, w) = checks::effort(j, &acts);
        warnings.extend(w.into_iter().map(|w| format!("{source}: {w}")));
        elements.joints[chain.joints[i]].effort = effort;
        if acts.len() > 1 {
            warnings.push(format!(
                "{source}: joint '{}' has {} actuators; the first, '{}', is reported",
                j.name,
                acts.len(),
                acts[0].name
            ));
        }
        on_joints.push(acts.first().map(|a| (*a).clone()));
    }
    let chain_options = UrdfOptions {
        tip: Some(tip),
        gravity: options.gravity.unwrap_or(s.gravity),
        friction: options.friction,
        armature: options.armature.clone(),
        payload: options.payload,
    };
    let name = root.attr("model").unwrap_or("mujoco").to_string();
    let mut model = links::assemble(name, &elements, &chain_options, words, source)?;
    model.warnings.extend(warnings);
    Ok(MjcfRobot {
        warnings: model.warnings.clone(),
        model,
        timestep: s.timestep,
        integrator: s.integrator,
        actuators: on_joints,
    })
}

/// The bodies as links and joints: a body with one hinge or slide joint hangs from its parent
/// on a revolute or prismatic joint whose frame is the body's moved to the joint's pos; any
/// with no joint or a free or ball joint on a fixed one, which [`checks`] refuses on the chain;
/// one with several joints on the first (refused on the chain too).
fn elements(bodies: &[MBody]) -> std::result::Result<Elements, String> {
    let shift = |b: &MBody| match b.joints.as_slice() {
        [j] if matches!(j.kind, JointType::Hinge | JointType::Slide) => j.pos,
        _ => Vector3::zeros(),
    };
    let mut names: Vec<String> = Vec::with_capacity(bodies.len());
    let mut inertials = std::collections::HashMap::new();
    let mut joints = Vec::new();
    for (i, b) in bodies.iter().enumerate() {
        if names.contains(&b.name) {
            return Err(format!("two bodies are named '{}'", b.name));
        }
        names.push(b.name.clone());
        let own = shift(b);
        if let Some(inertial) = &b.inertial {
            inertials.insert(
                b.name.clone(),
                links::Inertial {
                    com: inertial.com - own,
                    ..*inertial
                },
            );
        }
        if i == 0 {
            continue;
        }
        let parent = &bodies[b.parent];
        let back = Pose {
            r: nalgebra::Matrix3::identity(),
            p: -shift(parent),
        };
        let to_joint = Pose {
            r: nalgebra::Matrix3::identity(),
            p: own,
        };
        let (kind, axis, j) = match b.joints.as_slice() {
            [j] if j.kind == JointType::Hinge => ("revolute", j.axis, Some(j)),
            [j] if j.kind == JointType::Slide => ("prismatic", j.axis, Some(j)),
            // Two or more joints move the body: a moving joint, so that a tip past it finds
            // it on the chain (where checks refuses it); off the chain it is locked anyway.
            [j, _, ..] => ("revolute", j.axis, Some(j)),
            _ => ("fixed", Vector3::x(), None),
        };
        joints.push(Joint {
            name: j.map_or_else(|| format!("{}:fixed", b.name), |j| j.name.clone()),
            kind: kind.to_string(),
            parent: parent.name.clone(),
            child: b.name.clone(),
            origin: back.then(&b.pose).then(&to_joint),
            axis,
            effort: None,
            limits: j.and_then(|j| j.range),
            damping: j.map_or(0.0, |j| j.damping),
            friction: j.map_or(0.0, |j| j.frictionloss),
            armature: j.map_or(0.0, |j| j.armature),
        });
    }
    Ok(Elements {
        links: names,
        inertials,
        joints,
    })
}
