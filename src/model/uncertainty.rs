//! Uncertainty sets: M perturbed plants on which a gain set is evaluated at once, and how the
//! M costs become one robust fitness.
//!
//! Only the simulated plant changes; the RISE controller is model-free and knows nothing of
//! it. A plant is the nominal robot and scenario with
//! - its masses, lengths and inertias scaled by (1 + δ), per link;
//! - a payload (a point mass at the tip of link 3, see [`Plant::new`](super::robot::Plant::new));
//! - the disturbance τ_d scaled;
//! - an offset added to the initial state q(0), q̇(0).
//!
//! The plants are the nominal one (with `include_nominal`), then the listed ones (`[[plant]]`),
//! then `sample.count` drawn uniformly from a ChaCha8 stream seeded with `sample.seed`.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::robot::RobotParams;
use crate::model::scenario::Scenario;

/// Largest uncertainty set accepted.
pub const MAX_PLANTS: usize = 10_000;

/// How the M per-plant costs of one gain set become its fitness. Any diverged plant makes the
/// fitness +∞ whatever the rule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(try_from = "String", into = "String")]
pub enum Aggregate {
    /// The mean over the plants.
    #[default]
    Mean,
    /// The largest.
    Worst,
    /// mean + k·std, std the population standard deviation over the plants (divided by M).
    MeanStd(f64),
}

impl Aggregate {
    /// One fitness per gain set from gain-major costs on `plants` plants (entry g·M + m);
    /// with one plant, the costs themselves.
    pub fn each(self, costs: &[f64], plants: usize) -> Vec<f64> {
        if plants == 1 {
            return costs.to_vec();
        }
        costs.chunks_exact(plants).map(|c| self.apply(c)).collect()
    }

    /// The fitness of one gain set from its costs on every plant.
    pub fn apply(self, costs: &[f64]) -> f64 {
        if costs.is_empty() || costs.iter().any(|c| !c.is_finite()) {
            return f64::INFINITY;
        }
        let m = costs.len() as f64;
        let mean = costs.iter().sum::<f64>() / m;
        match self {
            Aggregate::Mean => mean,
            Aggregate::Worst => costs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Aggregate::MeanStd(k) => {
                let var = costs.iter().map(|c| (c - mean) * (c - mean)).sum::<f64>() / m;
                mean + k * var.sqrt()
            }
        }
    }
}

impl fmt::Display for Aggregate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Aggregate::Mean => f.write_str("mean"),
            Aggregate::Worst => f.write_str("worst"),
            Aggregate::MeanStd(k) => write!(f, "mean+{k}std"),
        }
    }
}

impl FromStr for Aggregate {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        let bad = || {
            format!("unknown aggregate '{s}' (expected mean, worst or mean+Kstd, e.g. mean+2std)")
        };
        match s {
            "mean" => Ok(Aggregate::Mean),
            "worst" => Ok(Aggregate::Worst),
            _ => {
                let k = s
                    .strip_prefix("mean+")
                    .and_then(|r| r.strip_suffix("std"))
                    .ok_or_else(bad)?;
                let k: f64 = k.parse().map_err(|_| bad())?;
                if !k.is_finite() || k < 0.0 {
                    return Err(format!("aggregate '{s}': k must be a finite number >= 0"));
                }
                Ok(Aggregate::MeanStd(k))
            }
        }
    }
}

impl TryFrom<String> for Aggregate {
    type Error = String;
    fn try_from(s: String) -> std::result::Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<Aggregate> for String {
    fn from(a: Aggregate) -> String {
        a.to_string()
    }
}

/// Per-link values of a perturbation: three for the paper's arm (`[f64; 3]`), one per joint
/// for a URDF robot (`Vec<f64>`, empty for none).
pub trait PerLink: Clone + fmt::Debug + PartialEq + Default + Serialize + DeserializeOwned {
    /// The values (empty: no change on any link).
    fn values(&self) -> &[f64];
    /// `n` values drawn one after another.
    fn draw(n: usize, next: impl FnMut() -> f64) -> Self;
}

impl PerLink for [f64; 3] {
    fn values(&self) -> &[f64] {
        self
    }
    fn draw(_: usize, mut next: impl FnMut() -> f64) -> Self {
        std::array::from_fn(|_| next())
    }
}

impl PerLink for Vec<f64> {
    fn values(&self) -> &[f64] {
        self
    }
    fn draw(n: usize, mut next: impl FnMut() -> f64) -> Self {
        (0..n).map(|_| next()).collect()
    }
}

/// One plant's deviation from the nominal; `L` holds one value per link (see [`PerLink`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, bound(deserialize = "L: PerLink"))]
pub struct Perturbation<L: PerLink = [f64; 3]> {
    /// Relative change of each link mass: m_i (1 + mass_i).
    pub mass: L,
    /// Relative change of each link length.
    pub length: L,
    /// Relative change of each moment of inertia.
    pub inertia: L,
    /// Payload at the tip of link 3 \[kg\], added to the robot's.
    pub payload: f64,
    /// Factor on the disturbance τ_d.
    pub disturbance_scale: f64,
    /// Added to q(0) \[rad\].
    pub q0_offset: L,
    /// Added to q̇(0) [rad/s].
    pub qdot0_offset: L,
}

impl<L: PerLink> Default for Perturbation<L> {
    fn default() -> Self {
        Perturbation {
            mass: L::default(),
            length: L::default(),
            inertia: L::default(),
            payload: 0.0,
            disturbance_scale: 1.0,
            q0_offset: L::default(),
            qdot0_offset: L::default(),
        }
    }
}

impl<L: PerLink> Perturbation<L> {
    /// Refuses numbers that are not finite, a negative disturbance scale and, for `n` links,
    /// lists that are neither empty nor n long.
    pub fn check(&self, what: &str, n: usize) -> Result<()> {
        let lists = [
            ("mass", &self.mass),
            ("length", &self.length),
            ("inertia", &self.inertia),
            ("q0_offset", &self.q0_offset),
            ("qdot0_offset", &self.qdot0_offset),
        ];
        for (key, l) in lists {
            let v = l.values();
            if !v.is_empty() && v.len() != n {
                return Err(Error::config(format!(
                    "{what}: {key} has {} values for a robot of {n} joints",
                    v.len()
                )));
            }
        }
        let all = lists
            .iter()
            .flat_map(|(_, l)| l.values().iter())
            .chain([&self.payload, &self.disturbance_scale]);
        if all.into_iter().any(|x| !x.is_finite()) {
            return Err(Error::config(format!(
                "{what}: every number must be finite"
            )));
        }
        if self.disturbance_scale < 0.0 {
            return Err(Error::config(format!(
                "{what}: disturbance_scale must be >= 0, got {}",
                self.disturbance_scale
            )));
        }
        Ok(())
    }
}

impl Perturbation<[f64; 3]> {
    /// The perturbed robot and scenario; `what` names the plant in an error.
    pub fn apply(
        &self,
        robot: &RobotParams,
        scenario: &Scenario,
        what: &str,
    ) -> Result<(RobotParams, Scenario)> {
        self.check(what, 3)?;
        let mut r = robot.clone();
        for (name, field, rel) in [
            ("mass", &mut r.masses, &self.mass),
            ("length", &mut r.lengths, &self.length),
            ("inertia", &mut r.inertias, &self.inertia),
        ] {
            for j in 0..3 {
                field[j] *= 1.0 + rel[j];
                if field[j] <= 0.0 {
                    return Err(Error::config(format!(
                        "{what}: {name} change {} makes link {}'s {name} {} (must stay > 0)",
                        rel[j],
                        j + 1,
                        field[j]
                    )));
                }
            }
        }
        r.payload += self.payload;
        if r.payload < 0.0 {
            return Err(Error::config(format!(
                "{what}: payload {} makes the robot's payload {} (must be >= 0)",
                self.payload, r.payload
            )));
        }
        let mut s = scenario.clone();
        for a in &mut s.disturbance.amplitude {
            *a *= self.disturbance_scale;
        }
        for j in 0..3 {
            s.initial_offset.q[j] += self.q0_offset[j];
            s.initial_offset.qdot[j] += self.qdot0_offset[j];
        }
        r.validate()
            .and_then(|()| s.validate())
            .map_err(|e| Error::config(format!("{what}: {e}")))?;
        Ok((r, s))
    }
}

/// Plants drawn at random: each relative change uniform in [−r, r] per link, the payload and
/// the disturbance scale uniform in [lo, hi], each offset uniform in [−o, o] per joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sample {
    /// How many plants to draw.
    pub count: usize,
    /// Seed of the ChaCha8 stream the plants are drawn from.
    pub seed: u64,
    /// Half-width r of the relative mass change (0.2 = ±20 %).
    pub mass: f64,
    /// Half-width r of the relative link-length change.
    pub length: f64,
    /// Half-width r of the relative moment-of-inertia change.
    pub inertia: f64,
    /// [lo, hi] of the payload \[kg\].
    pub payload: [f64; 2],
    /// [lo, hi] of the disturbance scale.
    pub disturbance_scale: [f64; 2],
    /// Half-width of the offset of each q_j(0) \[rad\].
    pub q0_offset: f64,
    /// Half-width of the offset of each q̇_j(0) [rad/s].
    pub qdot0_offset: f64,
}

impl Default for Sample {
    fn default() -> Self {
        Sample {
            count: 0,
            seed: 1,
            mass: 0.0,
            length: 0.0,
            inertia: 0.0,
            payload: [0.0, 0.0],
            disturbance_scale: [1.0, 1.0],
            q0_offset: 0.0,
            qdot0_offset: 0.0,
        }
    }
}

impl Sample {
    fn validate(&self) -> Result<()> {
        let err = |m: String| Err(Error::config(format!("sample: {m}")));
        for (name, r) in [
            ("mass", self.mass),
            ("length", self.length),
            ("inertia", self.inertia),
        ] {
            if !r.is_finite() || r < 0.0 {
                return err(format!("{name} must be a finite half-width >= 0, got {r}"));
            }
            if r >= 1.0 {
                return err(format!(
                    "{name} = {r} can make a {name} <= 0 (a relative half-width must be < 1)"
                ));
            }
        }
        for (name, o) in [
            ("q0_offset", self.q0_offset),
            ("qdot0_offset", self.qdot0_offset),
        ] {
            if !o.is_finite() || o < 0.0 {
                return err(format!("{name} must be a finite half-width >= 0, got {o}"));
            }
        }
        for (name, [lo, hi], min) in [
            ("payload", self.payload, 0.0),
            ("disturbance_scale", self.disturbance_scale, 0.0),
        ] {
            if !lo.is_finite() || !hi.is_finite() || lo > hi || lo < min {
                return err(format!(
                    "{name} must be [lo, hi] with {min} <= lo <= hi, finite; got [{lo}, {hi}]"
                ));
            }
        }
        Ok(())
    }

    /// The `count` plants in order, for `n` links. Every plant takes the same 5n + 2 numbers
    /// from the stream (per-link mass, length, inertia, q(0) and q̇(0) offsets, then the
    /// payload and the disturbance scale), so plant k's draw does not depend on which
    /// half-widths are zero.
    fn draw<L: PerLink>(&self, n: usize) -> Vec<Perturbation<L>> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
        (0..self.count)
            .map(|_| {
                let mut sym = |r: f64| L::draw(n, || u(-r, r));
                let mass = sym(self.mass);
                let length = sym(self.length);
                let inertia = sym(self.inertia);
                let q0_offset = sym(self.q0_offset);
                let qdot0_offset = sym(self.qdot0_offset);
                let payload = u(self.payload[0], self.payload[1]);
                let disturbance_scale = u(self.disturbance_scale[0], self.disturbance_scale[1]);
                Perturbation {
                    mass,
                    length,
                    inertia,
                    payload,
                    disturbance_scale,
                    q0_offset,
                    qdot0_offset,
                }
            })
            .collect()
    }
}

/// The uncertainty set and the robust fitness: a config section `[uncertainty]`, or a file
/// of the same keys given by `--uncertainty FILE`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, bound(deserialize = "L: PerLink"))]
pub struct Uncertainty<L: PerLink = [f64; 3]> {
    /// mean, worst or mean+Kstd (e.g. mean+2std).
    #[serde(default)]
    pub aggregate: Aggregate,
    /// Make the nominal plant the first of the set.
    #[serde(default)]
    pub include_nominal: bool,
    /// Plants listed one by one.
    #[serde(default, rename = "plant", skip_serializing_if = "Vec::is_empty")]
    pub plants: Vec<Perturbation<L>>,
    /// Plants drawn at random.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample: Option<Sample>,
}

/// A URDF robot's uncertainty set: lists of one value per joint.
pub type ChainUncertainty = Uncertainty<Vec<f64>>;

impl<L: PerLink> Uncertainty<L> {
    /// Reads an uncertainty file (TOML with the keys of the `[uncertainty]` section).
    pub fn load(path: &Path) -> Result<Uncertainty<L>> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::io("cannot read uncertainty file", path, e))?;
        toml::from_str::<Uncertainty<L>>(&text).map_err(|e| {
            let msg = e.message().trim().replace('\n', " ");
            let at = e.span().map_or(String::new(), |span| {
                let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                format!("line {line}: ")
            });
            Error::config(format!("{}: {at}{msg}", path.display()))
        })
    }

    /// The perturbations of a robot of `n` links, in order (nominal, listed, sampled), each
    /// with its name in an error (`[[plant]] 2`); checked, never empty.
    pub fn perturbations(&self, n: usize) -> Result<Vec<(String, Perturbation<L>)>> {
        let mut all = Vec::new();
        if self.include_nominal {
            all.push(("the nominal plant".to_string(), Perturbation::default()));
        }
        for (k, p) in self.plants.iter().enumerate() {
            let what = format!("[[plant]] {}", k + 1);
            p.check(&what, n)?;
            all.push((what, p.clone()));
        }
        if let Some(s) = &self.sample {
            s.validate()?;
            if s.count > MAX_PLANTS {
                return Err(Error::config(format!(
                    "sample.count must be at most {MAX_PLANTS}, got {}",
                    s.count
                )));
            }
            let drawn = s.draw(n).into_iter().enumerate();
            all.extend(drawn.map(|(k, p)| (format!("sampled plant {}", k + 1), p)));
        }
        if all.is_empty() {
            return Err(Error::config(
                "the uncertainty set has no plants (M = 0): give include_nominal = true, [[plant]] entries or [sample] with count >= 1",
            ));
        }
        if all.len() > MAX_PLANTS {
            return Err(Error::config(format!(
                "the uncertainty set has {} plants; at most {MAX_PLANTS}",
                all.len()
            )));
        }
        Ok(all)
    }
}

impl Uncertainty {
    /// The M perturbed (robot, scenario) pairs, each validated.
    pub fn plants(
        &self,
        robot: &RobotParams,
        scenario: &Scenario,
    ) -> Result<Vec<(RobotParams, Scenario)>> {
        self.perturbations(3)?
            .iter()
            .enumerate()
            .map(|(k, (what, p))| {
                let (r, mut s) = p.apply(robot, scenario, what)?;
                // Each plant its own noise realization (stream k of the seed).
                if let Some(n) = s.noise.as_mut() {
                    n.stream = k as u64;
                }
                Ok((r, s))
            })
            .collect()
    }
}

/// An uncertainty set of a setup's robot (a training set, or held-out plants): the paper
/// arm's parameters, or lists of one value per joint for a chain.
#[derive(Clone, Debug, serde::Serialize)]
#[serde(untagged)]
pub enum PlantSet {
    /// The paper arm's.
    ClosedForm(Uncertainty),
    /// A chain's.
    Chain(ChainUncertainty),
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> std::result::Result<Uncertainty, String> {
        toml::from_str::<Uncertainty>(text).map_err(|e| e.to_string())
    }

    fn plants(text: &str) -> Result<Vec<(RobotParams, Scenario)>> {
        let u = parse(text).map_err(Error::config)?;
        u.plants(&RobotParams::default(), &Scenario::default())
    }

    #[test]
    fn aggregates_by_hand() {
        let c = [1.0, 2.0, 6.0];
        assert_eq!(Aggregate::Mean.apply(&c), 3.0);
        assert_eq!(Aggregate::Worst.apply(&c), 6.0);
        // Population std: sqrt((4 + 1 + 9) / 3).
        let want = 3.0 + 2.0 * (14.0f64 / 3.0).sqrt();
        assert!((Aggregate::MeanStd(2.0).apply(&c) - want).abs() < 1e-15);
        for a in [Aggregate::Mean, Aggregate::Worst, Aggregate::MeanStd(1.0)] {
            assert_eq!(a.apply(&[1.0, f64::INFINITY]), f64::INFINITY);
            assert_eq!(a.apply(&[f64::NAN, 1.0]), f64::INFINITY);
            assert_eq!(a.apply(&[0.25]), 0.25);
        }
    }

    #[test]
    fn aggregate_names_round_trip() {
        for s in ["mean", "worst", "mean+2std", "mean+0.5std"] {
            let a: Aggregate = s.parse().unwrap();
            assert_eq!(a.to_string(), s);
        }
        for s in ["median", "mean+std", "mean+-1std", "mean+nanstd", ""] {
            assert!(s.parse::<Aggregate>().is_err(), "{s}");
        }
    }

    #[test]
    fn listed_and_sampled_plants_in_order() {
        let p = plants(
            "include_nominal = true\n\
             [[plant]]\nmass = [0.1, 0.0, -0.5]\npayload = 0.3\ndisturbance_scale = 2.0\nq0_offset = [0.1, 0, 0]\n\
             [sample]\ncount = 4\nseed = 3\nmass = 0.2\npayload = [0.0, 0.5]\n",
        )
        .unwrap();
        assert_eq!(p.len(), 6);
        assert_eq!(p[0], (RobotParams::default(), Scenario::default()));
        let (r, s) = &p[1];
        assert!((r.masses[0] - 1.2 * 1.1).abs() < 1e-15 && (r.masses[2] - 1.5).abs() < 1e-15);
        assert_eq!(r.payload, 0.3);
        assert_eq!(s.disturbance.amplitude, [0.4, 0.2, 0.2]);
        assert_eq!(s.initial_state().0, [0.1, 0.0, 0.0]);
        for (r, _) in &p[2..] {
            for j in 0..3 {
                let m0 = RobotParams::default().masses[j];
                assert!(r.masses[j] >= 0.8 * m0 && r.masses[j] <= 1.2 * m0);
            }
            assert!((0.0..=0.5).contains(&r.payload));
        }
        // Seeded: the same set twice; another seed, another set.
        let again = plants("[sample]\ncount = 4\nseed = 3\nmass = 0.2\npayload = [0.0, 0.5]\n");
        assert_eq!(again.unwrap(), p[2..].to_vec());
        let other = plants("[sample]\ncount = 4\nseed = 4\nmass = 0.2\npayload = [0.0, 0.5]\n");
        assert_ne!(other.unwrap(), p[2..].to_vec());
    }

    #[test]
    fn bad_uncertainty_is_refused() {
        for (text, says) in [
            ("", "no plants"),
            ("[sample]\ncount = 0\n", "no plants"),
            ("[[plant]]\nmass = [-1.0, 0, 0]\n", "must stay > 0"),
            ("[[plant]]\nlength = [0, -1.5, 0]\n", "must stay > 0"),
            ("[[plant]]\ninertia = [0, 0, -1]\n", "must stay > 0"),
            ("[[plant]]\nmass = [nan, 0, 0]\n", "finite"),
            ("[[plant]]\npayload = -0.5\n", "payload"),
            ("[[plant]]\ndisturbance_scale = -1\n", "disturbance_scale"),
            ("[sample]\ncount = 3\nmass = 1.0\n", "< 1"),
            ("[sample]\ncount = 3\ninertia = nan\n", "half-width"),
            ("[sample]\ncount = 3\npayload = [0.5, 0.1]\n", "lo <= hi"),
            ("[sample]\ncount = 100000\n", "at most"),
        ] {
            match plants(text) {
                Ok(_) => panic!("accepted: {text}"),
                Err(e) => assert!(e.to_string().contains(says), "{text}: {e}"),
            }
        }
        for text in [
            "[[plant]]\nmasss = [0, 0, 0]\n",
            "[sample]\ncount = 2\nspread = 0.1\n",
            "aggregate = \"median\"\n",
            "unknown = 1\n",
        ] {
            assert!(parse(text).is_err(), "accepted: {text}");
        }
    }
}
