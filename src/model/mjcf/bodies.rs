//! The `<worldbody>` tree as plain data: each `<body>`'s pose in its parent body's frame (the
//! `<frame>`s between them composed in), its `<inertial>`, its joints with their classes
//! resolved, whether it has geoms, its sites.

use nalgebra::{Matrix3, Vector3};

use super::defaults::{Classes, MAIN};
use super::orient::{orientation, Angles};
use super::xml::{exactly, number, tristate, El};
use crate::model::inertia;
use crate::model::links::{Inertial, Pose};

/// How a joint moves its body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum JointType {
    Hinge,
    Slide,
    Ball,
    Free,
}

/// One `<joint>` (or `<freejoint>`), its class applied.
#[derive(Clone, Debug)]
pub(super) struct MJoint {
    pub(super) name: String,
    pub(super) kind: JointType,
    /// The unit axis in the body's frame.
    pub(super) axis: Vector3<f64>,
    /// Where the joint is in the body's frame.
    pub(super) pos: Vector3<f64>,
    /// The position limits in force (radians for a hinge).
    pub(super) range: Option<(f64, f64)>,
    pub(super) armature: f64,
    pub(super) damping: f64,
    pub(super) frictionloss: f64,
    pub(super) stiffness: f64,
    pub(super) reference: f64,
    /// The range of the actuators' summed force at the joint, if limited.
    pub(super) actuatorfrcrange: Option<(f64, f64)>,
}

/// One `<body>` (index 0: the world).
#[derive(Clone, Debug)]
pub(super) struct MBody {
    pub(super) name: String,
    /// Its parent body (the world's is itself).
    pub(super) parent: usize,
    /// Its frame in the parent body's frame.
    pub(super) pose: Pose,
    pub(super) inertial: Option<Inertial>,
    pub(super) joints: Vec<MJoint>,
    pub(super) has_geom: bool,
    pub(super) sites: Vec<String>,
    pub(super) gravcomp: f64,
}

/// What the reader of the bodies needs from the compiler and the defaults.
pub(super) struct Context<'a> {
    pub(super) classes: &'a Classes,
    pub(super) angles: Angles,
    pub(super) autolimits: bool,
}

/// The bodies of `worldbody`, the world first.
pub(super) fn bodies(worldbody: &El, cx: &Context) -> Result<Vec<MBody>, String> {
    let mut out = vec![MBody {
        name: "world".into(),
        parent: 0,
        pose: Pose::IDENTITY,
        inertial: None,
        joints: Vec::new(),
        has_geom: false,
        sites: Vec::new(),
        gravcomp: 0.0,
    }];
    walk(worldbody, 0, Pose::IDENTITY, MAIN, cx, &mut out)?;
    Ok(out)
}

/// `<pos quat ...>` of a body, frame or inertial.
fn pose_of(el: &El, angles: &Angles, extra: Option<&str>) -> Result<Pose, String> {
    let p = match el.attr("pos") {
        Some(t) => Vector3::from(exactly::<3>(t, &format!("{} pos", el.what()))?),
        None => Vector3::zeros(),
    };
    Ok(Pose {
        r: orientation(el, angles, extra)?,
        p,
    })
}

/// The children of `el` (the world, a body or a frame at `frame` in body `parent`'s frame).
fn walk(
    el: &El,
    parent: usize,
    frame: Pose,
    childclass: &str,
    cx: &Context,
    out: &mut Vec<MBody>,
) -> Result<(), String> {
    for c in &el.children {
        match c.tag.as_str() {
            "geom" => out[parent].has_geom = true,
            "site" => {
                let name = c.attr("name").unwrap_or_default().to_string();
                out[parent].sites.push(name);
            }
            "frame" => {
                let pose = frame.then(&pose_of(c, &cx.angles, None)?);
                let class = c.attr("childclass").unwrap_or(childclass);
                cx.classes.get(class, &c.what())?;
                walk(c, parent, pose, class, cx, out)?;
            }
            "body" => {
                let class = c.attr("childclass").unwrap_or(childclass);
                cx.classes.get(class, &c.what())?;
                let index = out.len();
                let body = body(c, index, parent, frame, class, cx)?;
                out.push(body);
                walk(c, index, Pose::IDENTITY, class, cx, out)?;
            }
            _ => {}
        }
    }
    Ok(())
}

/// The body `el`, the `index`th, in `parent` at `frame`; its elements' class is `class`
/// unless they name their own.
fn body(
    el: &El,
    index: usize,
    parent: usize,
    frame: Pose,
    class: &str,
    cx: &Context,
) -> Result<MBody, String> {
    let name = el
        .attr("name")
        .map_or_else(|| format!("body{index}"), str::to_string);
    let what = format!("<body name=\"{name}\">");
    let pose = frame.then(&pose_of(el, &cx.angles, None).map_err(|e| format!("{what}: {e}"))?);
    let mut joints = Vec::new();
    for c in &el.children {
        match c.tag.as_str() {
            "joint" => joints.push(joint(c, &name, joints.len(), class, cx)?),
            "freejoint" => joints.push(MJoint {
                name: c
                    .attr("name")
                    .map_or_else(|| format!("{name}:free"), str::to_string),
                kind: JointType::Free,
                axis: Vector3::z(),
                pos: Vector3::zeros(),
                range: None,
                armature: 0.0,
                damping: 0.0,
                frictionloss: 0.0,
                stiffness: 0.0,
                reference: 0.0,
                actuatorfrcrange: None,
            }),
            _ => {}
        }
    }
    let inertials: Vec<&El> = el.all("inertial").collect();
    if inertials.len() > 1 {
        return Err(format!("{what}: two <inertial>s"));
    }
    let inertial = inertials
        .first()
        .map(|i| inertial(i, cx))
        .transpose()
        .map_err(|e| format!("{what}: {e}"))?;
    let gravcomp = match el.attr("gravcomp") {
        Some(t) => number(t, &format!("{what} gravcomp"))?,
        None => 0.0,
    };
    Ok(MBody {
        name,
        parent,
        pose,
        inertial,
        joints,
        has_geom: false,
        sites: Vec::new(),
        gravcomp,
    })
}

/// `<inertial pos mass diaginertia|fullinertia>` with an orientation of the diagonal's axes.
fn inertial(el: &El, cx: &Context) -> Result<Inertial, String> {
    let pose = pose_of(el, &cx.angles, Some("fullinertia"))?;
    let mass = number(
        el.attr("mass")
            .ok_or("an <inertial> without mass=\"...\"")?,
        "<inertial> mass",
    )?;
    if mass < 0.0 {
        return Err(format!("<inertial>: mass {mass} < 0"));
    }
    let i = match (el.attr("diaginertia"), el.attr("fullinertia")) {
        (Some(d), None) => {
            let [a, b, c] = exactly::<3>(d, "<inertial> diaginertia")?;
            pose.r * Matrix3::from_diagonal(&Vector3::new(a, b, c)) * pose.r.transpose()
        }
        (None, Some(f)) => {
            let [xx, yy, zz, xy, xz, yz] = exactly::<6>(f, "<inertial> fullinertia")?;
            Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz)
        }
        (Some(_), Some(_)) => {
            return Err("<inertial>: diaginertia and fullinertia, not both".into())
        }
        (None, None) => return Err("<inertial>: no diaginertia or fullinertia".into()),
    };
    if let Some(p) = inertia::negative(&i) {
        return Err(format!("<inertial>: {p}"));
    }
    Ok(Inertial {
        mass,
        com: pose.p,
        inertia: i,
    })
}

/// A `<joint>` of body `body` (its `k`th), its class's attributes under its own.
fn joint(el: &El, body: &str, k: usize, class: &str, cx: &Context) -> Result<MJoint, String> {
    let name = el
        .attr("name")
        .map_or_else(|| format!("{body}:joint{k}"), str::to_string);
    let what = format!("<joint name=\"{name}\">");
    let class = el.attr("class").unwrap_or(class);
    let defaults = &cx.classes.get(class, &what)?.joint;
    let attr = |key: &str| el.attr(key).or(defaults.get(key).map(String::as_str));
    let at = |key: &str| format!("{what} {key}");
    let scalar =
        |key: &str| -> Result<f64, String> { attr(key).map_or(Ok(0.0), |t| number(t, &at(key))) };
    let pair = |key: &str| -> Result<(f64, f64), String> {
        attr(key).map_or(Ok((0.0, 0.0)), |t| {
            exactly::<2>(t, &at(key)).map(|[a, b]| (a, b))
        })
    };
    let kind = match attr("type").map(str::trim).unwrap_or("hinge") {
        "hinge" => JointType::Hinge,
        "slide" => JointType::Slide,
        "ball" => JointType::Ball,
        "free" => JointType::Free,
        t => {
            return Err(format!(
                "{what}: type '{t}' is not hinge, slide, ball or free"
            ))
        }
    };
    let axis = match attr("axis") {
        Some(t) => Vector3::from(exactly::<3>(t, &at("axis"))?),
        None => Vector3::z(),
    };
    let norm = axis.norm();
    if norm.is_nan() || norm < 1e-12 {
        return Err(format!("{what}: the axis is zero"));
    }
    let angle = if kind == JointType::Hinge {
        cx.angles.scale
    } else {
        1.0
    };
    let (lo, hi) = pair("range")?;
    let range = super::actuator::limited(
        tristate(attr("limited"), &at("limited"))?,
        (lo, hi),
        cx.autolimits,
        &what,
        "",
    )?
    .map(|(lo, hi)| (lo * angle, hi * angle));
    let actuatorfrcrange = super::actuator::limited(
        tristate(attr("actuatorfrclimited"), &at("actuatorfrclimited"))?,
        pair("actuatorfrcrange")?,
        cx.autolimits,
        &what,
        "actuatorfrc",
    )?;
    let joint = MJoint {
        pos: match attr("pos") {
            Some(t) => Vector3::from(exactly::<3>(t, &at("pos"))?),
            None => Vector3::zeros(),
        },
        axis: axis / norm,
        range,
        armature: scalar("armature")?,
        damping: scalar("damping")?,
        frictionloss: scalar("frictionloss")?,
        stiffness: scalar("stiffness")?,
        reference: scalar("ref")? * angle,
        actuatorfrcrange,
        name,
        kind,
    };
    for (key, v) in [
        ("armature", joint.armature),
        ("damping", joint.damping),
        ("frictionloss", joint.frictionloss),
    ] {
        if v < 0.0 {
            return Err(format!("{what}: {key} {v} < 0"));
        }
    }
    Ok(joint)
}
