//! Tuned gains out to where they run: the law a tune found, as plain data ([`TunedLaw`]), and
//! its three writers, each a pure function of it: a ros2_control parameter file
//! ([`ros2`]), the robot's MJCF with its actuators' gains replaced ([`mjcf`]), and a C99
//! header that runs the sampled law ([`c`]). `ops::export` builds the [`TunedLaw`] from a tune
//! result and writes the file.

use std::fmt;
use std::str::FromStr;

use crate::model::controller::{Hold, Kind};
use crate::model::scenario::Integrator;

pub mod c;
pub mod mjcf;
pub mod ros2;

/// Where an export goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// A `joint_trajectory_controller` parameter file (YAML) for an effort interface.
    Ros2Control,
    /// The robot's MJCF with its actuators' gains replaced.
    Mjcf,
    /// A C99 header implementing the sampled law.
    C,
}

impl Format {
    /// Every format.
    pub const ALL: [Format; 3] = [Format::Ros2Control, Format::Mjcf, Format::C];

    /// The name the command line uses.
    pub fn name(self) -> &'static str {
        match self {
            Format::Ros2Control => "ros2-control",
            Format::Mjcf => "mjcf",
            Format::C => "c",
        }
    }

    /// The file extension of its output (without the dot).
    pub fn extension(self) -> &'static str {
        match self {
            Format::Ros2Control => "yaml",
            Format::Mjcf => "xml",
            Format::C => "h",
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Format {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Format::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| {
                format!("unknown export format '{s}' (expected ros2-control, mjcf or c)")
            })
    }
}

/// The controller's settings beside its gains, as the closed loop runs them.
#[derive(Clone, Debug, PartialEq)]
pub struct LawSettings {
    /// Per joint, the torque limit L (∞: that joint unlimited); None: no limits.
    pub limit: Option<Vec<f64>>,
    /// Conditional anti-windup on clamped joints (RISE's ν).
    pub anti_windup: bool,
    /// The sample period of a zero-order-hold controller \[s\] (None: continuous control).
    pub sample_period: Option<f64>,
    /// What is held between samples.
    pub hold: Hold,
    /// The simulation's step \[s\].
    pub dt: f64,
    /// The simulation's integrator.
    pub integrator: Integrator,
}

/// The law a tune found, as the simulation ran it: everything an export writes.
#[derive(Clone, Debug, PartialEq)]
pub struct TunedLaw {
    /// The robot's name.
    pub robot: String,
    /// The moving joints' names, base to tip.
    pub joints: Vec<String>,
    /// The control law.
    pub kind: Kind,
    /// Per joint, the kind's gains in its order ([`Kind::gain_names`]; RISE: ks, β1, α2).
    pub gains: Vec<Vec<f64>>,
    /// Per joint, the a of α1 (RISE; the SMC's λ is a gain).
    pub alpha1: Vec<f64>,
    /// Its limits, sampling, step and integrator.
    pub settings: LawSettings,
    /// Where it came from, for the files' first comment: the tune result's path and the
    /// rise-pso version that tuned it.
    pub provenance: String,
}

impl TunedLaw {
    /// The joint count N.
    pub fn n(&self) -> usize {
        self.joints.len()
    }

    /// Gain `k` of the kind's gains (in [`Kind::gain_names`]' order) on each joint.
    pub fn gain(&self, k: usize) -> Vec<f64> {
        self.gains.iter().map(|g| g[k]).collect()
    }

    /// L of joint j (∞ where there is none).
    pub fn limit_of(&self, j: usize) -> f64 {
        self.settings.limit.as_ref().map_or(f64::INFINITY, |l| l[j])
    }

    /// Whether any joint is limited.
    pub fn limited(&self) -> bool {
        self.settings
            .limit
            .as_ref()
            .is_some_and(|l| l.iter().any(|v| v.is_finite()))
    }
}

/// `x` as a number literal C, YAML and XML all read back to the same f64 (Rust's shortest
/// round-trip form, `1.0` or `2.5e-7`); non-finite values are the caller's to spell.
pub fn literal(x: f64) -> String {
    format!("{x:?}")
}
