//! The controllers a PSO can tune on the same arm, each model-free like RISE (it knows only q,
//! q̇ and q_d), each with its own gain vector and search box (`controller.kind`):
//!
//! - `rise` (the paper's, eqs. 5–8): (ks, β1, α2), α1 fixed or tuned as a fourth gain;
//! - `pd`: τ = Kp e1 + Kd ė1 (Kp, Kd scalar per joint, as RISE's gains are);
//! - `smc`: s = ė1 + λ e1, τ = k s + η sgn(s) (λ, k, η);
//! - `smc-sat`: the boundary-layer form, τ = k s + η sat(s/φ), sat = clamp to [−1, 1]
//!   (λ, k, η, φ);
//! - `position`: MuJoCo's `<position kp kv>` actuator, τ = kp (q_d − q) − kv q̇ (kp, kv): a
//!   PD on the position error whose damping acts on the velocity itself, not on its error.
//!
//! The PD and sliding-mode laws have no state of their own: between samples or stages the
//! torque is a function of the measured error alone.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
pub use crate::model::static_law::{StaticKind, StaticLaw};

/// Which control law closes the loop.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Kind {
    /// The paper's RISE law (eqs. 5–8).
    #[default]
    #[serde(rename = "rise")]
    Rise,
    /// Proportional–derivative: τ = Kp e1 + Kd ė1.
    #[serde(rename = "pd")]
    Pd,
    /// Sliding mode: τ = k s + η sgn(s), s = ė1 + λ e1.
    #[serde(rename = "smc")]
    Smc,
    /// Sliding mode with a boundary layer: τ = k s + η sat(s/φ).
    #[serde(rename = "smc-sat")]
    SmcSat,
    /// MuJoCo's position servo: τ = kp (q_d − q) − kv q̇.
    #[serde(rename = "position")]
    Position,
}

impl Kind {
    /// Whether this is the paper's RISE.
    pub fn is_rise(&self) -> bool {
        *self == Kind::Rise
    }

    /// Every kind, RISE first.
    pub const ALL: [Kind; 5] = [
        Kind::Rise,
        Kind::SmcSat,
        Kind::Smc,
        Kind::Pd,
        Kind::Position,
    ];

    /// The name the configuration and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Rise => "rise",
            Kind::Pd => "pd",
            Kind::Smc => "smc",
            Kind::SmcSat => "smc-sat",
            Kind::Position => "position",
        }
    }

    /// The names of the kind's gains, in the order of its gain vector (RISE: without α1).
    pub fn gain_names(self) -> &'static [&'static str] {
        match self {
            Kind::Rise => &["ks", "beta1", "alpha2"],
            Kind::Pd => &["kp", "kd"],
            Kind::Smc => &["lambda", "k", "eta"],
            Kind::SmcSat => &["lambda", "k", "eta", "phi"],
            Kind::Position => &["kp", "kv"],
        }
    }

    /// The gain vector's length (RISE: 3, or 4 with α1 tuned).
    pub fn dim(self) -> usize {
        self.gain_names().len()
    }

    /// The default search box, with why:
    /// - PD: Kp ∈ [0, 1000], Kd ∈ [0, 100]: RISE's gains at the paper's box corner amount to
    ///   (ks+1)·α1 ≈ 155 on e1 and ks+1 = 31 on ė1, and the box reaches well beyond both. On the
    ///   ideal arm PD still gains from more Kp (tuned on the MRSE alone the runs end at Kp =
    ///   870–1000, docs/controllers.md), as RISE does at its corner: the box stands for what the
    ///   hardware takes;
    /// - SMC: λ ∈ [0, 30] (as RISE's α1 bounds), k ∈ [0, 50] (RISE's ks + 1 at most 31),
    ///   η ∈ [0, 30] (RISE's β1);
    /// - SMC-sat: the same, and φ ∈ [0.001, 1] rad/s (a boundary layer from 1 mrad/s, below
    ///   the noise, to 1 rad/s, the trajectory's speed);
    /// - position: PD's box (kv damps q̇ as Kd damps ė1). A robot's actuators may ship gains
    ///   beyond it (Menagerie's Panda: kp up to 4500): `[controller.position]` widens it.
    pub fn default_box(self) -> (Vec<f64>, Vec<f64>) {
        match self {
            Kind::Rise => (RISE_LOWER.to_vec(), RISE_UPPER.to_vec()),
            Kind::Pd => (vec![0.0, 0.0], vec![1000.0, 100.0]),
            Kind::Smc => (vec![0.0; 3], vec![30.0, 50.0, 30.0]),
            Kind::SmcSat => (vec![0.0, 0.0, 0.0, 0.001], vec![30.0, 50.0, 30.0, 1.0]),
            Kind::Position => (vec![0.0, 0.0], vec![1000.0, 100.0]),
        }
    }

    /// The override constant `KIND` of `shaders/arm.wgsl`.
    pub fn shader_index(self) -> u32 {
        match self {
            Kind::Rise => 0,
            Kind::Pd => 1,
            Kind::Smc => 2,
            Kind::SmcSat => 3,
            Kind::Position => 4,
        }
    }

    /// A gain set of this kind from its vector (RISE: 3 values, or 4 with α1), refused unless
    /// of the kind's length, finite, and (SMC-sat) φ > 0.
    pub fn gains(self, x: &[f64]) -> std::result::Result<Gains, String> {
        let n = x.len();
        let ok = n == self.dim() || (self == Kind::Rise && n == 4);
        if !ok {
            let names = self.gain_names().join(",").to_uppercase();
            let more = if self == Kind::Rise {
                " (or four, with ALPHA1)"
            } else {
                ""
            };
            return Err(format!(
                "{} takes {} gains {names}{more}, got {n} value(s)",
                self.name(),
                self.dim()
            ));
        }
        if let Some(v) = x.iter().find(|v| !v.is_finite()) {
            return Err(format!("gains must be finite, got '{v}'"));
        }
        if self == Kind::SmcSat && x[3] <= 0.0 {
            return Err(format!(
                "smc-sat's boundary layer phi must be > 0, got {}",
                x[3]
            ));
        }
        Ok(Gains::from_slice(x))
    }

    /// The kind's gain vector of `g` (RISE: with α1 when the gain set has its own).
    pub fn values(self, g: &Gains) -> Vec<f64> {
        let all = [g.ks, g.beta1, g.alpha2, g.alpha1.unwrap_or(f64::NAN)];
        let n = if self == Kind::Rise && g.alpha1.is_some() {
            4
        } else {
            self.dim()
        };
        all[..n].to_vec()
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Kind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        Kind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                format!("unknown controller '{s}' (expected rise, pd, smc, smc-sat or position)")
            })
    }
}

/// The search box of one kind (`[controller.pd]`, `[controller.smc]`, `[controller.smc-sat]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KindBox {
    /// Lower bounds of the kind's gains.
    pub lower: Vec<f64>,
    /// Upper bounds of the kind's gains.
    pub upper: Vec<f64>,
}

/// The lower corner of RISE's search box (ks, β1, α2): the paper's Table 2.
pub const RISE_LOWER: [f64; 3] = [0.0; 3];
/// The upper corner of RISE's search box (ks, β1, α2): the paper's Table 2.
pub const RISE_UPPER: [f64; 3] = [30.0; 3];

impl Kind {
    /// The stateless law of a kind other than RISE.
    pub fn static_kind(self) -> Option<StaticKind> {
        match self {
            Kind::Rise => None,
            Kind::Pd => Some(StaticKind::Pd),
            Kind::Smc => Some(StaticKind::Smc),
            Kind::SmcSat => Some(StaticKind::SmcSat),
            Kind::Position => Some(StaticKind::Position),
        }
    }
}

/// Positions (`n × dim`, dim 3 = (ks, beta1, alpha2), 4 = with alpha1; another kind's 2 to
/// 4 gains) as gain sets.
pub fn positions_to_gains(x: &[f64], dim: usize) -> Vec<Gains> {
    x.chunks_exact(dim).map(Gains::from_slice).collect()
}

/// A gain set the joints share has 2 to 4 values: (ks, beta1, alpha2), with alpha1 as a
/// fourth, or another controller's gains.
pub fn check_shared_dim(dim: usize) -> Result<()> {
    match dim {
        2..=4 => Ok(()),
        d => Err(Error::config(format!(
            "the bounds need 3 values (ks, beta1, alpha2), or 4 with --tune-alpha1, got {d}"
        ))),
    }
}

/// Checks a kind's box: the kind's length, finite, lower < upper, and φ's lower bound > 0.
pub fn check_box(kind: Kind, b: &KindBox) -> Result<()> {
    let n = kind.dim();
    if b.lower.len() != n || b.upper.len() != n {
        return Err(Error::config(format!(
            "controller.{}: lower and upper need {n} values ({}), got {} and {}",
            kind.name(),
            kind.gain_names().join(", "),
            b.lower.len(),
            b.upper.len()
        )));
    }
    for (l, u) in b.lower.iter().zip(&b.upper) {
        if !l.is_finite() || !u.is_finite() || l >= u {
            return Err(Error::config(format!(
                "controller.{}: every bound must be finite with lower < upper, got [{l}, {u}]",
                kind.name()
            )));
        }
    }
    if kind == Kind::SmcSat && b.lower[3] <= 0.0 {
        return Err(Error::config(format!(
            "controller.smc-sat: phi's lower bound must be > 0, got {}",
            b.lower[3]
        )));
    }
    Ok(())
}

/// A gain vector as typed (`--gains 150,30`): numbers, checked against a kind by
/// [`GainValues::of`].
#[derive(Clone, Debug, PartialEq)]
pub struct GainValues(pub Vec<f64>);

impl FromStr for GainValues {
    type Err = String;
    /// Comma-separated finite numbers: two to four (a gain set the joints share), or up to
    /// four per joint of the largest chain (per-joint gains).
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        // RISE's parser gives RISE's messages; the count is checked against the kind later.
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        let mut v = Vec::with_capacity(parts.len());
        for p in &parts {
            let x: f64 = p
                .parse()
                .map_err(|_| format!("'{p}' is not a number (in '{s}')"))?;
            if !x.is_finite() {
                return Err(format!("gains must be finite, got '{p}' (in '{s}')"));
            }
            v.push(x);
        }
        // Up to four per joint: a URDF robot's per-joint gains (checked against its joints
        // later).
        if v.len() < 2 || v.len() > 4 * crate::model::chain::MAX_JOINTS {
            return Err(format!(
                "expected three gains KS,BETA1,ALPHA2 (or four, with ALPHA1; two to four for the other controllers), got {} value(s) in '{s}'",
                v.len()
            ));
        }
        Ok(GainValues(v))
    }
}

impl GainValues {
    /// The gain set of `kind` these values make, or the one-line reason they do not.
    pub fn of(&self, kind: Kind) -> Result<Gains> {
        kind.gains(&self.0)
            .map_err(|m| Error::input(format!("--gains: {m}")))
    }
}

/// The three gains the PSO tunes (Table 3's columns). The other controllers
/// (`model::controller`) keep their gain vector in the same four slots, in order.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Gains {
    /// ks of eq. (8): the proportional gain on e2 is ks + 1.
    pub ks: f64,
    /// β1 of eq. (8): the gain of the integrated sign term β1 sgn(e2).
    pub beta1: f64,
    /// α2 of eq. (7), r = ė2 + α2 e2; in eq. (8) it scales the integral of (ks+1) e2.
    pub alpha2: f64,
    /// The a of α1 = a·I when it is tuned as a fourth gain; `None` takes the controller's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha1: Option<f64>,
}

impl Gains {
    /// (ks, β1, α2) with the controller's α1.
    pub const fn new(ks: f64, beta1: f64, alpha2: f64) -> Gains {
        Gains {
            ks,
            beta1,
            alpha2,
            alpha1: None,
        }
    }
    /// The same gains with their own α1 = `alpha1`·I (α1 tuned as a fourth gain).
    pub const fn with_alpha1(self, alpha1: f64) -> Gains {
        Gains {
            alpha1: Some(alpha1),
            ..self
        }
    }
    /// α1 of this gain set, or `default` (the controller's).
    pub fn alpha1_or(&self, default: f64) -> f64 {
        self.alpha1.unwrap_or(default)
    }
    /// The paper's published gains (Table 3).
    pub const PAPER: Gains = Gains::new(25.32, 16.7, 29.3);

    /// (ks, beta1, alpha2) or (ks, beta1, alpha2, alpha1); for the other controllers their
    /// gain vector in these slots (`model::controller`), two to four values (a missing third
    /// is 0).
    pub fn from_slice(x: &[f64]) -> Gains {
        let g = Gains::new(x[0], x[1], x.get(2).copied().unwrap_or(0.0));
        match x.get(3) {
            Some(a) => g.with_alpha1(*a),
            None => g,
        }
    }
}

impl fmt::Display for Gains {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},{},{}", self.ks, self.beta1, self.alpha2)?;
        match self.alpha1 {
            Some(a) => write!(f, ",{a}"),
            None => Ok(()),
        }
    }
}

impl FromStr for Gains {
    type Err = String;
    /// Parses `KS,BETA1,ALPHA2` or `KS,BETA1,ALPHA2,ALPHA1` (RISE's gains); every value must be
    /// a finite number. The numbers are read by [`GainValues`], which the other controllers'
    /// gains go through too.
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        let v = s.parse::<GainValues>()?.0;
        if v.len() != 3 && v.len() != 4 {
            return Err(format!(
                "expected three gains KS,BETA1,ALPHA2 (or four, with ALPHA1), got {} value(s) in '{s}'",
                v.len()
            ));
        }
        Ok(Gains::from_slice(&v))
    }
}

/// Controller settings that are not tuned: α1 = a·I (the paper never gives `a`), and how the
/// controller meets a real arm: torque limits, anti-windup, a sample period.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// The scalar a of α1 = a·I (eq. 6).
    pub alpha1: f64,
    /// Per-joint torque limits L [N m]: the arm receives clamp(τ, −L, L). Absent: no limit
    /// (the paper's). ν integrates as in eq. (8) regardless, unless `anti_windup` says
    /// otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_limit: Option<[f64; 3]>,
    /// What ν does while a joint's torque is clamped.
    #[serde(skip_serializing_if = "AntiWindup::is_none")]
    pub anti_windup: AntiWindup,
    /// Sample period Ts \[s\] of a zero-order-hold controller, a whole multiple of dt. Absent:
    /// the law is evaluated continuously, at every RK4 stage (the paper's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_period: Option<f64>,
    /// What is held over a sample period: the torque (the default), or the setpoint.
    #[serde(skip_serializing_if = "Hold::is_torque")]
    pub hold: Hold,
    /// The control law: `rise` (the paper's), `pd`, `smc`, `smc-sat` or `position`
    /// (`model::controller`).
    #[serde(skip_serializing_if = "Kind::is_rise")]
    pub kind: Kind,
    /// PD's search box (Kp, Kd); absent: [`Kind::default_box`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pd: Option<KindBox>,
    /// The position servo's search box (kp, kv).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position: Option<KindBox>,
    /// SMC's search box (λ, k, η).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub smc: Option<KindBox>,
    /// SMC-sat's search box (λ, k, η, φ).
    #[serde(rename = "smc-sat", skip_serializing_if = "Option::is_none")]
    pub smc_sat: Option<KindBox>,
}

/// What ν does on a joint whose torque is clamped by `torque_limit`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AntiWindup {
    /// ν integrates as in eq. (8) whatever the limit does.
    #[default]
    None,
    /// Conditional integration: on a clamped joint, ν̇_j is held at 0 while it would push τ_j
    /// further into the limit (same sign as τ_j).
    Conditional,
}

impl AntiWindup {
    fn is_none(&self) -> bool {
        *self == AntiWindup::None
    }
}

/// What a sampled controller holds between its samples (`controller.hold`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Hold {
    /// The torque computed at the sample (a zero-order hold on τ: a digital controller that
    /// commands torques).
    #[default]
    Torque,
    /// q_d and q̇_d of the sample; the feedback on q and q̇ is continuous, evaluated at every
    /// RK4 stage: a drive that closes its loop internally on a setpoint streamed at the sample
    /// rate, as MuJoCo's actuators do with ctrl held over a step.
    Setpoint,
}

impl Hold {
    fn is_torque(&self) -> bool {
        *self == Hold::Torque
    }

    /// The refusal of a held setpoint without a sample period.
    pub fn needs_period() -> Error {
        Error::config(
            "controller.hold = \"setpoint\" needs sample_period: the setpoint is held over each sample period",
        )
    }
}

impl Default for ControllerParams {
    fn default() -> Self {
        ControllerParams {
            alpha1: 5.0,
            torque_limit: None,
            anti_windup: AntiWindup::None,
            sample_period: None,
            hold: Hold::Torque,
            kind: Kind::Rise,
            pd: None,
            position: None,
            smc: None,
            smc_sat: None,
        }
    }
}

impl ControllerParams {
    /// The paper's controller with α1 = `alpha1`·I.
    pub fn with_alpha1(alpha1: f64) -> Self {
        ControllerParams {
            alpha1,
            ..ControllerParams::default()
        }
    }

    /// Refuses an α1 scalar that is not a finite number > 0 (eq. 6 needs α1 positive), torque
    /// limits that are not finite numbers > 0, anti-windup without limits, and a sample period
    /// that is not a finite number > 0 (that it is a multiple of dt within the horizon is the
    /// closed loop's check).
    pub fn validate(&self) -> Result<()> {
        if !self.alpha1.is_finite() || self.alpha1 <= 0.0 {
            return Err(Error::config(format!(
                "alpha1 must be a finite number > 0, got {}",
                self.alpha1
            )));
        }
        if let Some(l) = self.torque_limit {
            if let Some(v) = l.iter().find(|v| !v.is_finite() || **v <= 0.0) {
                return Err(Error::config(format!(
                    "torque_limit: every limit must be a finite number > 0 N m, got {v}"
                )));
            }
        } else if self.anti_windup != AntiWindup::None {
            return Err(Error::config(
                "anti_windup needs torque_limit: without limits nothing is clamped",
            ));
        }
        if let Some(ts) = self.sample_period {
            if !ts.is_finite() || ts <= 0.0 {
                return Err(Error::config(format!(
                    "sample_period must be a finite number > 0 s, got {ts}"
                )));
            }
        } else if self.hold == Hold::Setpoint {
            return Err(Hold::needs_period());
        }
        for (kind, b) in [
            (Kind::Pd, &self.pd),
            (Kind::Position, &self.position),
            (Kind::Smc, &self.smc),
            (Kind::SmcSat, &self.smc_sat),
        ] {
            if let Some(b) = b {
                check_box(kind, b)?;
            }
        }
        Ok(())
    }

    /// The search box of the controller's kind: its `[controller.<kind>]` table, or the
    /// kind's default (RISE's is `[pso]`'s and is not asked here).
    pub fn kind_box(&self) -> (Vec<f64>, Vec<f64>) {
        let given = match self.kind {
            Kind::Rise => None,
            Kind::Pd => self.pd.as_ref(),
            Kind::Position => self.position.as_ref(),
            Kind::Smc => self.smc.as_ref(),
            Kind::SmcSat => self.smc_sat.as_ref(),
        };
        match given {
            Some(b) => (b.lower.clone(), b.upper.clone()),
            None => self.kind.default_box(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_parse() {
        assert_eq!("1,2,3".parse::<Gains>().unwrap(), Gains::new(1.0, 2.0, 3.0));
        assert_eq!(
            " 1.5, 2e1 ,3".parse::<Gains>().unwrap(),
            Gains::new(1.5, 20.0, 3.0)
        );
        assert!("1,2".parse::<Gains>().is_err());
        assert_eq!(
            "1,2,3,4".parse::<Gains>().unwrap(),
            Gains::new(1.0, 2.0, 3.0).with_alpha1(4.0)
        );
        assert!("1,2,3,4,5".parse::<Gains>().is_err());
        assert!("1,x,3".parse::<Gains>().is_err());
        assert!("1,NaN,3".parse::<Gains>().is_err());
        assert!("1,inf,3".parse::<Gains>().is_err());
    }
}
