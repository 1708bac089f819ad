//! The elements of a URDF file read into plain data: each `<link>`'s `<inertial>`, each
//! `<joint>` with its `<origin>`, `<axis>`, `<limit>` and `<dynamics>`; one-line errors naming
//! the link or joint.

use std::collections::HashMap;

use nalgebra::{Matrix3, Vector3};

use crate::model::inertia;
use crate::model::links::{Elements, Inertial, Joint, Pose};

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

/// The `<link>`s and `<joint>`s of `robot`.
pub(super) fn elements(robot: &roxmltree::Node) -> std::result::Result<Elements, String> {
    let mut links: Vec<String> = Vec::new();
    let mut inertials: HashMap<String, Inertial> = HashMap::new();
    let mut joints: Vec<Joint> = Vec::new();
    for node in robot.children().filter(|n| n.is_element()) {
        match node.tag_name().name() {
            "link" => {
                let link = attr(&node, "name", "link")?.to_string();
                if links.contains(&link) {
                    return Err(format!("link '{link}' is defined twice"));
                }
                if let Some(i) = child(&node, "inertial") {
                    inertials.insert(link.clone(), inertial(&i, &link)?);
                }
                links.push(link);
            }
            "joint" => joints.push(joint(&node)?),
            _ => {}
        }
    }
    if links.is_empty() {
        return Err("no <link>".into());
    }
    Ok(Elements {
        links,
        inertials,
        joints,
    })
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
        armature: 0.0,
    })
}
