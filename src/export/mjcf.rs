//! The `mjcf` export: MuJoCo actuators that compute what the tuned law computes, with ctrl =
//! q_d (and, for PD, a second ctrl = q̇_d):
//!
//! - `position`: a position servo per joint, `<position kp kv>` (or, where the file wrote a
//!   `<general>`, its affine form: gainprm = kp, biasprm = (0, −kp, −kv)), force range ±L;
//! - `pd`: a position actuator (kp, kv = 0) and a velocity actuator (kv = kd) on the same joint:
//!   kp (ctrl₁ − q) + kd (ctrl₂ − q̇); the two forces are clamped together, by the joint's
//!   `actuatorfrcrange` = ±L, as the law's sum is.
//!
//! Each has gear 1 (ctrl is q_d itself). MuJoCo evaluates actuators at every stage of its
//! step with ctrl held over it: the law of a tune with `controller.hold = "setpoint"` at
//! sample period = timestep. An MJCF robot's own file is rewritten in place: the actuators on
//! the chain's joints are replaced (their names and classes kept), nothing else in the file
//! changes but the `<joint>`s' actuator force ranges of a PD. A URDF robot gets a minimal MJCF
//! of its chain ([`chain_mjcf`]).

use super::{literal, TunedLaw};
use crate::model::chain::{ChainModel, JointKind};
use crate::model::controller::{Hold, Kind};
use crate::model::mjcf::Actuator;
use crate::model::scenario::Integrator;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

/// Why `law` cannot be written as MuJoCo actuators, or None.
pub fn refusal(law: &TunedLaw) -> Option<String> {
    match law.kind {
        Kind::Pd | Kind::Position => None,
        k => Some(format!(
            "MuJoCo's actuators are affine in ctrl, q and q̇ and cannot express controller.kind = \"{k}\": export it as c"
        )),
    }
}

/// One element of the text: its span, tag and attributes as written.
#[derive(Clone, Debug)]
struct Tag {
    /// Byte offset of `<`.
    start: usize,
    /// Byte offset past `>`.
    end: usize,
    /// The tag name (`/name` for a closing tag).
    name: String,
    /// Attributes in order, values as written (entities not decoded).
    attrs: Vec<(String, String)>,
    /// `<name ... />`.
    empty: bool,
}

impl Tag {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(n, _)| n == k)
            .map(|(_, v)| v.as_str())
    }
}

/// Every tag of an XML text in order (comments, declarations and CDATA skipped), or why the
/// text is not XML this reader takes.
fn tags(text: &str) -> Result<Vec<Tag>, String> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(off) = text[i..].find('<') {
        let s = i + off;
        let skip = |open: &str, close: &str| -> Option<Result<usize, String>> {
            text[s..].starts_with(open).then(|| {
                text[s..]
                    .find(close)
                    .map(|e| s + e + close.len())
                    .ok_or_else(|| format!("unterminated {open} at byte {s}"))
            })
        };
        if let Some(e) = skip("<!--", "-->")
            .or_else(|| skip("<![CDATA[", "]]>"))
            .or_else(|| skip("<?", "?>"))
            .or_else(|| skip("<!", ">"))
        {
            i = e?;
            continue;
        }
        let mut k = s + 1;
        while k < b.len() && !b[k].is_ascii_whitespace() && b[k] != b'>' && b[k] != b'/' {
            k += 1;
        }
        if b.get(s + 1) == Some(&b'/') {
            k = s + 2;
            while k < b.len() && !b[k].is_ascii_whitespace() && b[k] != b'>' {
                k += 1;
            }
        }
        let name = text[s + 1..k].to_string();
        let mut attrs = Vec::new();
        loop {
            while k < b.len() && b[k].is_ascii_whitespace() {
                k += 1;
            }
            match b.get(k) {
                None => return Err(format!("unterminated <{name} at byte {s}")),
                Some(b'>') => {
                    out.push(Tag {
                        start: s,
                        end: k + 1,
                        name,
                        attrs,
                        empty: false,
                    });
                    break;
                }
                Some(b'/') if b.get(k + 1) == Some(&b'>') => {
                    out.push(Tag {
                        start: s,
                        end: k + 2,
                        name,
                        attrs,
                        empty: true,
                    });
                    break;
                }
                _ => {
                    let n0 = k;
                    while k < b.len() && b[k] != b'=' && !b[k].is_ascii_whitespace() {
                        k += 1;
                    }
                    let key = text[n0..k].to_string();
                    while k < b.len() && (b[k].is_ascii_whitespace() || b[k] == b'=') {
                        k += 1;
                    }
                    let q = *b
                        .get(k)
                        .ok_or_else(|| format!("attribute {key} of <{name}> has no value"))?;
                    if q != b'"' && q != b'\'' {
                        return Err(format!("attribute {key} of <{name}> is not quoted"));
                    }
                    let v0 = k + 1;
                    let len = text[v0..]
                        .find(q as char)
                        .ok_or_else(|| format!("attribute {key} of <{name}> is not closed"))?;
                    attrs.push((key, text[v0..v0 + len].to_string()));
                    k = v0 + len + 1;
                }
            }
        }
        i = out.last().map_or(k, |t| t.end);
    }
    Ok(out)
}

/// An XML attribute value: `&`, `<` and `"` escaped.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('"', "&quot;")
}

/// `a b` as an attribute value of numbers.
fn pair(a: f64, b: f64) -> String {
    format!("{} {}", literal(a), literal(b))
}

/// The actuator element(s) of joint `j`: its name, class and the tag the file wrote.
fn actuators_of(
    law: &TunedLaw,
    j: usize,
    name: &str,
    class: Option<&str>,
    general: bool,
    ctrlrange: Option<(f64, f64)>,
) -> Vec<String> {
    let joint = esc(&law.joints[j]);
    let l = law.limit_of(j);
    let (kp, kd) = (law.gains[j][0], law.gains[j][1]);
    let class = class.map_or(String::new(), |c| format!(" class=\"{}\"", esc(c)));
    let ctrl = match ctrlrange {
        Some((lo, hi)) => format!(" ctrllimited=\"true\" ctrlrange=\"{}\"", pair(lo, hi)),
        None => " ctrllimited=\"false\"".into(),
    };
    let force = |limited: bool| {
        if limited && l.is_finite() {
            format!(" forcelimited=\"true\" forcerange=\"{}\"", pair(-l, l))
        } else {
            " forcelimited=\"false\"".into()
        }
    };
    let name = esc(name);
    match law.kind {
        Kind::Position if general => vec![format!(
            "<general name=\"{name}\"{class} joint=\"{joint}\" gear=\"1\" dyntype=\"none\" gaintype=\"fixed\" biastype=\"affine\" gainprm=\"{}\" biasprm=\"0 {} {}\"{ctrl}{}/>",
            literal(kp),
            literal(-kp),
            literal(0.0 - kd),
            force(true)
        )],
        Kind::Position => vec![format!(
            "<position name=\"{name}\"{class} joint=\"{joint}\" gear=\"1\" kp=\"{}\" kv=\"{}\"{ctrl}{}/>",
            literal(kp),
            literal(kd),
            force(true)
        )],
        _ => vec![
            format!(
                "<position name=\"{name}\"{class} joint=\"{joint}\" gear=\"1\" kp=\"{}\" kv=\"0\"{ctrl}{}/>",
                literal(kp),
                force(false)
            ),
            format!(
                "<velocity name=\"{name}_kd\" joint=\"{joint}\" gear=\"1\" kv=\"{}\" ctrllimited=\"false\"{}/>",
                literal(kd),
                force(false)
            ),
        ],
    }
}

/// The joint attributes of a PD's clamp on joint j: the actuators' summed force within ±L.
fn joint_clamp(law: &TunedLaw, j: usize) -> Vec<(String, String)> {
    let l = law.limit_of(j);
    if law.kind != Kind::Pd {
        return Vec::new();
    }
    if l.is_finite() {
        vec![
            ("actuatorfrclimited".into(), "true".into()),
            ("actuatorfrcrange".into(), pair(-l, l)),
        ]
    } else {
        vec![("actuatorfrclimited".into(), "false".into())]
    }
}

/// The indentation of the line `at` is on.
fn indent_at(text: &str, at: usize) -> &str {
    let line = text[..at].rfind('\n').map_or(0, |p| p + 1);
    let ws = text[line..at].len() - text[line..at].trim_start().len();
    &text[line..line + ws]
}

/// `file`'s MJCF text with the actuators on the tuned joints replaced (see the module's
/// documentation); `actuators` are those rise-pso read on each joint (their ctrl range and
/// gear). One-line refusals: a tuned joint the file does not declare, an actuator naming a
/// joint the file does not have, two actuators on one tuned joint.
pub fn rewrite(
    law: &TunedLaw,
    text: &str,
    file: &str,
    actuators: &[Option<Actuator>],
) -> Result<String, String> {
    let tags = tags(text).map_err(|e| format!("{file}: {e}"))?;
    let declared: Vec<&str> = tags
        .iter()
        .filter(|t| t.name == "joint")
        .filter_map(|t| t.attr("name"))
        .collect();
    for j in &law.joints {
        if !declared.contains(&j.as_str()) {
            return Err(format!(
                "{file} declares no joint '{j}' of the tuned robot (an <include>d file's joints are not rewritten: export into the file that declares them)"
            ));
        }
    }
    let open = tags.iter().position(|t| t.name == "actuator" && !t.empty);
    let close = open.and_then(|o| {
        tags[o..]
            .iter()
            .position(|t| t.name == "/actuator")
            .map(|c| o + c)
    });
    let (mut edits, done) =
        actuator_edits(law, text, &tags, (open, close), &declared, file, actuators)?;
    edits.extend(missing_edits(law, text, &tags, close, &done, file)?);
    edits.extend(joint_edits(law, &tags));
    edits.sort_by_key(|e| e.0);
    let mut out = String::with_capacity(text.len() + 4096);
    let mut at = 0;
    for (s, e, new) in edits {
        out.push_str(&text[at..s]);
        out.push_str(&new);
        at = e;
    }
    out.push_str(&text[at..]);
    Ok(format!(
        "<!-- rise-pso export (mjcf): the {} gains of {} written into {}; {}{}; ctrl = q_d{} -->\n{out}",
        law.kind,
        law.provenance.replace("--", "- -"),
        // The file's name: the comment does not depend on where the file was read.
        std::path::Path::new(file)
            .file_name()
            .map_or(file.into(), |n| n.to_string_lossy())
            .replace("--", "- -"),
        sampling(law),
        integrator_note(law, &tags),
        if law.kind == Kind::Pd {
            " (position actuators) and qdot_d (the _kd velocity actuators)"
        } else {
            ""
        }
    ))
}

/// The replacements of the actuators on the tuned joints inside the file's `<actuator>`
/// (`open`..`close`, tag indices), and which joints got one.
#[allow(clippy::type_complexity)]
fn actuator_edits(
    law: &TunedLaw,
    text: &str,
    tags: &[Tag],
    (open, close): (Option<usize>, Option<usize>),
    declared: &[&str],
    file: &str,
    actuators: &[Option<Actuator>],
) -> Result<(Vec<(usize, usize, String)>, Vec<bool>), String> {
    let mut edits: Vec<(usize, usize, String)> = Vec::new();
    let mut done = vec![false; law.n()];
    if let (Some(o), Some(c)) = (open, close) {
        let mut depth = 0;
        for t in &tags[o + 1..c] {
            if t.name.starts_with('/') {
                depth -= 1;
                continue;
            }
            if depth == 0 {
                if let Some(jn) = t.attr("joint") {
                    if !declared.contains(&jn) {
                        return Err(format!(
                            "{file}: actuator '{}' names joint '{jn}', which no <joint> in the file has",
                            t.attr("name").unwrap_or(&t.name)
                        ));
                    }
                    if let Some(j) = law.joints.iter().position(|n| n == jn) {
                        if done[j] {
                            return Err(format!(
                                "{file}: two actuators drive joint '{jn}'; the export replaces one per joint"
                            ));
                        }
                        done[j] = true;
                        if !t.empty {
                            return Err(format!(
                                "{file}: actuator on joint '{jn}' has children; the export replaces empty actuator elements only"
                            ));
                        }
                        let name = t
                            .attr("name")
                            .map_or_else(|| format!("{jn}_actuator"), str::to_string);
                        let read = actuators.get(j).and_then(|a| a.as_ref());
                        let ctrl = read
                            .and_then(|a| a.ctrlrange.map(|(lo, hi)| (lo / a.gear, hi / a.gear)));
                        let ind = indent_at(text, t.start);
                        let els =
                            actuators_of(law, j, &name, t.attr("class"), t.name == "general", ctrl);
                        edits.push((t.start, t.end, els.join(&format!("\n{ind}"))));
                    }
                }
            }
            if !t.empty {
                depth += 1;
            }
        }
    }
    Ok((edits, done))
}

/// The actuators of the tuned joints the file has none on, inserted before its
/// `</actuator>` (tag `close`) or in a new `<actuator>` before `</mujoco>`.
fn missing_edits(
    law: &TunedLaw,
    text: &str,
    tags: &[Tag],
    close: Option<usize>,
    done: &[bool],
    file: &str,
) -> Result<Vec<(usize, usize, String)>, String> {
    let mut edits = Vec::new();
    let missing: Vec<String> = (0..law.n())
        .filter(|j| !done[*j])
        .flat_map(|j| {
            actuators_of(
                law,
                j,
                &format!("{}_actuator", law.joints[j]),
                None,
                false,
                None,
            )
        })
        .collect();
    if !missing.is_empty() {
        match close {
            Some(c) => {
                let at = tags[c].start;
                let ind = indent_at(text, at);
                let lines: String = missing.iter().map(|m| format!("  {m}\n{ind}")).collect();
                edits.push((at, at, lines));
            }
            None => {
                let end = tags
                    .iter()
                    .rposition(|t| t.name == "/mujoco")
                    .ok_or_else(|| format!("{file}: no </mujoco>"))?;
                let at = tags[end].start;
                let lines: String = missing.iter().map(|m| format!("    {m}\n")).collect();
                edits.push((at, at, format!("  <actuator>\n{lines}  </actuator>\n")));
            }
        }
    }
    Ok(edits)
}

/// A PD's clamp written on the tuned joints' `<joint>` elements.
fn joint_edits(law: &TunedLaw, tags: &[Tag]) -> Vec<(usize, usize, String)> {
    let mut edits = Vec::new();
    for t in tags.iter().filter(|t| t.name == "joint") {
        let Some(j) = t
            .attr("name")
            .and_then(|n| law.joints.iter().position(|x| x == n))
        else {
            continue;
        };
        let clamp = joint_clamp(law, j);
        if clamp.is_empty() {
            continue;
        }
        let mut attrs: Vec<(String, String)> = t
            .attrs
            .iter()
            .filter(|(k, _)| k != "actuatorfrclimited" && k != "actuatorfrcrange")
            .cloned()
            .collect();
        attrs.extend(clamp);
        let body: String = attrs.iter().map(|(k, v)| format!(" {k}=\"{v}\"")).collect();
        let close = if t.empty { "/>" } else { ">" };
        edits.push((t.start, t.end, format!("<joint{body}{close}")));
    }
    edits
}

/// What the file's comment says of how the tune sampled the law, against MuJoCo's actuators
/// (ctrl held over a step, the feedback at every stage).
fn sampling(law: &TunedLaw) -> String {
    match (law.settings.sample_period, law.settings.hold) {
        (Some(ts), Hold::Setpoint) => format!(
            "tuned with the setpoint held over {} s samples, the feedback at every stage: MuJoCo's actuators at timestep = {} s",
            literal(ts),
            literal(ts)
        ),
        (Some(ts), Hold::Torque) => format!(
            "tuned with the torque held over {} s samples; MuJoCo's actuators hold ctrl and evaluate the feedback at every stage: the same gains, sampled otherwise (controller.hold = \"setpoint\" tunes them as MuJoCo runs them)",
            literal(ts)
        ),
        (None, _) => "tuned with the law evaluated at every stage and q_d(t) continuous; MuJoCo holds ctrl over each step".into(),
    }
}

/// Where the file's own `<option integrator>` (MuJoCo's default: Euler) is not the one the
/// tune ran: the file keeps its own, and the comment says so.
fn integrator_note(law: &TunedLaw, tags: &[Tag]) -> String {
    let written = tags
        .iter()
        .filter(|t| t.name == "option")
        .find_map(|t| t.attr("integrator"))
        .unwrap_or("Euler");
    let ran = law.settings.integrator;
    match Integrator::of_mjcf(written) {
        Ok((i, _)) if i == ran => String::new(),
        _ => format!(
            "; the file's integrator \"{written}\" is kept, and the tune ran {}: set it (and the timestep) to run the gains as they were tuned",
            ran.name()
        ),
    }
}

/// The quaternion (w x y z) of a rotation matrix.
fn quat(r: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    [q.w, q.i, q.j, q.k]
}

fn nums(v: &[f64]) -> String {
    v.iter().map(|x| literal(*x)).collect::<Vec<_>>().join(" ")
}

/// A minimal MJCF of a URDF robot's chain: one body per moving joint (its frame at q = 0, its
/// mass, centre of mass and full inertia, the joint's axis, armature, damping, friction as
/// `frictionloss` and range), gravity, the timestep and integrator of the tune, and the
/// actuators.
pub fn chain_mjcf(law: &TunedLaw, model: &ChainModel, timestep: f64) -> String {
    let integrator = match law.settings.integrator.name() {
        "rk4" => "RK4",
        "euler" => "Euler",
        other => other,
    };
    let mut s = format!(
        "<!-- rise-pso export (mjcf): the {} gains of {}; a minimal MJCF of the chain \
         '{}' ({} to {}) read from its URDF; {}; ctrl = q_d{} -->\n\
         <mujoco model=\"{}\">\n  <compiler angle=\"radian\"/>\n\
         \x20 <option timestep=\"{}\" integrator=\"{integrator}\" gravity=\"0 0 {}\"/>\n  <worldbody>\n",
        law.kind,
        law.provenance.replace("--", "- -"),
        model.name.replace("--", "- -"),
        model.root.replace("--", "- -"),
        model.tip.replace("--", "- -"),
        sampling(law),
        if law.kind == Kind::Pd {
            " (position actuators) and qdot_d (the _kd velocity actuators)"
        } else {
            ""
        },
        esc(&model.name),
        literal(timestep),
        literal(-model.gravity),
    );
    let mut ind = String::from("    ");
    for (j, b) in model.bodies.iter().enumerate() {
        let kind = match b.kind {
            JointKind::Revolute => "hinge",
            JointKind::Prismatic => "slide",
        };
        let i = &b.inertia;
        let range = b.limits.map_or(String::new(), |(lo, hi)| {
            format!(" limited=\"true\" range=\"{}\"", pair(lo, hi))
        });
        let clamp: String = joint_clamp(law, j)
            .iter()
            .map(|(k, v)| format!(" {k}=\"{v}\""))
            .collect();
        let friction = if b.friction > 0.0 {
            format!(" frictionloss=\"{}\"", literal(b.friction))
        } else {
            String::new()
        };
        s += &format!(
            "{ind}<body name=\"{}_body\" pos=\"{}\" quat=\"{}\">\n\
             {ind}  <joint name=\"{}\" type=\"{kind}\" axis=\"{}\" armature=\"{}\" damping=\"{}\"{friction}{range}{clamp}/>\n\
             {ind}  <inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{}\"/>\n",
            esc(&b.joint),
            nums(b.translation.as_slice()),
            nums(&quat(&b.rotation)),
            esc(&b.joint),
            nums(b.axis.as_slice()),
            literal(b.armature),
            literal(b.damping),
            nums(b.com.as_slice()),
            literal(b.mass),
            nums(&[i[(0, 0)], i[(1, 1)], i[(2, 2)], i[(0, 1)], i[(0, 2)], i[(1, 2)]]),
        );
        ind.push_str("  ");
    }
    for _ in &model.bodies {
        ind.truncate(ind.len() - 2);
        s += &format!("{ind}</body>\n");
    }
    s += "  </worldbody>\n  <actuator>\n";
    for j in 0..law.n() {
        for a in actuators_of(
            law,
            j,
            &format!("{}_actuator", law.joints[j]),
            None,
            false,
            None,
        ) {
            s += &format!("    {a}\n");
        }
    }
    s += "  </actuator>\n</mujoco>\n";
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::LawSettings;

    fn law(kind: Kind) -> TunedLaw {
        TunedLaw {
            robot: "r".into(),
            joints: vec!["j1".into(), "j2".into()],
            kind,
            gains: vec![vec![100.0, 10.0], vec![50.0, 5.0]],
            alpha1: vec![5.0; 2],
            settings: LawSettings {
                limit: Some(vec![20.0, f64::INFINITY]),
                anti_windup: false,
                sample_period: Some(0.002),
                hold: Hold::Setpoint,
                dt: 0.002,
                integrator: Integrator::Rk4,
            },
            provenance: "t.json".into(),
        }
    }

    const FILE: &str = "<mujoco>\n  <worldbody>\n    <body>\n      <joint name=\"j1\"/>\n      <body>\n        <joint name=\"j2\" range=\"-1 1\"/>\n      </body>\n    </body>\n  </worldbody>\n  <actuator>\n    <!-- <motor joint=\"j1\"/> -->\n    <position name=\"a1\" class=\"c\" joint=\"j1\"\n        kp=\"1\"/>\n    <motor name=\"other\" tendon=\"t\"/>\n  </actuator>\n</mujoco>\n";

    #[test]
    fn tags_skip_comments_and_span_multiline_elements() {
        let t = tags(FILE).unwrap();
        let names: Vec<&str> = t.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "mujoco",
                "worldbody",
                "body",
                "joint",
                "body",
                "joint",
                "/body",
                "/body",
                "/worldbody",
                "actuator",
                "position",
                "motor",
                "/actuator",
                "/mujoco"
            ]
        );
        let p = &t[10];
        assert_eq!(p.attr("kp"), Some("1"));
        assert!(FILE[p.start..p.end].ends_with("kp=\"1\"/>"));
        assert!(tags("<a x=1/>").is_err());
        assert!(tags("<a x=\"1\"").is_err());
    }

    #[test]
    fn rewrite_replaces_the_tuned_actuators_and_keeps_the_rest() {
        let out = rewrite(&law(Kind::Pd), FILE, "f.xml", &[None, None]).unwrap();
        let body = out.split_once("-->\n").unwrap().1;
        // The comment and the other actuator are kept; j1's actuator is replaced (name and
        // class kept), j2's added; PD's clamp goes on the joints.
        assert!(body.contains("<!-- <motor joint=\"j1\"/> -->"));
        assert!(body.contains("<motor name=\"other\" tendon=\"t\"/>"));
        assert!(body.contains(
            "<position name=\"a1\" class=\"c\" joint=\"j1\" gear=\"1\" kp=\"100.0\" kv=\"0\""
        ));
        assert!(body.contains("<velocity name=\"a1_kd\" joint=\"j1\" gear=\"1\" kv=\"10.0\""));
        assert!(body.contains("<position name=\"j2_actuator\" joint=\"j2\""));
        assert!(body.contains(
            "<joint name=\"j1\" actuatorfrclimited=\"true\" actuatorfrcrange=\"-20.0 20.0\"/>"
        ));
        assert!(body.contains("<joint name=\"j2\" range=\"-1 1\" actuatorfrclimited=\"false\"/>"));
        assert_eq!(body.matches("<actuator>").count(), 1);
        let pos = rewrite(&law(Kind::Position), FILE, "f.xml", &[None, None]).unwrap();
        assert!(pos.contains("kp=\"100.0\" kv=\"10.0\" ctrllimited=\"false\" forcelimited=\"true\" forcerange=\"-20.0 20.0\""));
        assert!(
            pos.contains("<joint name=\"j1\"/>"),
            "the position law leaves the joints"
        );
        let bad = FILE.replace("joint=\"j1\"\n", "joint=\"j9\"\n");
        assert!(rewrite(&law(Kind::Pd), &bad, "f.xml", &[None, None])
            .unwrap_err()
            .contains("names joint 'j9'"));
    }
}
