//! What the arm is asked to do (Section V): the desired trajectory q_d(t), the disturbance
//! τ_d(t), the initial state, the horizon T and the step dt.
//!
//! τ_d is one sinusoid per joint, `amplitude · sin(frequency · t + phase)`; so is q_d by
//! default, which may also be a sum of sinusoids or a spline through sampled points
//! ([`Desired`]). The defaults are the paper's q_d = [sin t, cos t, sin(t + π/3)] and
//! τ_d = [0.2 sin 2t, 0.1 cos 2t, 0.1 sin t].

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

pub use super::trajectory::{Desired, Sinusoids};
use crate::error::{Error, Result};
use crate::model::noise::Noise;

/// The initial state of the arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Start {
    /// q(0) = q̇(0) = 0, as the paper writes.
    #[default]
    Zero,
    /// q(0) = q_d(0), q̇(0) = q̇_d(0): the arm starts on the trajectory.
    Trajectory,
}

impl Start {
    /// Both initial states, in the order the paper's tables list them.
    pub const ALL: [Start; 2] = [Start::Zero, Start::Trajectory];
    /// The name the configuration and the command line use: `zero` or `trajectory`.
    pub fn name(self) -> &'static str {
        match self {
            Start::Zero => "zero",
            Start::Trajectory => "trajectory",
        }
    }
}

impl fmt::Display for Start {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Start {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s {
            "zero" => Ok(Start::Zero),
            "trajectory" => Ok(Start::Trajectory),
            _ => Err(format!("unknown start '{s}' (expected zero or trajectory)")),
        }
    }
}

/// A `[scenario.disturbance]` table as written: every key optional, a missing one taking the
/// paper's value.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PartialSinusoids {
    amplitude: Option<[f64; 3]>,
    frequency: Option<[f64; 3]>,
    phase: Option<[f64; 3]>,
}

impl PartialSinusoids {
    fn over(self, default: Sinusoids) -> Sinusoids {
        Sinusoids {
            amplitude: self.amplitude.unwrap_or(default.amplitude),
            frequency: self.frequency.unwrap_or(default.frequency),
            phase: self.phase.unwrap_or(default.phase),
        }
    }
}

fn disturbance_or_paper<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Sinusoids, D::Error> {
    Ok(PartialSinusoids::deserialize(d)?.over(Sinusoids::paper_disturbance()))
}

/// How a step of the closed loop is integrated: classic RK4 (the paper's), or one of MuJoCo's
/// first-order integrators, each semi-implicit Euler (q̇ first, then q with the new q̇) with
/// the law evaluated once per step, at its start.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Integrator {
    /// Classic fourth-order Runge–Kutta, the law evaluated at every stage.
    #[default]
    Rk4,
    /// MuJoCo's `Euler`: the joints' viscous damping b taken implicitly, (M + h·diag(b)) q̈ =
    /// the net force at the step's start.
    Euler,
    /// MuJoCo's `implicitfast`: as `Euler`, with the velocity gain kv of the `position` law
    /// taken implicitly too on every joint whose commanded torque is inside its limit,
    /// (M + h·diag(b + kv·[|τ| < L])) q̈ = the net force (Coriolis derivatives left out, as
    /// MuJoCo's "fast" leaves them).
    #[serde(rename = "implicitfast")]
    ImplicitFast,
}

impl Integrator {
    /// The name the configuration uses: `rk4`, `euler` or `implicitfast`.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Rk4 => "rk4",
            Integrator::Euler => "euler",
            Integrator::ImplicitFast => "implicitfast",
        }
    }

    /// The override constant `INTEGRATOR` of `shaders/chain.wgsl`.
    pub fn shader_index(self) -> u32 {
        match self {
            Integrator::Rk4 => 0,
            Integrator::Euler => 1,
            Integrator::ImplicitFast => 2,
        }
    }

    /// Whether this is RK4 (the default, left out of the reports).
    pub fn is_rk4(&self) -> bool {
        *self == Integrator::Rk4
    }

    /// The integrator of an MJCF file's `<option integrator>` (`Euler` where absent, as in
    /// MuJoCo), and a note where it is read as another: MuJoCo's `implicit` is run as
    /// `implicitfast`, which leaves out the Coriolis derivatives `implicit` takes implicitly
    /// (the reports show both: the robot's integrator as written, the settings' as run).
    pub fn of_mjcf(written: &str) -> std::result::Result<(Integrator, Option<String>), String> {
        match written {
            "Euler" => Ok((Integrator::Euler, None)),
            "RK4" => Ok((Integrator::Rk4, None)),
            "implicitfast" => Ok((Integrator::ImplicitFast, None)),
            "implicit" => Ok((
                Integrator::ImplicitFast,
                Some(
                    "<option integrator=\"implicit\"> is run as implicitfast: its Coriolis derivatives are left out (give scenario.integrator to choose)"
                        .into(),
                ),
            )),
            other => Err(format!(
                "<option> integrator \"{other}\" is not one of MuJoCo's (Euler, RK4, implicit, implicitfast)"
            )),
        }
    }
}

impl fmt::Display for Integrator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Integrator {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s {
            "rk4" => Ok(Integrator::Rk4),
            "euler" => Ok(Integrator::Euler),
            "implicitfast" => Ok(Integrator::ImplicitFast),
            _ => Err(format!(
                "unknown integrator '{s}' (expected rk4, euler or implicitfast)"
            )),
        }
    }
}

/// An offset of the initial state \[rad\], [rad/s].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialOffset {
    /// Added to q(0) \[rad\].
    pub q: [f64; 3],
    /// Added to q̇(0) [rad/s].
    pub qdot: [f64; 3],
}

/// The scenario of Section V with every choice the paper leaves open made explicit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Horizon T \[s\].
    pub horizon: f64,
    /// RK4 step dt \[s\]; also the sampling period of the MRSE (eq. 10).
    pub dt: f64,
    /// The initial state: the paper's q(0) = q̇(0) = 0, or on the trajectory.
    pub start: Start,
    /// Added to the initial state `start` chooses (zero in the paper).
    pub initial_offset: InitialOffset,
    /// Desired trajectory q_d(t): one sinusoid per joint (a key missing from its table keeps
    /// the paper's value), a sum of sinusoids per joint, or a spline through a file's points.
    pub desired: Desired,
    /// Disturbance τ_d(t), entering as M q̈ + C q̇ + G + τ_d = τ (eq. 1); a key missing from
    /// its table keeps the paper's value.
    #[serde(deserialize_with = "disturbance_or_paper")]
    pub disturbance: Sinusoids,
    /// A run is diverged once any state component (q, q̇ or ν) exceeds this in magnitude or
    /// stops being finite. A bound well inside f32's range makes the verdict the same in f32 and
    /// f64.
    pub divergence_bound: f64,
    /// Gaussian noise on what a sampled controller measures (absent: exact measurements).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise: Option<Noise>,
    /// How each step is integrated (RK4 unless given; an MJCF robot's `<option integrator>`).
    #[serde(skip_serializing_if = "Integrator::is_rk4")]
    pub integrator: Integrator,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            horizon: 10.0,
            dt: 1e-3,
            start: Start::Zero,
            initial_offset: InitialOffset::default(),
            desired: Desired::paper(),
            disturbance: Sinusoids::paper_disturbance(),
            divergence_bound: 1e6,
            noise: None,
            integrator: Integrator::Rk4,
        }
    }
}

/// Largest number of steps a scenario may ask for.
pub const MAX_STEPS: u64 = 1_000_000_000;

impl Scenario {
    /// Refuses a horizon or step that is not finite and > 0, a step over the horizon, a
    /// horizon that is not a whole number of steps or more than [`MAX_STEPS`] of them, a
    /// divergence bound outside (0, 1e30], non-finite offsets or sinusoids, and a desired
    /// trajectory that is ill-formed or (from a file) does not cover [0, T]
    /// ([`Desired::validate`]).
    pub fn validate(&self) -> Result<()> {
        if !self.horizon.is_finite() || self.horizon <= 0.0 {
            return Err(Error::config(format!(
                "horizon must be a finite number > 0, got {}",
                self.horizon
            )));
        }
        if !self.dt.is_finite() || self.dt <= 0.0 {
            return Err(Error::config(format!(
                "dt must be a finite number > 0, got {}",
                self.dt
            )));
        }
        if self.dt > self.horizon {
            return Err(Error::config(format!(
                "dt ({}) must not exceed the horizon ({})",
                self.dt, self.horizon
            )));
        }
        let n = self.horizon / self.dt;
        if n.round() > MAX_STEPS as f64 {
            return Err(Error::config(format!(
                "horizon/dt = {n:.0} steps exceeds the limit of {MAX_STEPS}"
            )));
        }
        if (n - n.round()).abs() > 1e-6 * n.max(1.0) {
            return Err(Error::config(format!(
                "horizon ({}) is not a whole number of steps dt ({}): {n} steps",
                self.horizon, self.dt
            )));
        }
        if !self.divergence_bound.is_finite()
            || self.divergence_bound <= 0.0
            || self.divergence_bound > 1e30
        {
            return Err(Error::config(format!(
                "divergence_bound must be in (0, 1e30], got {}",
                self.divergence_bound
            )));
        }
        if self
            .initial_offset
            .q
            .iter()
            .chain(&self.initial_offset.qdot)
            .any(|x| !x.is_finite())
        {
            return Err(Error::config("initial_offset: every number must be finite"));
        }
        self.desired.validate(self.horizon)?;
        self.disturbance.validate("disturbance")?;
        Ok(())
    }

    /// N = T/dt, the number of RK4 steps and of MRSE samples.
    pub fn steps(&self) -> u64 {
        (self.horizon / self.dt).round() as u64
    }

    /// The reference the controller and the plant see at time t.
    #[inline]
    pub fn reference(&self, t: f64) -> Reference {
        let (qd, qd_dot) = self.desired.eval(t);
        let (tau_d, _) = self.disturbance.eval(t);
        Reference { qd, qd_dot, tau_d }
    }

    /// Initial [q, q̇]: the start's plus the offset.
    pub fn initial_state(&self) -> ([f64; 3], [f64; 3]) {
        let (q, qdot) = match self.start {
            Start::Zero => ([0.0; 3], [0.0; 3]),
            Start::Trajectory => self.desired.eval(0.0),
        };
        let o = &self.initial_offset;
        (
            std::array::from_fn(|j| q[j] + o.q[j]),
            std::array::from_fn(|j| qdot[j] + o.qdot[j]),
        )
    }
}

/// q_d, q̇_d and τ_d at one instant: the same for every particle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reference {
    /// Desired joint angles q_d \[rad\].
    pub qd: [f64; 3],
    /// Desired joint velocities q̇_d [rad/s].
    pub qd_dot: [f64; 3],
    /// Disturbance torques τ_d [N m] (eq. 1).
    pub tau_d: [f64; 3],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_reference_values() {
        let s = Scenario::default();
        let t = 0.7;
        let r = s.reference(t);
        let pi3 = std::f64::consts::FRAC_PI_3;
        let want_qd = [t.sin(), t.cos(), (t + pi3).sin()];
        let want_dqd = [t.cos(), -t.sin(), (t + pi3).cos()];
        let want_tau = [0.2 * (2.0 * t).sin(), 0.1 * (2.0 * t).cos(), 0.1 * t.sin()];
        for j in 0..3 {
            assert!((r.qd[j] - want_qd[j]).abs() < 1e-15);
            assert!((r.qd_dot[j] - want_dqd[j]).abs() < 1e-15);
            assert!((r.tau_d[j] - want_tau[j]).abs() < 1e-15);
        }
    }

    #[test]
    fn validation_refuses_bad_steps() {
        let with = |horizon: f64, dt: f64| Scenario {
            horizon,
            dt,
            ..Scenario::default()
        };
        for (t, dt) in [
            (10.0, 0.0),
            (10.0, 20.0),
            (10.0, 0.003),
            (10.0, f64::NAN),
            (-1.0, 1e-3),
        ] {
            assert!(with(t, dt).validate().is_err(), "T={t} dt={dt}");
        }
        assert!(with(10.0, 1e-3).validate().is_ok());
        assert_eq!(with(10.0, 1e-3).steps(), 10_000);
    }
}
