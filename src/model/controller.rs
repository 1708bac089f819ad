//! The controllers a PSO can tune on the same arm, each model-free like RISE (it knows only q,
//! q̇ and q_d), each with its own gain vector and search box (`controller.kind`):
//!
//! - `rise` (the paper's, eqs. 5–8): (ks, β1, α2), α1 fixed or tuned as a fourth gain;
//! - `pd`: τ = Kp e1 + Kd ė1 (Kp, Kd scalar per joint, as RISE's gains are);
//! - `smc`: s = ė1 + λ e1, τ = k s + η sgn(s) (λ, k, η);
//! - `smc-sat`: the boundary-layer form, τ = k s + η sat(s/φ), sat = clamp to [−1, 1]
//!   (λ, k, η, φ).
//!
//! The PD and sliding-mode laws have no state of their own: between samples or stages the
//! torque is a function of the measured error alone.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::real::{each, Real};
use crate::model::rise::Gains;
use crate::pso::PsoSettings;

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
}

impl Kind {
    /// Whether this is the paper's RISE.
    pub fn is_rise(&self) -> bool {
        *self == Kind::Rise
    }

    /// Every kind, RISE first.
    pub const ALL: [Kind; 4] = [Kind::Rise, Kind::SmcSat, Kind::Smc, Kind::Pd];

    /// The name the configuration and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Rise => "rise",
            Kind::Pd => "pd",
            Kind::Smc => "smc",
            Kind::SmcSat => "smc-sat",
        }
    }

    /// The names of the kind's gains, in the order of its gain vector (RISE: without α1).
    pub fn gain_names(self) -> &'static [&'static str] {
        match self {
            Kind::Rise => &["ks", "beta1", "alpha2"],
            Kind::Pd => &["kp", "kd"],
            Kind::Smc => &["lambda", "k", "eta"],
            Kind::SmcSat => &["lambda", "k", "eta", "phi"],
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
    ///   the noise, to 1 rad/s, the trajectory's speed).
    pub fn default_box(self) -> (Vec<f64>, Vec<f64>) {
        match self {
            Kind::Rise => {
                let p = PsoSettings::default();
                (p.lower, p.upper)
            }
            Kind::Pd => (vec![0.0, 0.0], vec![1000.0, 100.0]),
            Kind::Smc => (vec![0.0; 3], vec![30.0, 50.0, 30.0]),
            Kind::SmcSat => (vec![0.0, 0.0, 0.0, 0.001], vec![30.0, 50.0, 30.0, 1.0]),
        }
    }

    /// The override constant `KIND` of `shaders/arm.wgsl`.
    pub fn shader_index(self) -> u32 {
        match self {
            Kind::Rise => 0,
            Kind::Pd => 1,
            Kind::Smc => 2,
            Kind::SmcSat => 3,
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
            .ok_or_else(|| format!("unknown controller '{s}' (expected rise, pd, smc or smc-sat)"))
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

/// A law without a state of its own.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StaticKind {
    /// τ = Kp e1 + Kd ė1.
    #[default]
    Pd,
    /// τ = k s + η sgn(s).
    Smc,
    /// τ = k s + η sat(s/φ).
    SmcSat,
}

impl Kind {
    /// The stateless law of a kind other than RISE.
    pub fn static_kind(self) -> Option<StaticKind> {
        match self {
            Kind::Rise => None,
            Kind::Pd => Some(StaticKind::Pd),
            Kind::Smc => Some(StaticKind::Smc),
            Kind::SmcSat => Some(StaticKind::SmcSat),
        }
    }
}

/// The gains of a stateless law (PD, SMC, SMC-sat) per lane, from a gain set's slots.
#[derive(Clone, Copy, Debug, Default)]
pub struct StaticLaw<T> {
    /// Which law.
    pub kind: StaticKind,
    /// Kp (PD) or λ (SMC).
    pub a: T,
    /// Kd (PD) or k (SMC).
    pub b: T,
    /// η (SMC).
    pub c: T,
    /// 1/φ (SMC-sat).
    pub inv_phi: T,
}

impl<T: Real> StaticLaw<T> {
    /// The law of `kind` with its gains in the slots (ks, beta1, alpha2, alpha1) of a gain set.
    pub fn new(kind: StaticKind, a: T, b: T, c: T, phi: T) -> Self {
        StaticLaw {
            kind,
            a,
            b,
            c,
            inv_phi: T::splat(1.0) / phi,
        }
    }

    /// τ from the (measured) errors e1, ė1.
    #[inline(always)]
    pub fn torque(&self, e1: &[T; 3], e1_dot: &[T; 3]) -> [T; 3] {
        match self.kind {
            StaticKind::Pd => each(|j| self.a * e1[j] + self.b * e1_dot[j]),
            StaticKind::Smc => each(|j| {
                let s = e1_dot[j] + self.a * e1[j];
                self.b * s + self.c * s.sgn()
            }),
            StaticKind::SmcSat => each(|j| {
                let s = e1_dot[j] + self.a * e1[j];
                self.b * s + self.c * (s * self.inv_phi).clamp_abs(T::splat(1.0))
            }),
        }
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
    /// Comma-separated finite numbers, two to four of them.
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
        if v.len() < 2 || v.len() > 4 {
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
