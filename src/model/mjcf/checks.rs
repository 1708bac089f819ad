//! What the MJCF reader refuses on the chain, its actuators, and the torque limits their
//! force ranges give.

use std::collections::HashSet;

use super::actuator::{limited, Actuator, General, KINDS};
use super::bodies::{JointType, MBody, MJoint};
use super::defaults::{Classes, MAIN};
use super::xml::El;
use crate::model::links::{Elements, Placement};

/// Every actuator of the model, its class applied; refused: one on no joint of the model, or
/// through a tendon, site or body.
pub(super) fn actuators(
    root: &El,
    classes: &Classes,
    bodies: &[MBody],
    autolimits: bool,
) -> Result<Vec<Actuator>, String> {
    let joints: HashSet<&str> = bodies
        .iter()
        .flat_map(|b| b.joints.iter().map(|j| j.name.as_str()))
        .collect();
    let mut out = Vec::new();
    for el in root.all("actuator").flat_map(|a| a.children.iter()) {
        let name = el
            .attr("name")
            .map_or_else(|| format!("actuator{}", out.len()), str::to_string);
        let what = format!("<{} name=\"{name}\">", el.tag);
        if !KINDS.contains(&el.tag.as_str()) {
            return Err(format!(
                "{what}: this actuator is not read (only {})",
                KINDS.join(", ")
            ));
        }
        for t in ["tendon", "site", "body", "cranksite", "refsite"] {
            if el.attr(t).is_some() {
                return Err(format!(
                    "{what}: a transmission through a {t} is not read (only joint=\"...\")"
                ));
            }
        }
        let joint = el
            .attr("joint")
            .or(el.attr("jointinparent"))
            .ok_or_else(|| format!("{what}: no joint=\"...\""))?;
        if !joints.contains(joint) {
            return Err(format!("{what}: joint '{joint}' is not in the model"));
        }
        let class = el.attr("class").unwrap_or(MAIN);
        let start: General = classes.get(class, &what)?.actuator.clone();
        let g = start.apply(el).map_err(|e| e.replace(&el.what(), &what))?;
        if g.gear[1..].iter().any(|x| *x != 0.0) {
            return Err(format!("{what}: a joint's gear is one number"));
        }
        out.push(Actuator {
            ctrlrange: limited(g.ctrllimited, g.ctrlrange, autolimits, &what, "ctrl")?,
            forcerange: limited(g.forcelimited, g.forcerange, autolimits, &what, "force")?,
            name,
            joint: joint.to_string(),
            kind: el.tag.clone(),
            gear: g.gear[0],
            gainprm: g.gainprm,
            biasprm: g.biasprm,
            gaintype: g.gaintype,
            biastype: g.biastype,
        });
    }
    Ok(out)
}

/// The bodies of the chain: those from the world to the tip, the moving ones (one per chain
/// joint), and every body whose mass is in a moving one.
pub(super) struct Chain {
    path: Vec<usize>,
    pub(super) moving: Vec<usize>,
    /// The chain joints' indices in the links' joints.
    pub(super) joints: Vec<usize>,
    in_moving: HashSet<usize>,
}

impl Chain {
    pub(super) fn of(
        bodies: &[MBody],
        placement: &Placement,
        elements: &Elements,
    ) -> Result<Chain, String> {
        let index = |name: &str| bodies.iter().position(|b| b.name == name);
        let tip = index(&placement.tip).ok_or("the tip is not a body")?;
        let mut path = vec![tip];
        while let Some(&b) = path.last().filter(|b| **b != 0) {
            path.push(bodies[b].parent);
        }
        path.reverse();
        let moving = placement
            .chain
            .iter()
            .filter_map(|&k| index(&elements.joints[k].child))
            .collect();
        let in_moving = bodies
            .iter()
            .enumerate()
            .filter(|(_, b)| matches!(placement.placed.get(&b.name), Some((Some(_), _))))
            .map(|(i, _)| i)
            .collect();
        Ok(Chain {
            path,
            moving,
            joints: placement.chain.clone(),
            in_moving,
        })
    }

    /// The refusals on the chain (see the module's documentation).
    pub(super) fn check(&self, bodies: &[MBody], root: &El) -> Result<(), String> {
        for &b in &self.path[1..] {
            let body = &bodies[b];
            let what = format!("<body name=\"{}\">", body.name);
            if body.joints.len() > 1 {
                return Err(format!(
                    "{what} on the chain has {} joints: a chain body has one",
                    body.joints.len()
                ));
            }
            if let Some(j) = body.joints.first() {
                let kind = match j.kind {
                    JointType::Free => Some("a free"),
                    JointType::Ball => Some("a ball"),
                    _ => None,
                };
                if let Some(k) = kind {
                    return Err(format!(
                        "{what} is on the chain with {k} joint ('{}'): only hinge and slide \
                         joints are read",
                        j.name
                    ));
                }
                if self.moving.contains(&b) {
                    for (key, v) in [("stiffness", j.stiffness), ("ref", j.reference)] {
                        if v != 0.0 {
                            return Err(format!(
                                "<joint name=\"{}\">: {key} {v} on the chain is not modelled",
                                j.name
                            ));
                        }
                    }
                }
            }
        }
        let mut ordered: Vec<usize> = self.in_moving.iter().copied().collect();
        ordered.sort_unstable();
        for b in ordered {
            let body = &bodies[b];
            let what = format!("<body name=\"{}\">", body.name);
            if body.gravcomp != 0.0 {
                return Err(format!(
                    "{what}: gravcomp {} on the chain is not modelled",
                    body.gravcomp
                ));
            }
            if body.inertial.is_none() && body.has_geom {
                return Err(format!(
                    "{what} moves with the chain and has no <inertial>: MuJoCo would infer its \
                     inertia from its geoms (inertiafromgeom); give it an <inertial>"
                ));
            }
        }
        self.tendons_and_equalities(bodies, root)
    }

    /// Refuses a tendon or equality that names a chain joint, a body moving with the chain or
    /// a site on one.
    fn tendons_and_equalities(&self, bodies: &[MBody], root: &El) -> Result<(), String> {
        let joints: HashSet<&str> = self
            .moving
            .iter()
            .map(|&b| bodies[b].joints[0].name.as_str())
            .collect();
        let moving_bodies: HashSet<&str> = self
            .in_moving
            .iter()
            .map(|&b| bodies[b].name.as_str())
            .collect();
        let sites: HashSet<&str> = self
            .in_moving
            .iter()
            .flat_map(|&b| bodies[b].sites.iter().map(String::as_str))
            .filter(|s| !s.is_empty())
            .collect();
        let touches = |el: &El| -> Option<String> {
            el.attrs.iter().find_map(|(k, v)| {
                let hit = match k.as_str() {
                    "joint" | "joint1" | "joint2" => joints.contains(v.as_str()),
                    "body1" | "body2" => moving_bodies.contains(v.as_str()),
                    "site" | "site1" | "site2" => sites.contains(v.as_str()),
                    _ => false,
                };
                hit.then(|| format!("{k}=\"{v}\""))
            })
        };
        for section in ["tendon", "equality"] {
            for el in root.all(section).flat_map(|s| s.children.iter()) {
                let found = touches(el).or_else(|| el.children.iter().find_map(touches));
                if let Some(hit) = found {
                    return Err(format!(
                        "<{section}>'s {}: it touches the chain ({hit}), which is not modelled",
                        el.what()
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The torque limit of joint `j`: the smallest of |gear| × each actuator's force range and the
/// joint's actuatorfrcrange (a range's bound nearer 0 in size); warnings where a range is not
/// symmetric.
pub(super) fn effort(j: &MJoint, acts: &[&Actuator]) -> (Option<f64>, Vec<String>) {
    let mut limit: Option<f64> = None;
    let mut warnings = Vec::new();
    let mut take = |range: (f64, f64), scale: f64, what: String| {
        let (lo, hi) = range;
        let l = scale * lo.abs().min(hi.abs());
        if lo != -hi {
            warnings.push(format!(
                "{what}: the force range [{lo}, {hi}] is not symmetric; the torque limit is {l}"
            ));
        }
        limit = Some(limit.map_or(l, |x: f64| x.min(l)));
    };
    for a in acts {
        if let Some(r) = a.forcerange {
            take(r, a.gear.abs(), format!("actuator '{}'", a.name));
        }
    }
    if let Some(r) = j.actuatorfrcrange {
        take(r, 1.0, format!("joint '{}' actuatorfrcrange", j.name));
    }
    (limit, warnings)
}
