//! What a robot read from its URDF is asked to do, as [`super::scenario`] is the paper arm's:
//! the desired trajectory of its N joints ([`ChainDesired`]: one sinusoid per joint,
//! [`JointSinusoids`], or splines through sampled angles, [`JointSamples`]), the disturbance
//! τ_d, the offsets of the initial state ([`JointOffsets`]), the sensor noise of a sampled
//! controller ([`JointNoise`]), the horizon and the step ([`ChainTask`]).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::model::chain::{ChainModel, JointKind};
use crate::model::scenario::{Integrator, Start, MAX_STEPS};
use crate::model::spline::CubicSpline;
use crate::model::trajectory::parse_samples;

/// Per-joint offsets of the initial state from the start (`[scenario.initial_offset]`, a
/// perturbed plant's q(0) and q̇(0) offsets); an empty list is no offset.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointOffsets {
    /// Added to q(0) \[rad, m\].
    pub q: Vec<f64>,
    /// Added to q̇(0) [rad/s, m/s].
    pub qdot: Vec<f64>,
}

impl JointOffsets {
    pub(crate) fn add(&mut self, dq: &[f64], dqdot: &[f64], n: usize) {
        for (v, d) in [(&mut self.q, dq), (&mut self.qdot, dqdot)] {
            if d.is_empty() {
                continue;
            }
            v.resize(n, 0.0);
            for (x, y) in v.iter_mut().zip(d) {
                *x += y;
            }
        }
    }

    pub(crate) fn validate(&self, name: &str, n: usize) -> Result<()> {
        for (key, v) in [("q", &self.q), ("qdot", &self.qdot)] {
            if !v.is_empty() {
                joint_list(name, key, v, n)?;
            }
        }
        Ok(())
    }
}

/// Sensor noise on what a sampled controller measures (`[scenario.noise]` of a URDF robot):
/// zero-mean Gaussians of standard deviation σ per joint, drawn once per plant from `seed`
/// (stream = the plant's index in an uncertainty set), the same for every gain set.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointNoise {
    /// σ on each measured joint position (empty: none).
    #[serde(default)]
    pub q: Vec<f64>,
    /// σ on each measured joint velocity (empty: none).
    #[serde(default)]
    pub qdot: Vec<f64>,
    /// Seed of the realization.
    #[serde(default)]
    pub seed: u64,
    /// The plant's index in an uncertainty set.
    #[serde(skip)]
    pub stream: u64,
}

impl JointNoise {
    /// The realization of samples 0..count, laid out for a loop of capacity `cap` ≥ n: per
    /// sample n_q of `cap` joints, then n_q̇ (the padding 0).
    pub(crate) fn realization(&self, n: usize, cap: usize, count: usize) -> Vec<f64> {
        let sigma: Vec<f64> = (0..2 * n)
            .map(|i| {
                let v = if i < n { &self.q } else { &self.qdot };
                v.get(i % n).copied().unwrap_or(0.0)
            })
            .collect();
        let flat = crate::model::noise::gaussian_samples(&sigma, self.seed, self.stream, count);
        let mut out = vec![0.0; count * 2 * cap];
        for (k, s) in flat.chunks_exact(2 * n).enumerate() {
            out[k * 2 * cap..k * 2 * cap + n].copy_from_slice(&s[..n]);
            out[k * 2 * cap + cap..k * 2 * cap + cap + n].copy_from_slice(&s[n..]);
        }
        out
    }

    pub(crate) fn validate(&self, n: usize) -> Result<()> {
        for (key, v) in [("q", &self.q), ("qdot", &self.qdot)] {
            if !v.is_empty() {
                joint_count("scenario.noise", key, v, n)?;
            }
            if let Some(x) = v.iter().find(|x| !x.is_finite() || **x < 0.0) {
                return Err(Error::config(format!(
                    "scenario.noise: every standard deviation must be a finite number >= 0, got {x}"
                )));
            }
        }
        Ok(())
    }
}

/// One sinusoid per joint plus an offset: `offset_j + amplitude_j sin(frequency_j t + phase_j)`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSinusoids {
    /// Amplitude per joint (\[rad\] or \[m\] for q_d, [N m] or \[N\] for τ_d).
    pub amplitude: Vec<f64>,
    /// Angular frequency per joint [rad/s].
    pub frequency: Vec<f64>,
    /// Phase per joint \[rad\].
    pub phase: Vec<f64>,
    /// Offset per joint.
    pub offset: Vec<f64>,
}

impl JointSinusoids {
    /// Value and time derivative of joint j at t.
    #[inline]
    pub(crate) fn eval(&self, j: usize, t: f64) -> (f64, f64) {
        let (s, c) = (self.frequency[j] * t + self.phase[j]).sin_cos();
        (
            self.offset[j] + self.amplitude[j] * s,
            self.amplitude[j] * self.frequency[j] * c,
        )
    }

    /// The default desired trajectory of a chain: q_d,j = c_j + A_j sin t, inside the joint's
    /// position limits (lo, hi): c = 0 and A = min(0.5, 0.4·min(hi, −lo)) when lo < 0 < hi,
    /// else c = (lo + hi)/2 and A = min(0.5, 0.2·(hi − lo)); without limits c = 0 and A = 0.5
    /// (0.05 for a prismatic joint).
    pub fn default_for(model: &ChainModel) -> JointSinusoids {
        let n = model.joints();
        let mut s = JointSinusoids {
            amplitude: vec![0.0; n],
            frequency: vec![1.0; n],
            phase: vec![0.0; n],
            offset: vec![0.0; n],
        };
        for (j, b) in model.bodies.iter().enumerate() {
            let cap: f64 = match b.kind {
                JointKind::Revolute => 0.5,
                JointKind::Prismatic => 0.05,
            };
            match b.limits {
                Some((lo, hi)) if lo < 0.0 && 0.0 < hi => {
                    s.amplitude[j] = cap.min(0.4 * hi.min(-lo));
                }
                Some((lo, hi)) if lo < hi => {
                    s.offset[j] = 0.5 * (lo + hi);
                    s.amplitude[j] = cap.min(0.2 * (hi - lo));
                }
                _ => s.amplitude[j] = cap,
            }
        }
        s
    }

    /// Refuses lists that are not N long or numbers that are not finite.
    pub fn validate(&self, name: &str, n: usize) -> Result<()> {
        for (key, v) in [
            ("amplitude", &self.amplitude),
            ("frequency", &self.frequency),
            ("phase", &self.phase),
            ("offset", &self.offset),
        ] {
            joint_list(name, key, v, n)?;
        }
        Ok(())
    }
}

/// Sampled desired angles of N joints (a CSV file `t,q1,..,qN`): C² not-a-knot cubic splines,
/// the paper arm's [`CubicSpline`] on three joints at a time.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSamples {
    /// Joints 3k, 3k+1, 3k+2 in spline k (the last one's spare columns repeat its last joint).
    splines: Vec<CubicSpline>,
    /// The file read.
    pub file: PathBuf,
}

impl JointSamples {
    /// The splines through the samples of `file` for `n` joints; one-line errors naming the
    /// file and, where there is one, the line.
    pub fn read(file: &Path, n: usize) -> Result<JointSamples> {
        let bad = |m: String| Error::config(format!("trajectory file {}: {m}", file.display()));
        let text = std::fs::read_to_string(file)
            .map_err(|e| Error::io("cannot read trajectory file", file, e))?;
        let (t, q) = parse_samples(&text, n).map_err(bad)?;
        let splines = (0..n.div_ceil(3))
            .map(|k| {
                let col = |i: usize| q[(3 * k + i).min(n - 1)].clone();
                CubicSpline::new(t.clone(), [col(0), col(1), col(2)]).map_err(|e| match e {
                    Error::Config(m) => bad(m),
                    e => e,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(JointSamples {
            splines,
            file: file.to_path_buf(),
        })
    }

    /// q_d,j and q̇_d,j at t.
    #[inline]
    pub(crate) fn eval(&self, j: usize, t: f64) -> (f64, f64) {
        let (q, dq) = self.splines[j / 3].eval(t);
        (q[j % 3], dq[j % 3])
    }

    /// Refuses samples that do not cover [0, `horizon`].
    pub(crate) fn validate(&self, horizon: f64) -> Result<()> {
        let times = self.splines[0].times();
        let (first, last) = (times[0], times[times.len() - 1]);
        if first > 0.0 || last < horizon {
            return Err(Error::config(format!(
                "scenario.desired: trajectory file {} covers t = {first} .. {last} s, not the whole horizon 0 .. {horizon} s",
                self.file.display()
            )));
        }
        Ok(())
    }
}

/// A chain's desired trajectory: one sinusoid per joint, or samples from a CSV file.
#[derive(Clone, Debug, PartialEq)]
pub enum ChainDesired {
    /// q_d,j = offset_j + amplitude_j sin(frequency_j t + phase_j).
    Sinusoids(JointSinusoids),
    /// Splines through sampled angles.
    Samples(JointSamples),
}

impl ChainDesired {
    /// q_d,j and q̇_d,j at t.
    #[inline]
    pub(crate) fn eval(&self, j: usize, t: f64) -> (f64, f64) {
        match self {
            ChainDesired::Sinusoids(s) => s.eval(j, t),
            ChainDesired::Samples(s) => s.eval(j, t),
        }
    }
}

/// What a chain is asked to do.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainTask {
    /// Horizon T \[s\].
    pub horizon: f64,
    /// RK4 step dt \[s\], also the MRSE's sampling period.
    pub dt: f64,
    /// q(0) = q̇(0) = 0, or on the trajectory.
    pub start: Start,
    /// q_d(t).
    pub desired: ChainDesired,
    /// τ_d(t) (None: no disturbance).
    pub disturbance: Option<JointSinusoids>,
    /// Added to the start's q(0) and q̇(0).
    pub initial_offset: JointOffsets,
    /// Noise on what a sampled controller measures (None: exact measurements).
    pub noise: Option<JointNoise>,
    /// A run is diverged once a state component exceeds this in magnitude.
    pub divergence_bound: f64,
    /// How each step is integrated.
    pub integrator: Integrator,
}

impl ChainTask {
    /// Refuses lists that are not N long, samples that do not cover the horizon, a horizon
    /// that is not a whole number of steps or a bound that is not > 0; the steps T/dt.
    pub(crate) fn validate(&self, n: usize) -> Result<f64> {
        match &self.desired {
            ChainDesired::Sinusoids(s) => s.validate("scenario.desired", n)?,
            ChainDesired::Samples(s) => s.validate(self.horizon)?,
        }
        if let Some(d) = &self.disturbance {
            d.validate("scenario.disturbance", n)?;
        }
        self.initial_offset.validate("scenario.initial_offset", n)?;
        let (t, dt) = (self.horizon, self.dt);
        if !(t.is_finite() && t > 0.0 && dt.is_finite() && dt > 0.0 && dt <= t) {
            return Err(Error::config(format!(
                "scenario.horizon ({t}) and scenario.dt ({dt}) must be finite, > 0, dt <= horizon"
            )));
        }
        let steps = (t / dt).round();
        if (steps * dt - t).abs() > 1e-9 * t || steps > MAX_STEPS as f64 {
            return Err(Error::config(format!(
                "scenario.horizon ({t}) must be a whole number of steps dt ({dt}), at most {MAX_STEPS}"
            )));
        }
        if self.divergence_bound.is_nan() || self.divergence_bound <= 0.0 {
            return Err(Error::config("scenario.divergence_bound must be > 0"));
        }
        Ok(steps)
    }
}

/// Refuses `name.key` unless it holds one value per joint of `n`.
fn joint_count(name: &str, key: &str, v: &[f64], n: usize) -> Result<()> {
    if v.len() != n {
        return Err(Error::config(format!(
            "{name}.{key} has {} values for a robot of {n} joints",
            v.len()
        )));
    }
    Ok(())
}

/// Refuses `name.key` unless it holds one finite number per joint of `n`.
fn joint_list(name: &str, key: &str, v: &[f64], n: usize) -> Result<()> {
    joint_count(name, key, v, n)?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err(Error::config(format!(
            "{name}.{key}: every number must be finite"
        )));
    }
    Ok(())
}
