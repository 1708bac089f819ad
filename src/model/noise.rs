//! Sensor noise on what a sampled controller measures (`[scenario.noise]`).
//!
//! At every sample t_k = k·Ts the controller reads q + n_q,k and q̇ + n_q̇,k, with every
//! component an independent zero-mean Gaussian of standard deviation σ (per joint). The
//! realization is drawn once per plant from `seed` (ChaCha8, stream = the plant's index in an
//! uncertainty set) and is the same for every gain set (common random numbers: particles are
//! compared on the same noise); the MRSE is taken on the true q.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Standard deviations of the measurement noise and its seed.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Noise {
    /// σ of the noise on each measured joint angle \[rad\].
    pub q: [f64; 3],
    /// σ of the noise on each measured joint velocity [rad/s].
    pub qdot: [f64; 3],
    /// Seed of the realization.
    pub seed: u64,
    /// The plant's index in an uncertainty set (its own stream of the seed); 0 for the
    /// nominal arm. Set by the uncertainty set, not by the configuration.
    #[serde(skip)]
    pub stream: u64,
}

impl Noise {
    /// Refuses a σ that is not a finite number ≥ 0.
    pub fn validate(&self) -> Result<()> {
        if let Some(s) = self
            .q
            .iter()
            .chain(&self.qdot)
            .find(|s| !s.is_finite() || **s < 0.0)
        {
            return Err(Error::config(format!(
                "noise: every standard deviation must be a finite number >= 0, got {s}"
            )));
        }
        Ok(())
    }

    /// The noise of samples 0..count: per sample [n_q1, n_q2, n_q3, n_q̇1, n_q̇2, n_q̇3].
    pub fn realization(&self, count: usize) -> Vec<[f64; 6]> {
        let sigma = [
            self.q[0],
            self.q[1],
            self.q[2],
            self.qdot[0],
            self.qdot[1],
            self.qdot[2],
        ];
        gaussian_samples(&sigma, self.seed, self.stream, count)
            .chunks_exact(6)
            .map(|c| std::array::from_fn(|i| c[i]))
            .collect()
    }
}

/// `count` samples of independent zero-mean Gaussians of standard deviations `sigma`, one
/// sample after another (entry k·len + i is sample k's component i), from stream `stream` of
/// a ChaCha8 seeded with `seed`.
pub fn gaussian_samples(sigma: &[f64], seed: u64, stream: u64, count: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    let mut out = Vec::with_capacity(count * sigma.len());
    for _ in 0..count {
        for s in sigma {
            let z: f64 = StandardNormal.sample(&mut rng);
            out.push(s * z);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn realization_is_seeded_per_stream_and_scaled() {
        let n = Noise {
            q: [1e-3, 2e-3, 0.0],
            qdot: [1e-2; 3],
            seed: 4,
            stream: 0,
        };
        let a = n.realization(20_000);
        assert_eq!(a, n.realization(20_000));
        let other = Noise {
            stream: 1,
            ..n.clone()
        };
        assert_ne!(a, other.realization(20_000));
        // Sample standard deviations within 3 % of σ (20 000 draws: ~0.5 % expected).
        for (j, s) in [1e-3, 2e-3, 0.0, 1e-2, 1e-2, 1e-2].iter().enumerate() {
            let var = a.iter().map(|v| v[j] * v[j]).sum::<f64>() / a.len() as f64;
            assert!((var.sqrt() - s).abs() <= 0.03 * s, "{j}: {}", var.sqrt());
        }
        assert!(Noise {
            q: [-1.0, 0.0, 0.0],
            ..Noise::default()
        }
        .validate()
        .is_err());
    }
}
