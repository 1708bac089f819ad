//! The desired trajectory q_d(t) of `[scenario.desired]`, in one of three forms:
//!
//! 1. one sinusoid per joint, `amplitude_j sin(frequency_j t + phase_j)` (the paper's
//!    [sin t, cos t, sin(t + π/3)]): `amplitude = [a1, a2, a3]`, `frequency`, `phase`, each key
//!    optional (a missing one keeps the paper's value);
//! 2. a sum of sinusoids per joint: the same keys, each a list of three lists (one per joint,
//!    the three lists of a joint of one length ≥ 1), e.g.
//!    `amplitude = [[1.0, 0.2], [1.0], [0.5, 0.1]]`; a key left out, or given as three
//!    numbers, is one term per joint;
//! 3. `file = "path.csv"`: sampled angles, a header line `t,q1,q2,q3` then one line
//!    `t,q1,q2,q3` per sample (\[s\], \[rad\]; t strictly increasing, at least 4 lines, covering
//!    [0, T]), interpolated per joint by a C² cubic spline with not-a-knot end conditions
//!    ([`CubicSpline`]), which gives q_d, q̇_d and q̈_d. A relative path is taken from the
//!    config file's folder ([`crate::config::Config::load`]), else from the current directory.
//!    `file` excludes every other key.
//!
//! Forms 1 and 2 take an optional `offset = [o1, o2, o3]` \[rad\] added to q_d (none in the
//! paper; a zero offset adds nothing). The spline of a file is written back (serialized, as in
//! a JSON report's settings or the Python binding's `settings`) as its points,
//! `t = [...]`, `q1 = [...]`, `q2`, `q3`, which load back as the same spline.

use std::path::{Path, PathBuf};

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3};

use crate::error::{Error, Result};
use crate::model::spline::CubicSpline;

mod file;

pub(crate) use file::with_base_dir;
pub use file::{parse_csv, parse_samples};
use file::{read_csv, resolve};

/// One sinusoid per joint: `amplitude[j] · sin(frequency[j] · t + phase[j])`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sinusoids {
    /// Amplitude per joint: \[rad\] for q_d, [N m] for τ_d.
    pub amplitude: [f64; 3],
    /// Angular frequency [rad/s].
    pub frequency: [f64; 3],
    /// Phase \[rad\].
    pub phase: [f64; 3],
}

impl Sinusoids {
    /// The paper's desired trajectory: [sin t, cos t, sin(t + π/3)].
    pub fn paper_trajectory() -> Sinusoids {
        Sinusoids {
            amplitude: [1.0, 1.0, 1.0],
            frequency: [1.0, 1.0, 1.0],
            phase: [0.0, FRAC_PI_2, FRAC_PI_3],
        }
    }

    /// The paper's disturbance: [0.2 sin 2t, 0.1 cos 2t, 0.1 sin t].
    pub fn paper_disturbance() -> Sinusoids {
        Sinusoids {
            amplitude: [0.2, 0.1, 0.1],
            frequency: [2.0, 2.0, 1.0],
            phase: [0.0, FRAC_PI_2, 0.0],
        }
    }

    /// Value and time derivative at t.
    #[inline]
    pub fn eval(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let mut v = [0.0; 3];
        let mut dv = [0.0; 3];
        for j in 0..3 {
            let (s, c) = (self.frequency[j] * t + self.phase[j]).sin_cos();
            v[j] = self.amplitude[j] * s;
            dv[j] = self.amplitude[j] * self.frequency[j] * c;
        }
        (v, dv)
    }

    /// Second time derivative at t.
    pub fn second_derivative(&self, t: f64) -> [f64; 3] {
        std::array::from_fn(|j| {
            let w = self.frequency[j];
            -self.amplitude[j] * w * w * (w * t + self.phase[j]).sin()
        })
    }

    pub(crate) fn validate(&self, name: &str) -> Result<()> {
        let all = self
            .amplitude
            .iter()
            .chain(&self.frequency)
            .chain(&self.phase);
        if all.into_iter().any(|x| !x.is_finite()) {
            return Err(Error::config(format!(
                "{name}: every number must be finite"
            )));
        }
        Ok(())
    }
}

/// A sum of sinusoids per joint: q_d,j = Σ_k `amplitude[j][k] · sin(frequency[j][k] · t +
/// phase[j][k])`. The three lists of a joint have one length ≥ 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SinusoidSums {
    /// Amplitudes per joint \[rad\].
    pub amplitude: [Vec<f64>; 3],
    /// Angular frequencies per joint [rad/s].
    pub frequency: [Vec<f64>; 3],
    /// Phases per joint \[rad\].
    pub phase: [Vec<f64>; 3],
}

impl SinusoidSums {
    /// Value and time derivative at t. A joint with one term gives the same bits as
    /// [`Sinusoids::eval`]: its first term is not added to a zero.
    #[inline]
    pub fn eval(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let mut v = [0.0; 3];
        let mut dv = [0.0; 3];
        for j in 0..3 {
            let terms = self.amplitude[j]
                .iter()
                .zip(&self.frequency[j])
                .zip(&self.phase[j]);
            for (k, ((&a, &w), &p)) in terms.enumerate() {
                let (s, c) = (w * t + p).sin_cos();
                let (x, dx) = (a * s, a * w * c);
                if k == 0 {
                    (v[j], dv[j]) = (x, dx);
                } else {
                    v[j] += x;
                    dv[j] += dx;
                }
            }
        }
        (v, dv)
    }

    /// Second time derivative at t.
    pub fn second_derivative(&self, t: f64) -> [f64; 3] {
        std::array::from_fn(|j| {
            let terms = self.amplitude[j]
                .iter()
                .zip(&self.frequency[j])
                .zip(&self.phase[j]);
            let mut sum = 0.0;
            for (k, ((&a, &w), &p)) in terms.enumerate() {
                let x = -a * w * w * (w * t + p).sin();
                sum = if k == 0 { x } else { sum + x };
            }
            sum
        })
    }

    fn validate(&self) -> Result<()> {
        for j in 0..3 {
            let n = [
                self.amplitude[j].len(),
                self.frequency[j].len(),
                self.phase[j].len(),
            ];
            if n[0] == 0 || n[0] != n[1] || n[0] != n[2] {
                return Err(Error::config(format!(
                    "desired: joint {} has amplitudes: {}, frequencies: {}, phases: {}; the three lists of a joint must have one length >= 1",
                    j + 1,
                    n[0],
                    n[1],
                    n[2]
                )));
            }
        }
        let all = self
            .amplitude
            .iter()
            .chain(&self.frequency)
            .chain(&self.phase);
        if all.flatten().any(|x| !x.is_finite()) {
            return Err(Error::config("desired: every number must be finite"));
        }
        Ok(())
    }
}

/// The desired trajectory q_d(t): one sinusoid per joint (the paper's form), a sum of
/// sinusoids per joint, or a cubic spline through sampled points (see the
/// [module](self)). [`Desired::default`] is the paper's [sin t, cos t, sin(t + π/3)].
#[derive(Clone, Debug, PartialEq)]
pub enum Desired {
    /// One sinusoid per joint, plus `offset` \[rad\] (not added when zero).
    Sinusoids {
        /// The sinusoids.
        sines: Sinusoids,
        /// Added to q_d \[rad\].
        offset: [f64; 3],
    },
    /// A sum of sinusoids per joint, plus `offset` \[rad\] (not added when zero).
    Sums {
        /// The sums.
        sums: SinusoidSums,
        /// Added to q_d \[rad\].
        offset: [f64; 3],
    },
    /// A C² not-a-knot cubic spline through sampled angles (`file`).
    Spline(CubicSpline),
}

impl Default for Desired {
    fn default() -> Self {
        Desired::paper()
    }
}

/// q += offset, unless the offset is zero (then q is returned untouched, -0.0 included).
#[inline(always)]
fn offset_by((mut q, dq): ([f64; 3], [f64; 3]), offset: &[f64; 3]) -> ([f64; 3], [f64; 3]) {
    if *offset != [0.0; 3] {
        for j in 0..3 {
            q[j] += offset[j];
        }
    }
    (q, dq)
}

impl Desired {
    /// The paper's q_d = [sin t, cos t, sin(t + π/3)].
    pub fn paper() -> Desired {
        Desired::Sinusoids {
            sines: Sinusoids::paper_trajectory(),
            offset: [0.0; 3],
        }
    }

    /// The spline through the points of a CSV file (header `t,q1,q2,q3`, see the
    /// [module](self)); `path` is taken as it is. The error is one line naming the file and,
    /// where there is one, the line.
    pub fn from_csv(path: &Path) -> Result<Desired> {
        read_csv(path).map(Desired::Spline).map_err(Error::config)
    }

    /// q_d and q̇_d at t.
    #[inline]
    pub fn eval(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        match self {
            Desired::Sinusoids { sines, offset } => offset_by(sines.eval(t), offset),
            Desired::Sums { sums, offset } => offset_by(sums.eval(t), offset),
            Desired::Spline(s) => s.eval(t),
        }
    }

    /// q̈_d at t.
    pub fn second_derivative(&self, t: f64) -> [f64; 3] {
        match self {
            Desired::Sinusoids { sines, .. } => sines.second_derivative(t),
            Desired::Sums { sums, .. } => sums.second_derivative(t),
            Desired::Spline(s) => s.second_derivative(t),
        }
    }

    /// Refuses non-finite numbers, a sum whose lists of a joint differ in length (or are
    /// empty), and a spline whose points do not cover [0, `horizon`].
    pub fn validate(&self, horizon: f64) -> Result<()> {
        let offset = match self {
            Desired::Sinusoids { sines, offset } => {
                sines.validate("desired")?;
                offset
            }
            Desired::Sums { sums, offset } => {
                sums.validate()?;
                offset
            }
            Desired::Spline(s) => {
                let (first, last) = (s.times()[0], s.times()[s.len() - 1]);
                if first > 0.0 || last < horizon {
                    let what = match s.source() {
                        Some(p) => format!("trajectory file {}", p.display()),
                        None => "the trajectory's points".to_string(),
                    };
                    return Err(Error::config(format!(
                        "desired: {what} covers t = {first} .. {last} s, not the whole horizon 0 .. {horizon} s"
                    )));
                }
                return Ok(());
            }
        };
        if offset.iter().any(|x| !x.is_finite()) {
            return Err(Error::config("desired: offset must be finite"));
        }
        Ok(())
    }
}

/// Per-joint numbers of a sinusoid key: three numbers (one term per joint) or three lists.
#[derive(Serialize)]
#[serde(untagged)]
enum PerJoint {
    One([f64; 3]),
    Sum([Vec<f64>; 3]),
}

impl PerJoint {
    fn into_sum(self) -> [Vec<f64>; 3] {
        match self {
            PerJoint::One(x) => x.map(|v| vec![v]),
            PerJoint::Sum(x) => x,
        }
    }
}

/// A number or a list of numbers.
enum Entry {
    Number(f64),
    List(Vec<f64>),
}

impl<'de> Deserialize<'de> for Entry {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Entry;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or a list of numbers")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<Entry, E> {
                Ok(Entry::Number(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<Entry, E> {
                Ok(Entry::Number(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<Entry, E> {
                Ok(Entry::Number(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> std::result::Result<Entry, A::Error> {
                Vec::<f64>::deserialize(de::value::SeqAccessDeserializer::new(seq)).map(Entry::List)
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for PerJoint {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        const WANT: &str =
            "expected 3 numbers (a sinusoid per joint) or 3 lists of numbers (a sum per joint)";
        let entries = Vec::<Entry>::deserialize(d)?;
        if entries.len() != 3 {
            return Err(de::Error::custom(format!(
                "{WANT}, got {} entries",
                entries.len()
            )));
        }
        if entries.iter().all(|e| matches!(e, Entry::Number(_))) {
            let mut x = [0.0; 3];
            for (x, e) in x.iter_mut().zip(entries) {
                if let Entry::Number(v) = e {
                    *x = v;
                }
            }
            return Ok(PerJoint::One(x));
        }
        let mut lists: [Vec<f64>; 3] = Default::default();
        for (l, e) in lists.iter_mut().zip(entries) {
            match e {
                Entry::List(v) => *l = v,
                Entry::Number(_) => return Err(de::Error::custom(WANT)),
            }
        }
        Ok(PerJoint::Sum(lists))
    }
}

/// A `[scenario.desired]` table as written: every key optional.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Table {
    #[serde(skip_serializing_if = "Option::is_none")]
    amplitude: Option<PerJoint>,
    #[serde(skip_serializing_if = "Option::is_none")]
    frequency: Option<PerJoint>,
    #[serde(skip_serializing_if = "Option::is_none")]
    phase: Option<PerJoint>,
    #[serde(skip_serializing_if = "Option::is_none")]
    offset: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    file: Option<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    t: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    q1: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    q2: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    q3: Option<Vec<f64>>,
}

impl Table {
    fn empty() -> Table {
        Table {
            amplitude: None,
            frequency: None,
            phase: None,
            offset: None,
            file: None,
            t: None,
            q1: None,
            q2: None,
            q3: None,
        }
    }

    fn into_desired(self) -> std::result::Result<Desired, String> {
        let sines = self.amplitude.is_some()
            || self.frequency.is_some()
            || self.phase.is_some()
            || self.offset.is_some();
        let points =
            self.t.is_some() || self.q1.is_some() || self.q2.is_some() || self.q3.is_some();
        if let Some(file) = self.file {
            if sines || points {
                return Err("file excludes every other key (amplitude, frequency, phase, offset, t, q1, q2, q3)".into());
            }
            return read_csv(&resolve(&file)).map(Desired::Spline);
        }
        if points {
            if sines {
                return Err(
                    "the points t, q1, q2, q3 exclude amplitude, frequency, phase and offset"
                        .into(),
                );
            }
            let (Some(t), Some(q1), Some(q2), Some(q3)) = (self.t, self.q1, self.q2, self.q3)
            else {
                return Err("points need all of t, q1, q2 and q3".into());
            };
            return CubicSpline::new(t, [q1, q2, q3])
                .map(Desired::Spline)
                .map_err(|e| match e {
                    Error::Config(m) => m,
                    other => other.to_string(),
                });
        }
        let paper = Sinusoids::paper_trajectory();
        let offset = self.offset.unwrap_or([0.0; 3]);
        let keys = [self.amplitude, self.frequency, self.phase];
        if keys.iter().all(|k| !matches!(k, Some(PerJoint::Sum(_)))) {
            let [a, f, p] = keys.map(|k| match k {
                Some(PerJoint::One(x)) => Some(x),
                _ => None,
            });
            return Ok(Desired::Sinusoids {
                sines: Sinusoids {
                    amplitude: a.unwrap_or(paper.amplitude),
                    frequency: f.unwrap_or(paper.frequency),
                    phase: p.unwrap_or(paper.phase),
                },
                offset,
            });
        }
        let [a, f, p] = keys;
        let or = |k: Option<PerJoint>, x: [f64; 3]| k.unwrap_or(PerJoint::One(x)).into_sum();
        Ok(Desired::Sums {
            sums: SinusoidSums {
                amplitude: or(a, paper.amplitude),
                frequency: or(f, paper.frequency),
                phase: or(p, paper.phase),
            },
            offset,
        })
    }
}

impl Serialize for Desired {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut table = Table::empty();
        let nonzero = |o: &[f64; 3]| (*o != [0.0; 3]).then_some(*o);
        match self {
            Desired::Sinusoids { sines, offset } => {
                table.amplitude = Some(PerJoint::One(sines.amplitude));
                table.frequency = Some(PerJoint::One(sines.frequency));
                table.phase = Some(PerJoint::One(sines.phase));
                table.offset = nonzero(offset);
            }
            Desired::Sums { sums, offset } => {
                table.amplitude = Some(PerJoint::Sum(sums.amplitude.clone()));
                table.frequency = Some(PerJoint::Sum(sums.frequency.clone()));
                table.phase = Some(PerJoint::Sum(sums.phase.clone()));
                table.offset = nonzero(offset);
            }
            Desired::Spline(sp) => {
                table.t = Some(sp.times().to_vec());
                table.q1 = Some(sp.angles(0).to_vec());
                table.q2 = Some(sp.angles(1).to_vec());
                table.q3 = Some(sp.angles(2).to_vec());
            }
        }
        table.serialize(s)
    }
}

impl<'de> Deserialize<'de> for Desired {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        Table::deserialize(d)?
            .into_desired()
            .map_err(de::Error::custom)
    }
}

#[cfg(test)]
mod tests;
