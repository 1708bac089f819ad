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

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use super::scenario::Sinusoids;
use super::spline::CubicSpline;
use crate::error::{Error, Result};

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

thread_local! {
    /// The folder a relative `file` is taken from while a config file is being parsed.
    static BASE_DIR: RefCell<Option<PathBuf>> = const { RefCell::new(None) };
}

/// Runs `f` (a parse of a config file's text) with a relative `[scenario.desired]` `file`
/// taken from `dir` rather than from the current directory.
pub(crate) fn with_base_dir<R>(dir: &Path, f: impl FnOnce() -> R) -> R {
    struct Restore(Option<PathBuf>);
    impl Drop for Restore {
        fn drop(&mut self) {
            BASE_DIR.set(self.0.take());
        }
    }
    let _restore = Restore(BASE_DIR.replace(Some(dir.to_path_buf())));
    f()
}

fn resolve(file: &Path) -> PathBuf {
    BASE_DIR.with_borrow(|base| match base {
        Some(dir) if file.is_relative() => dir.join(file),
        _ => file.to_path_buf(),
    })
}

/// Reads a trajectory CSV file into its spline; the error is one line with the file's name.
fn read_csv(path: &Path) -> std::result::Result<CubicSpline, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read trajectory file {}: {e}", path.display()))?;
    let (t, q) =
        parse_csv(&text).map_err(|m| format!("trajectory file {}: {m}", path.display()))?;
    CubicSpline::new(t, q)
        .map(|s| s.with_source(path))
        .map_err(|e| match e {
            Error::Config(m) => format!("trajectory file {}: {m}", path.display()),
            other => other.to_string(),
        })
}

/// Parses trajectory CSV text: the header `t,q1,q2,q3`, then one sample `t,q1,q2,q3` a line
/// (blank lines ignored), every number finite, t strictly increasing, at least 4 samples. The
/// error names the line.
pub fn parse_csv(text: &str) -> std::result::Result<(Vec<f64>, [Vec<f64>; 3]), String> {
    const HEADER: [&str; 4] = ["t", "q1", "q2", "q3"];
    let mut lines = text
        .trim_start_matches('\u{feff}')
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    match lines.next() {
        Some((_, h)) if h.split(',').map(str::trim).eq(HEADER) => {}
        Some((i, h)) => {
            return Err(format!(
                "line {i}: expected the header t,q1,q2,q3, got '{h}'"
            ))
        }
        None => return Err("empty file (expected the header t,q1,q2,q3)".into()),
    }
    let mut t = Vec::new();
    let mut q: [Vec<f64>; 3] = Default::default();
    for (i, l) in lines {
        let v: Vec<f64> = l
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .ok()
            .filter(|v: &Vec<f64>| v.len() == 4)
            .ok_or_else(|| format!("line {i}: expected 4 numbers t,q1,q2,q3, got '{l}'"))?;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(format!("line {i}: not a finite number: '{l}'"));
        }
        if let Some(&prev) = t.last() {
            if v[0] <= prev {
                return Err(format!(
                    "line {i}: t = {} is not after the previous t = {prev} (t must increase strictly)",
                    v[0]
                ));
            }
        }
        t.push(v[0]);
        for j in 0..3 {
            q[j].push(v[j + 1]);
        }
    }
    if t.len() < 4 {
        return Err(format!(
            "{} samples; a cubic spline needs at least 4",
            t.len()
        ));
    }
    Ok((t, q))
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
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::model::scenario::Scenario;

    /// The paper's q_d sampled every `h` over [0, 10] as a spline.
    fn sampled_paper(h: f64) -> CubicSpline {
        let paper = Desired::paper();
        let n = (10.0 / h).round() as usize;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 * h).collect();
        let q = std::array::from_fn(|j| t.iter().map(|&x| paper.eval(x).0[j]).collect());
        CubicSpline::new(t, q).unwrap()
    }

    /// Within the cubic spline's error bounds, M4 = max |q⁗| = 1 for the paper's unit
    /// sinusoids. Away from the ends (interval 2 on) those of the complete spline (Hall and
    /// Meyer 1976): |q − s| ≤ 5/384 h⁴ M4, |q̇ − s'| ≤ 1/24 h³ M4, |q̈ − s''| ≤ 3/8 h² M4, plus
    /// the rounding of the samples (8ε, 16ε/h, 64ε/h²); measured: at most 0.27 of them. On the
    /// two end intervals at each end, where not-a-knot's constants are larger, 4 times those
    /// bounds; measured: 2.2, 3.5 and 1.7 times. Off-knot times at 1/20 … 19/20 of every
    /// interval of [0, 10].
    #[test]
    fn spline_of_a_sampled_sine_is_within_the_error_bounds() {
        let paper = Desired::paper();
        for h in [1e-3, 1e-2] {
            let s = sampled_paper(h);
            let n = (10.0 / h).round() as usize;
            let eps = f64::EPSILON;
            let bound = [
                5.0 / 384.0 * h.powi(4) + 8.0 * eps,
                h.powi(3) / 24.0 + 16.0 * eps / h,
                3.0 / 8.0 * h * h + 64.0 * eps / (h * h),
            ];
            // The largest error / bound, on the end intervals and inside.
            let (mut ends, mut inside) = ([0.0f64; 3], [0.0f64; 3]);
            for i in 0..n {
                let worst = if i < 2 || i >= n - 2 {
                    &mut ends
                } else {
                    &mut inside
                };
                for k in 1..20 {
                    let t = (i as f64 + k as f64 / 20.0) * h;
                    let (q, dq) = s.eval(t);
                    let ddq = s.second_derivative(t);
                    let (wq, wdq) = paper.eval(t);
                    let wddq = paper.second_derivative(t);
                    for j in 0..3 {
                        let err = [q[j] - wq[j], dq[j] - wdq[j], ddq[j] - wddq[j]];
                        for d in 0..3 {
                            worst[d] = worst[d].max(err[d].abs() / bound[d]);
                        }
                    }
                }
            }
            eprintln!("h = {h}: error / bound inside {inside:.3?}, on the end intervals {ends:.3?}; bounds {bound:?}");
            assert!(inside.iter().all(|&r| r <= 1.0), "h = {h}: {inside:?}");
            assert!(ends.iter().all(|&r| r <= 4.0), "h = {h}: {ends:?}");
        }
    }

    fn one_term(s: &Sinusoids) -> SinusoidSums {
        SinusoidSums {
            amplitude: s.amplitude.map(|x| vec![x]),
            frequency: s.frequency.map(|x| vec![x]),
            phase: s.phase.map(|x| vec![x]),
        }
    }

    #[test]
    fn one_term_sums_give_the_sinusoids_bits() {
        let odd = Sinusoids {
            amplitude: [-0.7, 1.3, 0.0],
            frequency: [2.5, -1.0, 3.0],
            phase: [0.0, -0.4, 1e-3],
        };
        for sines in [Sinusoids::paper_trajectory(), odd] {
            let one = Desired::Sinusoids {
                sines: sines.clone(),
                offset: [0.0; 3],
            };
            let sum = Desired::Sums {
                sums: one_term(&sines),
                offset: [0.0; 3],
            };
            for i in 0..2000 {
                let t = i as f64 * 0.0137 - 1.0;
                let bits = |d: &Desired| {
                    let (q, dq) = d.eval(t);
                    let ddq = d.second_derivative(t);
                    [q, dq, ddq].map(|v| v.map(f64::to_bits))
                };
                assert_eq!(bits(&one), bits(&sum), "t = {t}");
            }
        }
        // And the config's lists of one term each load as that sum.
        let c = Config::parse(
            "[scenario.desired]\namplitude = [[1.0], [1.0], [1.0]]\nphase = [0.0, 1.5707963267948966, 1.0471975511965979]\n",
        )
        .unwrap();
        assert_eq!(
            c.scenario.desired,
            Desired::Sums {
                sums: one_term(&Sinusoids::paper_trajectory()),
                offset: [0.0; 3]
            }
        );
    }

    #[test]
    fn sum_of_two_terms_and_an_offset() {
        let c = Config::parse(
            "[scenario.desired]\n\
             amplitude = [[1.0, 0.2], [0.5, -0.3], [2, 0.1]]\n\
             frequency = [[1.0, 3.0], [2.0, 0.5], [1, 7]]\n\
             phase = [[0.0, 0.25], [1.0, 0.0], [0, -1]]\n\
             offset = [0.5, -1.0, 0.0]\n",
        )
        .unwrap();
        let d = &c.scenario.desired;
        let term = |a: f64, w: f64, p: f64, t: f64| {
            (
                a * (w * t + p).sin(),
                a * w * (w * t + p).cos(),
                -a * w * w * (w * t + p).sin(),
            )
        };
        for i in 0..500 {
            let t = i as f64 * 0.021;
            let want = [
                (term(1.0, 1.0, 0.0, t), term(0.2, 3.0, 0.25, t), 0.5),
                (term(0.5, 2.0, 1.0, t), term(-0.3, 0.5, 0.0, t), -1.0),
                (term(2.0, 1.0, 0.0, t), term(0.1, 7.0, -1.0, t), 0.0),
            ];
            let (q, dq) = d.eval(t);
            let ddq = d.second_derivative(t);
            for j in 0..3 {
                let ((a0, a1, a2), (b0, b1, b2), o) = want[j];
                assert!(
                    (q[j] - (a0 + b0 + o)).abs() <= 1e-15 * 4.0,
                    "t {t} joint {j}"
                );
                assert!((dq[j] - (a1 + b1)).abs() <= 1e-15 * 4.0, "t {t} joint {j}");
                assert!((ddq[j] - (a2 + b2)).abs() <= 1e-14, "t {t} joint {j}");
            }
        }
        // The same table in JSON.
        let json = r#"{"scenario": {"desired": {"amplitude": [[1.0, 0.2], [0.5, -0.3], [2, 0.1]],
            "frequency": [[1.0, 3.0], [2.0, 0.5], [1, 7]], "phase": [[0.0, 0.25], [1.0, 0.0], [0, -1]],
            "offset": [0.5, -1.0, 0.0]}}}"#;
        assert_eq!(Config::parse_json(json).unwrap(), c);
        // Written back with its offset, it loads back the same.
        let commented = c.to_commented_toml().unwrap();
        assert!(
            commented.contains("# Desired trajectory q_d,j = sum over k"),
            "{commented}"
        );
        assert_eq!(Config::parse(&commented).unwrap(), c);
        let text = toml::to_string(&c).unwrap();
        assert!(text.contains("offset = [0.5, -1.0, 0.0]"), "{text}");
        assert_eq!(Config::parse(&text).unwrap(), c);
        // A one-sinusoid table with an offset too; a zero offset is not written.
        let c = Config::parse("[scenario.desired]\noffset = [0.1, 0.2, 0.3]\n").unwrap();
        let (q, _) = c.scenario.desired.eval(0.0);
        let (p, _) = Desired::paper().eval(0.0);
        assert_eq!(q, [p[0] + 0.1, p[1] + 0.2, p[2] + 0.3]);
        assert_eq!(Config::parse(&toml::to_string(&c).unwrap()).unwrap(), c);
        let c = Config::parse("[scenario.desired]\noffset = [0, 0, 0]\n").unwrap();
        assert_eq!(c, Config::default());
        assert!(!toml::to_string(&c).unwrap().contains("\noffset"));
        // Lists of a joint of different lengths, mixed entries, a missing joint.
        let bad = |table: &str| {
            let c = Config::parse(&format!("[scenario.desired]\n{table}\n"));
            c.map_err(|e| e.to_string())
                .and_then(|c| c.scenario.validate().map_err(|e| e.to_string()))
                .unwrap_err()
        };
        let e = bad("amplitude = [[1.0, 0.2], [1.0], [1.0]]");
        assert!(
            e.contains("joint 1 has amplitudes: 2, frequencies: 1, phases: 1"),
            "{e}"
        );
        assert!(bad("amplitude = [[], [1.0], [1.0]]\nfrequency = [[], [1.0], [1.0]]\nphase = [[], [1.0], [1.0]]").contains("joint 1"));
        assert!(bad("amplitude = [[1.0], 1.0, [1.0]]").contains("3 lists"));
        assert!(bad("amplitude = [[1.0], [1.0]]").contains("got 2 entries"));
        assert!(bad("amplitude = [1.0, 1.0]").contains("got 2 entries"));
        assert!(bad("amplitude = [[1.0, nan], [1.0], [1.0]]\nfrequency = [[1, 1], [1], [1]]\nphase = [[0, 0], [0], [0]]").contains("finite"));
        assert!(bad("offset = [0.0, inf, 0.0]").contains("finite"));
    }

    /// Writes `files` into a fresh folder.
    fn folder(files: &[(&str, &str)]) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        for (name, text) in files {
            std::fs::write(dir.path().join(name), text).unwrap();
        }
        dir
    }

    fn csv(points: &[[f64; 4]]) -> String {
        let mut s = String::from("t,q1,q2,q3\n");
        for p in points {
            s += &format!("{},{},{},{}\n", p[0], p[1], p[2], p[3]);
        }
        s
    }

    #[test]
    fn a_file_is_read_relative_to_the_config_and_written_back_as_points() {
        let pts: Vec<[f64; 4]> = (0..=20)
            .map(|i| {
                let t = i as f64 * 0.1;
                [t, t.sin(), t * t, 1.0 - t]
            })
            .collect();
        let dir = folder(&[
            ("traj.csv", &csv(&pts)),
            (
                "cfg.toml",
                "[scenario]\nhorizon = 2.0\n[scenario.desired]\nfile = \"traj.csv\"\n",
            ),
        ]);
        let c = Config::load(&dir.path().join("cfg.toml")).unwrap();
        c.scenario.validate().unwrap();
        let Desired::Spline(s) = &c.scenario.desired else {
            panic!("{:?}", c.scenario.desired)
        };
        assert_eq!(s.len(), 21);
        assert_eq!(s.source(), Some(dir.path().join("traj.csv").as_path()));
        assert_eq!(s.times()[20], 2.0);
        assert_eq!(s.angles(2)[20], pts[20][3]);
        // The spline of a line is the line; of a parabola, the parabola.
        let (q, dq) = c.scenario.desired.eval(0.55);
        assert!(
            (q[2] - 0.45).abs() < 1e-15 && (dq[2] + 1.0).abs() < 1e-14,
            "{q:?} {dq:?}"
        );
        assert!(
            (q[1] - 0.3025).abs() < 1e-15 && (dq[1] - 1.1).abs() < 1e-14,
            "{q:?} {dq:?}"
        );
        assert!((c.scenario.desired.second_derivative(1.23)[1] - 2.0).abs() < 1e-12);
        // The same file by an absolute path, in JSON: the same configuration.
        let path = dir.path().join("traj.csv");
        let json = format!(
            r#"{{"scenario": {{"horizon": 2.0, "desired": {{"file": {}}}}}}}"#,
            serde_json::to_string(&path).unwrap()
        );
        assert_eq!(Config::parse_json(&json).unwrap(), c);
        // Written back: the points, which load back as the same spline, in TOML and in JSON.
        let text = toml::to_string(&c).unwrap();
        assert!(text.contains("q3 = [") && !text.contains("file"), "{text}");
        assert_eq!(Config::parse(&text).unwrap(), c);
        let json = serde_json::to_string(&c.scenario.desired).unwrap();
        assert_eq!(
            serde_json::from_str::<Desired>(&json).unwrap(),
            c.scenario.desired
        );
        // The commented TOML too, which says what the points are.
        let text = c.to_commented_toml().unwrap();
        assert_eq!(Config::parse(&text).unwrap(), c);
        assert!(text.contains("cubic spline with not-a-knot ends"), "{text}");
        // Inline points need all four keys and no sinusoid keys.
        assert!(
            Config::parse("[scenario.desired]\nt = [0, 1, 2, 3]\nq1 = [0, 1, 2, 3]\n").is_err()
        );
        assert!(Config::parse(
            "[scenario.desired]\nt = [0, 1, 2, 3]\nq1 = [0, 1, 2, 3]\nq2 = [0, 1, 2, 3]\nq3 = [0, 1, 2, 3]\nphase = [0, 0, 0]\n"
        )
        .is_err());
    }

    /// Every bad file is refused before any simulation with one line that names the file and
    /// the problem (and the line of the file where there is one).
    #[test]
    fn bad_files_are_refused_with_one_line() {
        let good = |n: usize, t0: f64, dt: f64| {
            csv(&(0..n)
                .map(|i| [t0 + i as f64 * dt, 0.0, 0.0, 0.0])
                .collect::<Vec<_>>())
        };
        let cases: Vec<(&str, String, &str, Vec<&str>)> = vec![
            (
                "missing",
                String::new(),
                "",
                vec!["cannot read trajectory file", "missing.csv"],
            ),
            (
                "empty",
                String::new(),
                "",
                vec!["empty file", "expected the header t,q1,q2,q3"],
            ),
            (
                "no header",
                "0,0,0,0\n1,1,1,1\n".into(),
                "",
                vec!["line 1", "expected the header"],
            ),
            (
                "other header",
                "\n time,q1,q2,q3\n".into(),
                "",
                vec![
                    "line 2",
                    "expected the header t,q1,q2,q3, got 'time,q1,q2,q3'",
                ],
            ),
            (
                "bom",
                "\u{feff}t,q1,q2,q3\n0,0,0,0\n".into(),
                "",
                vec!["1 samples", "at least 4"],
            ),
            (
                "word",
                "t,q1,q2,q3\n0,0,0,0\n1,x,0,0\n".into(),
                "",
                vec!["line 3", "expected 4 numbers", "1,x,0,0"],
            ),
            (
                "three",
                "t,q1,q2,q3\n0,0,0,0\n\n1,0,0\n".into(),
                "",
                vec!["line 4", "expected 4 numbers"],
            ),
            (
                "five",
                "t,q1,q2,q3\n0,0,0,0,0\n".into(),
                "",
                vec!["line 2", "expected 4 numbers"],
            ),
            (
                "nan",
                "t,q1,q2,q3\n0,0,0,0\n1,0,NaN,0\n".into(),
                "",
                vec!["line 3", "not a finite number"],
            ),
            (
                "inf",
                "t,q1,q2,q3\n0,0,0,0\ninf,0,0,0\n".into(),
                "",
                vec!["line 3", "not a finite number"],
            ),
            (
                "back",
                "t,q1,q2,q3\n0,0,0,0\n1,0,0,0\n1,0,0,0\n2,0,0,0\n".into(),
                "",
                vec!["line 4", "t = 1 is not after the previous t = 1"],
            ),
            (
                "few",
                good(3, 0.0, 5.0),
                "",
                vec!["3 samples", "at least 4"],
            ),
            (
                "late",
                good(10, 0.5, 2.0),
                "",
                vec!["covers t = 0.5 .. 18.5 s", "horizon 0 .. 10 s"],
            ),
            (
                "early",
                good(10, 0.0, 1.0),
                "",
                vec!["covers t = 0 .. 9 s", "horizon 0 .. 10 s"],
            ),
            (
                "both",
                good(11, 0.0, 1.0),
                "amplitude = [1, 1, 1]\n",
                vec!["file excludes every other key"],
            ),
        ];
        for (name, text, extra, want) in cases {
            let file = format!("{}.csv", name.replace(' ', "_"));
            let cfg = format!("[scenario.desired]\nfile = \"{file}\"\n{extra}");
            let mut files = vec![("cfg.toml", cfg.as_str())];
            if name != "missing" {
                files.push((&file, &text));
            }
            let dir = folder(&files);
            let e = Config::load(&dir.path().join("cfg.toml"))
                .and_then(|c| c.closed_loop().map(|_| ()))
                .unwrap_err();
            assert!(matches!(e, Error::Config(_)), "{name}: {e:?}");
            let e = e.to_string();
            assert_eq!(e.lines().count(), 1, "{name}: {e}");
            if name != "both" {
                assert!(e.contains(&file), "{name}: {e}");
            }
            for w in want {
                assert!(e.contains(w), "{name}: want '{w}' in: {e}");
            }
        }
        // A file that covers [0, T] just so is fine.
        let dir = folder(&[("ok.csv", &good(11, 0.0, 1.0))]);
        let s = Scenario {
            desired: Desired::from_csv(&dir.path().join("ok.csv")).unwrap(),
            ..Scenario::default()
        };
        s.validate().unwrap();
    }
}
