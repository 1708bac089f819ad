//! MJCF actuators in MuJoCo's general form: what `<general>`, `<motor>`, `<position>` and
//! `<velocity>` set, in a `<default>` (the class's one default actuator) and in `<actuator>`,
//! as MuJoCo's XML reader sets them (checked against MuJoCo 4.2: `<position>` takes kp from
//! the default's gainprm\[0\] and keeps the default's biasprm\[2\] without kv; `<velocity>`
//! takes kv from its own attribute alone, 1 without it; `<motor>` resets the gain to 1 and the
//! bias to none).

use super::xml::{exactly, numbers, tristate, El};

/// One actuator as MuJoCo compiles it (the parameters of a joint transmission).
#[derive(Clone, Debug, PartialEq)]
pub struct Actuator {
    /// Its name (`actuator{i}` where the file gives none).
    pub name: String,
    /// The joint it drives.
    pub joint: String,
    /// The element it came from: `motor`, `position`, `velocity` or `general`.
    pub kind: String,
    /// The gear g: the actuator's length is g q, its force f gives the joint g f.
    pub gear: f64,
    /// gainprm\[0..3\].
    pub gainprm: [f64; 3],
    /// biasprm\[0..3\].
    pub biasprm: [f64; 3],
    /// `fixed`, `affine`, ...
    pub gaintype: String,
    /// `none`, `affine`, ...
    pub biastype: String,
    /// The control range, where the control is limited.
    pub ctrlrange: Option<(f64, f64)>,
    /// The force range, where the force is limited.
    pub forcerange: Option<(f64, f64)>,
}

impl Actuator {
    /// The joint-space (kp, kv) of a position servo: `<position kp kv>`, or a `<general>` with
    /// gaintype fixed, biastype affine, gainprm\[0\] = kp and biasprm = (0, −kp, −kv); with gear
    /// g, g² kp and g² kv (the actuator's length is g q, its force acts on the joint through g).
    /// Anything else is refused in one line naming the actuator.
    pub fn shipped_position(&self) -> Result<(f64, f64), String> {
        let what = format!("actuator '{}' (<{}>)", self.name, self.kind);
        if self.gaintype != "fixed" || self.biastype != "affine" {
            return Err(format!(
                "{what} is not a position servo: gaintype {}, biastype {} (a servo has fixed \
                 and affine)",
                self.gaintype, self.biastype
            ));
        }
        let kp = self.gainprm[0];
        let [b0, b1, b2] = self.biasprm;
        if kp <= 0.0 || b0 != 0.0 || b1 != -kp || b2 > 0.0 {
            return Err(format!(
                "{what} is not a position servo: gainprm[0] {kp}, biasprm ({b0}, {b1}, {b2}) \
                 (a servo has kp > 0 and biasprm (0, -kp, -kv); a positive biasprm[2], a \
                 dampratio, is not read)"
            ));
        }
        let g2 = self.gear * self.gear;
        // 0 − g² b₂, not −(g² b₂): a servo without damping has kv +0.
        Ok((g2 * kp, 0.0 - g2 * b2))
    }
}

/// The general form a default class holds, or an actuator element starts from.
#[derive(Clone, Debug)]
pub(super) struct General {
    pub(super) gear: [f64; 6],
    pub(super) gainprm: [f64; 3],
    pub(super) biasprm: [f64; 3],
    pub(super) gaintype: String,
    pub(super) biastype: String,
    pub(super) ctrlrange: (f64, f64),
    pub(super) ctrllimited: Option<bool>,
    pub(super) forcerange: (f64, f64),
    pub(super) forcelimited: Option<bool>,
}

impl Default for General {
    /// MuJoCo's defaults.
    fn default() -> Self {
        General {
            gear: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            gainprm: [1.0, 0.0, 0.0],
            biasprm: [0.0; 3],
            gaintype: "fixed".into(),
            biastype: "none".into(),
            ctrlrange: (0.0, 0.0),
            ctrllimited: None,
            forcerange: (0.0, 0.0),
            forcelimited: None,
        }
    }
}

/// The actuator elements this reader knows.
pub(super) const KINDS: [&str; 4] = ["general", "motor", "position", "velocity"];

/// Overwrites the first values of `to` with those `text` gives (MuJoCo's partial arrays).
fn partial<const N: usize>(
    to: &mut [f64; N],
    text: Option<&str>,
    what: &str,
) -> Result<(), String> {
    let Some(t) = text else { return Ok(()) };
    let v = numbers(t, what)?;
    if v.len() > N && v[N..].iter().any(|x| *x != 0.0) {
        return Err(format!(
            "{what}: only the first {N} values are read, and the rest must be 0"
        ));
    }
    for (d, s) in to.iter_mut().zip(v) {
        *d = s;
    }
    Ok(())
}

fn range(text: Option<&str>, what: &str) -> Result<Option<(f64, f64)>, String> {
    text.map(|t| exactly::<2>(t, what).map(|[a, b]| (a, b)))
        .transpose()
}

impl General {
    /// `g` with the element `el` (one of [`KINDS`], in a default or in `<actuator>`) applied.
    pub(super) fn apply(mut self, el: &El) -> Result<General, String> {
        let what = el.what();
        let at = |k: &str| format!("{what} {k}");
        if let Some(t) = el.attr("gear") {
            let mut gear = [0.0; 6];
            partial(&mut gear, Some(t), &at("gear"))?;
            self.gear = gear;
        }
        if let Some(r) = range(el.attr("ctrlrange"), &at("ctrlrange"))? {
            self.ctrlrange = r;
        }
        if let Some(r) = range(el.attr("forcerange"), &at("forcerange"))? {
            self.forcerange = r;
        }
        if el.attr("ctrllimited").is_some() {
            self.ctrllimited = tristate(el.attr("ctrllimited"), &at("ctrllimited"))?;
        }
        if el.attr("forcelimited").is_some() {
            self.forcelimited = tristate(el.attr("forcelimited"), &at("forcelimited"))?;
        }
        let one = |k: &str| -> Result<Option<f64>, String> {
            el.attr(k)
                .map(|t| exactly::<1>(t, &at(k)).map(|[x]| x))
                .transpose()
        };
        match el.tag.as_str() {
            "general" => {
                partial(&mut self.gainprm, el.attr("gainprm"), &at("gainprm"))?;
                partial(&mut self.biasprm, el.attr("biasprm"), &at("biasprm"))?;
                if let Some(t) = el.attr("gaintype") {
                    self.gaintype = t.trim().to_string();
                }
                if let Some(t) = el.attr("biastype") {
                    self.biastype = t.trim().to_string();
                }
            }
            "motor" => {
                self.gainprm = [1.0, 0.0, 0.0];
                self.biasprm = [0.0; 3];
                self.gaintype = "fixed".into();
                self.biastype = "none".into();
            }
            "position" => {
                let kp = one("kp")?.unwrap_or(self.gainprm[0]);
                if kp < 0.0 {
                    return Err(format!("{what}: kp {kp} < 0"));
                }
                let b2 = match (one("kv")?, one("dampratio")?) {
                    (Some(_), Some(_)) => {
                        return Err(format!("{what}: kv and dampratio, not both"))
                    }
                    (Some(kv), None) if kv < 0.0 => return Err(format!("{what}: kv {kv} < 0")),
                    (Some(kv), None) => -kv,
                    (None, Some(d)) => d,
                    (None, None) => self.biasprm[2],
                };
                self.gainprm = [kp, 0.0, 0.0];
                self.biasprm = [0.0, -kp, b2];
                self.gaintype = "fixed".into();
                self.biastype = "affine".into();
            }
            "velocity" => {
                let kv = one("kv")?.unwrap_or(1.0);
                if kv < 0.0 {
                    return Err(format!("{what}: kv {kv} < 0"));
                }
                self.gainprm = [kv, 0.0, 0.0];
                self.biasprm = [0.0, 0.0, -kv];
                self.gaintype = "fixed".into();
                self.biastype = "affine".into();
            }
            _ => {
                return Err(format!(
                    "{what}: not read (actuators: {})",
                    KINDS.join(", ")
                ))
            }
        }
        Ok(self)
    }
}

/// Whether a range is in force: `limited` if given, else (with autolimits) whether the range
/// was given; without autolimits a range needs an explicit `limited`, as MuJoCo says.
pub(super) fn limited(
    explicit: Option<bool>,
    range: (f64, f64),
    autolimits: bool,
    what: &str,
    key: &str,
) -> Result<Option<(f64, f64)>, String> {
    let given = range != (0.0, 0.0);
    let on = match explicit {
        Some(b) => b,
        None if !given => false,
        None if autolimits => true,
        None => {
            return Err(format!(
                "{what}: {key}range without {key}limited (the compiler's autolimits is false)"
            ))
        }
    };
    if on && range.0 >= range.1 {
        return Err(format!(
            "{what}: {key}range {} {} has its lower bound at or above its upper",
            range.0, range.1
        ));
    }
    Ok(on.then_some(range))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn act(kind: &str, gear: f64, gain: [f64; 3], bias: [f64; 3], bt: &str) -> Actuator {
        Actuator {
            name: "a".into(),
            joint: "j".into(),
            kind: kind.into(),
            gear,
            gainprm: gain,
            biasprm: bias,
            gaintype: "fixed".into(),
            biastype: bt.into(),
            ctrlrange: None,
            forcerange: None,
        }
    }

    #[test]
    fn a_servo_gives_its_gains_in_joint_space() {
        let a = act(
            "general",
            1.0,
            [4500.0, 0.0, 0.0],
            [0.0, -4500.0, -450.0],
            "affine",
        );
        assert_eq!(a.shipped_position(), Ok((4500.0, 450.0)));
        let a = act(
            "position",
            -2.0,
            [10.0, 0.0, 0.0],
            [0.0, -10.0, -3.0],
            "affine",
        );
        assert_eq!(a.shipped_position(), Ok((40.0, 12.0)));
    }

    #[test]
    fn a_motor_or_another_bias_is_no_servo() {
        let m = act("motor", 1.0, [1.0, 0.0, 0.0], [0.0; 3], "none");
        let e = m.shipped_position().unwrap_err();
        assert!(
            e.contains("actuator 'a' (<motor>)") && !e.contains('\n'),
            "{e}"
        );
        let v = act("velocity", 1.0, [3.0, 0.0, 0.0], [0.0, 0.0, -3.0], "affine");
        assert!(v.shipped_position().is_err());
        let off = act("general", 1.0, [5.0, 0.0, 0.0], [0.0, -4.0, -1.0], "affine");
        assert!(off.shipped_position().is_err());
        let damp = act("position", 1.0, [5.0, 0.0, 0.0], [0.0, -5.0, 1.0], "affine");
        assert!(damp.shipped_position().is_err());
    }
}
