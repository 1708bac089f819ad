//! What a closed-loop run is scored by: the metrics of one run and the weights that make them
//! one fitness (`[cost]` in the configuration).
//!
//! With τ_i the torque the arm receives over step i, from t_{i−1} to t_i = i·dt, i = 1..N
//! (continuous control: the law at the four RK4 stages averaged as RK4 weighs them,
//! (τ1 + 2τ2 + 2τ3 + τ4)/6; sampled control: the torque held over the step, from the last
//! sample at or before t_{i−1}):
//! - `mrse` = (1/N) Σ ‖e1(t_i)‖ (eq. 10);
//! - `rms_tau` = sqrt((1/N) Σ ‖τ_i‖²) [N m];
//! - `peak_tau` = max over i and j of |τ_{i,j}| [N m];
//! - `tv_tau` = (1/T) Σ_{i=1}^{N−1} ‖τ_{i+1} − τ_i‖₁ [N m/s], the chattering index;
//! - `max_e` = max_i ‖e1(t_i)‖ \[rad\].

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The metrics of one closed-loop run; every one is +∞ for a diverged run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Mean ‖e1‖ over the samples (eq. 10) \[rad\].
    pub mrse: f64,
    /// Root mean square of ‖τ‖ over the samples [N m].
    pub rms_tau: f64,
    /// Largest |τ_j| of any joint at any sample [N m].
    pub peak_tau: f64,
    /// Total variation of τ per second [N m/s]: the chattering index.
    pub tv_tau: f64,
    /// Largest ‖e1‖ at any sample \[rad\].
    pub max_e: f64,
}

impl Metrics {
    /// Every metric +∞: a run that left the divergence bound.
    pub const DIVERGED: Metrics = Metrics {
        mrse: f64::INFINITY,
        rms_tau: f64::INFINITY,
        peak_tau: f64::INFINITY,
        tv_tau: f64::INFINITY,
        max_e: f64::INFINITY,
    };

    /// Whether the run stayed within the divergence bound.
    pub fn finite(&self) -> bool {
        self.mrse.is_finite()
    }

    /// The names of the metrics, in the order of [`Metrics::values`].
    pub const NAMES: [&'static str; 5] = ["mrse", "rms_tau", "peak_tau", "tv_tau", "max_e"];

    /// The metrics in the order of [`Metrics::NAMES`].
    pub fn values(&self) -> [f64; 5] {
        [
            self.mrse,
            self.rms_tau,
            self.peak_tau,
            self.tv_tau,
            self.max_e,
        ]
    }

    /// From the order of [`Metrics::NAMES`].
    pub fn from_values(v: [f64; 5]) -> Metrics {
        Metrics {
            mrse: v[0],
            rms_tau: v[1],
            peak_tau: v[2],
            tv_tau: v[3],
            max_e: v[4],
        }
    }
}

/// fitness = mrse·MRSE + rms_tau·rms_tau + tv_tau·tv_tau; the default is the paper's MRSE
/// alone.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Cost {
    /// Weight of the MRSE (eq. 10), per rad.
    pub mrse: f64,
    /// Weight of `rms_tau`, per N m.
    pub rms_tau: f64,
    /// Weight of `tv_tau` (the chattering index), per N m/s.
    pub tv_tau: f64,
}

impl Default for Cost {
    fn default() -> Self {
        Cost {
            mrse: 1.0,
            rms_tau: 0.0,
            tv_tau: 0.0,
        }
    }
}

impl Cost {
    /// Refuses a weight that is not a finite number ≥ 0, and all weights zero.
    pub fn validate(&self) -> Result<()> {
        for (name, w) in [
            ("mrse", self.mrse),
            ("rms_tau", self.rms_tau),
            ("tv_tau", self.tv_tau),
        ] {
            if !w.is_finite() || w < 0.0 {
                return Err(Error::config(format!(
                    "cost.{name} must be a finite number >= 0, got {w}"
                )));
            }
        }
        if self.mrse == 0.0 && self.rms_tau == 0.0 && self.tv_tau == 0.0 {
            return Err(Error::config(
                "the cost weights are all zero: give cost.mrse, cost.rms_tau or cost.tv_tau > 0",
            ));
        }
        Ok(())
    }

    /// Whether this is the paper's cost, the MRSE alone.
    pub fn is_mrse(&self) -> bool {
        *self == Cost::default()
    }

    /// The fitness of a run with these metrics: +∞ when it diverged. With the default weights
    /// this is the MRSE itself, bit for bit (1·x + 0·y + 0·z = x for finite x, y, z).
    pub fn of(&self, m: &Metrics) -> f64 {
        if !m.finite() {
            return f64::INFINITY;
        }
        self.mrse * m.mrse + self.rms_tau * m.rms_tau + self.tv_tau * m.tv_tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_cost_is_the_mrse_bit_for_bit() {
        let m = Metrics {
            mrse: 0.123_456_789,
            rms_tau: 17.5,
            peak_tau: 40.0,
            tv_tau: 1234.5,
            max_e: 1.2,
        };
        assert_eq!(Cost::default().of(&m).to_bits(), m.mrse.to_bits());
        assert_eq!(Cost::default().of(&Metrics::DIVERGED), f64::INFINITY);
        let w = Cost {
            mrse: 2.0,
            rms_tau: 0.5,
            tv_tau: 1e-3,
        };
        assert_eq!(w.of(&m), 2.0 * m.mrse + 0.5 * 17.5 + 1e-3 * 1234.5);
    }

    #[test]
    fn bad_weights_are_refused() {
        for c in [
            Cost {
                mrse: 0.0,
                rms_tau: 0.0,
                tv_tau: 0.0,
            },
            Cost {
                mrse: -1.0,
                ..Cost::default()
            },
            Cost {
                rms_tau: f64::NAN,
                ..Cost::default()
            },
            Cost {
                tv_tau: f64::INFINITY,
                ..Cost::default()
            },
        ] {
            let e = c.validate().unwrap_err().to_string();
            assert!(!e.contains('\n'), "{e}");
        }
        assert!(Cost::default().validate().is_ok());
    }
}
