//! What the commands print and write: text tables, CSV and JSON, all with one number format
//! ([`num`]), and the figures.

use std::io::Write;

use serde::Serialize;

use crate::config::Config;
use crate::error::{Error, Result};

pub mod bench;
pub mod compare;
pub mod devices;
pub mod evaluate;
pub mod figures;
pub mod paper;
pub mod robot;
pub mod robust;
pub mod simulate;
pub mod study;
pub mod tune;

/// Gains as a JSON object, by name in the law's order (`{"ks": …, "beta1": …, "alpha2": …}`;
/// per joint `ks_1`, …, `alpha2_N`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GainMap(pub Vec<(String, f64)>);

impl GainMap {
    /// `names` and `values` paired, in order.
    pub fn new<S: ToString>(names: &[S], values: &[f64]) -> GainMap {
        GainMap(
            names
                .iter()
                .map(|n| n.to_string())
                .zip(values.iter().copied())
                .collect(),
        )
    }
}

impl Serialize for GainMap {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (n, v) in &self.0 {
            m.serialize_entry(n, v)?;
        }
        m.end()
    }
}

/// A number as CSV and text print it: shortest round-trip form, `inf` for +∞.
pub fn num(x: f64) -> String {
    format!("{x}")
}

/// `v` as one line of JSON.
pub fn to_json(v: &impl Serialize) -> Result<String> {
    serde_json::to_string(v).map_err(|e| Error::config(format!("cannot serialize: {e}")))
}

/// `v` as one line of JSON with its newline, as printed and written.
pub fn json_line(v: &impl Serialize) -> Result<String> {
    Ok(to_json(v)? + "\n")
}

/// Prints to stdout; a closed pipe is not a crash.
pub fn print_stdout(s: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(s.as_bytes()).and_then(|_| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(Error::io("cannot write", "stdout", e)),
    }
}

/// "tuned in [LO, HI]" when α1 is a fourth tuned gain, else the controller's α1.
pub fn alpha1_label(cfg: &Config) -> String {
    let kind = cfg.controller.kind;
    if !kind.is_rise() {
        return format!("unused (controller {kind})");
    }
    if cfg.pso.lower.len() == 4 {
        format!(
            "tuned in [{}, {}]",
            num(cfg.pso.lower[3]),
            num(cfg.pso.upper[3])
        )
    } else {
        num(cfg.controller.alpha1)
    }
}

/// The line comparing an f32 backend's best cost with the same gains' f64 reference cost.
pub fn f64_check_line(cost: f64, f64_cost: f64) -> String {
    format!(
        "the same gains on the f64 CPU reference: {} (relative difference {:.1e})\n",
        num(f64_cost),
        ((cost - f64_cost) / f64_cost).abs()
    )
}
