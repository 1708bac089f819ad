//! The RISE feedback controller of Section III, eqs. (5)–(8).
//!
//! e1 = q_d − q (5), e2 = ė1 + α1 e1 (6), and the control law (8) written with its integral as
//! a state ν: τ = (ks+1)(e2 − e2(0)) + ν, ν̇ = (ks+1) α2 e2 + β1 sgn(e2), ν(0) = 0.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::controller::{check_box, GainValues, Kind, KindBox};
use crate::model::real::{each, Real};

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
    /// The control law: `rise` (the paper's), `pd`, `smc` or `smc-sat` (`model::controller`).
    #[serde(skip_serializing_if = "Kind::is_rise")]
    pub kind: Kind,
    /// PD's search box (Kp, Kd); absent: [`Kind::default_box`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pd: Option<KindBox>,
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

impl Default for ControllerParams {
    fn default() -> Self {
        ControllerParams {
            alpha1: 5.0,
            torque_limit: None,
            anti_windup: AntiWindup::None,
            sample_period: None,
            kind: Kind::Rise,
            pd: None,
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
        }
        for (kind, b) in [
            (Kind::Pd, &self.pd),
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
            Kind::Smc => self.smc.as_ref(),
            Kind::SmcSat => self.smc_sat.as_ref(),
        };
        match given {
            Some(b) => (b.lower.clone(), b.upper.clone()),
            None => self.kind.default_box(),
        }
    }
}

/// The control law of one particle (or of a lane group), its constants fixed at t = 0.
#[derive(Clone, Copy, Debug, Default)]
pub struct RiseLaw<T> {
    /// ks + 1.
    pub ks1: T,
    /// The scalar a of α1 = a·I (eq. 6).
    pub alpha1: T,
    /// α2 (eqs. 7–8).
    pub alpha2: T,
    /// β1, the gain of the sign term (eq. 8).
    pub beta1: T,
    /// e2(0), subtracted so that τ(0) = 0.
    pub e2_0: [T; 3],
}

/// Position and filtered tracking errors, eqs. (5)–(6).
#[derive(Clone, Copy, Debug)]
pub struct Errors<T> {
    /// e1 = q_d − q \[rad\] (eq. 5).
    pub e1: [T; 3],
    /// e2 = ė1 + α1 e1 [rad/s] (eq. 6).
    pub e2: [T; 3],
}

/// e1 and e2 (eqs. 5–6) of the state (q, q̇) against the reference (q_d, q̇_d), with α1 =
/// `alpha1`·I.
#[inline(always)]
pub fn errors<T: Real>(
    alpha1: T,
    qd: &[T; 3],
    qd_dot: &[T; 3],
    q: &[T; 3],
    qdot: &[T; 3],
) -> Errors<T> {
    let e1: [T; 3] = each(|j| qd[j] - q[j]);
    let e2 = each(|j| {
        let e1_dot = qd_dot[j] - qdot[j];
        e1_dot + alpha1 * e1[j]
    });
    Errors { e1, e2 }
}

impl<T: Real> RiseLaw<T> {
    /// The law of `gains` (ks, beta1, alpha2 per lane) started from e2(0).
    pub fn new(ks: T, beta1: T, alpha2: T, alpha1: T, e2_0: [T; 3]) -> Self {
        RiseLaw {
            ks1: ks + T::splat(1.0),
            alpha1,
            alpha2,
            beta1,
            e2_0,
        }
    }

    /// τ = (ks+1)(e2 − e2(0)) + ν  (eq. 8).
    #[inline(always)]
    pub fn torque(&self, e2: &[T; 3], nu: &[T; 3]) -> [T; 3] {
        each(|j| self.ks1 * (e2[j] - self.e2_0[j]) + nu[j])
    }

    /// ν̇ = (ks+1) α2 e2 + β1 sgn(e2)  (the integrand of eq. 8).
    #[inline(always)]
    pub fn nu_dot(&self, e2: &[T; 3]) -> [T; 3] {
        each(|j| self.ks1 * self.alpha2 * e2[j] + self.beta1 * e2[j].sgn())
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
