//! Particle swarm optimization (Section IV, eqs. 9, 11, 12; Table 2), run on the host.
//!
//! The swarm is ask/tell: [`Swarm::positions`] gives the whole swarm's positions, the caller
//! evaluates them in one batch, [`Swarm::tell`] takes the costs back and moves the swarm. So
//! the optimizer never knows which backend evaluates, and many swarms can share one batch.
//!
//! Update rule (eq. 9 with the constriction of eqs. 11–12 folded into w, c1, c2):
//! v ← w v + c1 r1 (pBest − x) + c2 r2 (gBest − x), v clamped to ±v_max, x ← x + v, x clamped
//! to the bounds. pBest and gBest change only on strict improvement. Iteration 1 evaluates the
//! initial swarm; each iteration adds one entry (best cost so far) to the history.

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::choice::Choice;
use crate::error::{Error, Result};
use crate::model::controller::{RISE_LOWER, RISE_UPPER};

/// Largest swarm accepted (its state is a few vectors of `particles × dim` f64).
pub const MAX_PARTICLES: usize = 10_000_000;
/// Largest iteration count accepted.
pub const MAX_ITERATIONS: usize = 1_000_000;

/// Table 2, every entry configurable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PsoSettings {
    /// Population size.
    pub particles: usize,
    /// Number of iterations k; iteration 1 is the evaluation of the initial swarm.
    pub iterations: usize,
    /// Inertia weight w = χ (eq. 12).
    pub inertia: f64,
    /// Cognitive factor c1 = χ φ1.
    pub c1: f64,
    /// Social factor c2 = χ φ2.
    pub c2: f64,
    /// Velocity bound v_max, the same in every dimension.
    pub vmax: f64,
    /// Lower bound of the search box (ks, β1, α2).
    pub lower: Vec<f64>,
    /// Upper bound of the search box.
    pub upper: Vec<f64>,
    /// Whose best a particle follows: the swarm's (`gbest`, the paper's) or its ring
    /// neighbourhood's (`ring`, lbest with `neighbors` on each side).
    pub topology: Topology,
    /// Neighbours on each side in the `ring` topology.
    pub neighbors: usize,
    /// With a value, the inertia weight falls linearly from `inertia` (iteration 2) to this
    /// (the last iteration) instead of staying at the constriction value.
    pub inertia_end: Option<f64>,
    /// What a coordinate that leaves the box does.
    pub boundary: Boundary,
    /// Stop early once the best cost has not improved by more than `stall_tolerance`
    /// (relative) for this many iterations.
    pub stall_iterations: Option<usize>,
    /// The relative improvement below which an iteration counts as stalled.
    pub stall_tolerance: f64,
    /// Re-evaluate every position that would become the swarm's best with a second, exact
    /// evaluator before it counts (the f64 reference behind an f32 backend), so the best cost
    /// and the history are the verifier's. Callers without a verifier ignore it.
    pub verify_best: bool,
}

/// Whose best a particle follows (the social term of eq. 13).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Topology {
    /// The swarm's best (the paper's).
    Gbest,
    /// The best of its `neighbors` on each side on a ring (lbest).
    Ring,
}

// No help: --help lists these values bare.
impl Choice for Topology {
    const ALL: &'static [Self] = &[Topology::Gbest, Topology::Ring];
    fn name(self) -> &'static str {
        match self {
            Topology::Gbest => "gbest",
            Topology::Ring => "ring",
        }
    }
}

/// What a coordinate that leaves the search box does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Boundary {
    /// Clamp to the bound (the paper's).
    Clamp,
    /// Mirror back into the box and reverse the velocity.
    Reflect,
    /// Redraw the coordinate uniformly in the box.
    Random,
}

impl Choice for Boundary {
    const ALL: &'static [Self] = &[Boundary::Clamp, Boundary::Reflect, Boundary::Random];
    fn name(self) -> &'static str {
        match self {
            Boundary::Clamp => "clamp",
            Boundary::Reflect => "reflect",
            Boundary::Random => "random",
        }
    }
    fn help(self) -> Option<&'static str> {
        Some(match self {
            Boundary::Clamp => "Clamp to the bound (the paper's)",
            Boundary::Reflect => "Mirror back into the box and reverse the velocity",
            Boundary::Random => "Redraw the coordinate uniformly in the box",
        })
    }
}

/// χ of eq. (11) for φ1 = φ2 = 2.05, as the paper rounds it.
pub const CHI: f64 = 0.7298;

impl Default for PsoSettings {
    fn default() -> Self {
        PsoSettings {
            particles: 20,
            iterations: 50,
            inertia: CHI,
            c1: 1.4962,
            c2: 1.4962,
            vmax: 3.0,
            lower: RISE_LOWER.to_vec(),
            upper: RISE_UPPER.to_vec(),
            topology: Topology::Gbest,
            neighbors: 1,
            inertia_end: None,
            boundary: Boundary::Clamp,
            stall_iterations: None,
            stall_tolerance: 0.0,
            verify_best: false,
        }
    }
}

impl PsoSettings {
    /// The search space's dimension D: 3 gains, or 4 with α1 tuned.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// Refuses settings no PSO can run with: sizes out of range, bounds of another length
    /// than `dim` or with lower ≥ upper, a non-positive v_max, non-finite factors.
    pub fn validate(&self, dim: usize) -> Result<()> {
        if self.particles == 0 || self.particles > MAX_PARTICLES {
            return Err(Error::config(format!(
                "particles must be in 1..={MAX_PARTICLES}, got {}",
                self.particles
            )));
        }
        if self.iterations == 0 || self.iterations > MAX_ITERATIONS {
            return Err(Error::config(format!(
                "iterations must be in 1..={MAX_ITERATIONS}, got {}",
                self.iterations
            )));
        }
        for (name, v) in [("inertia", self.inertia), ("c1", self.c1), ("c2", self.c2)] {
            if !v.is_finite() || v < 0.0 {
                return Err(Error::config(format!(
                    "{name} must be a finite number >= 0, got {v}"
                )));
            }
        }
        if let Some(w) = self.inertia_end {
            if !w.is_finite() || w < 0.0 {
                return Err(Error::config(format!(
                    "inertia_end must be a finite number >= 0, got {w}"
                )));
            }
        }
        if self.topology == Topology::Ring
            && (self.neighbors == 0 || 2 * self.neighbors >= self.particles.max(2))
        {
            return Err(Error::config(format!(
                "ring topology needs 1 <= neighbors < particles/2, got {} with {} particles",
                self.neighbors, self.particles
            )));
        }
        if self.stall_iterations == Some(0) {
            return Err(Error::config("stall_iterations must be at least 1"));
        }
        if !self.stall_tolerance.is_finite() || self.stall_tolerance < 0.0 {
            return Err(Error::config(format!(
                "stall_tolerance must be a finite number >= 0, got {}",
                self.stall_tolerance
            )));
        }
        if !self.vmax.is_finite() || self.vmax <= 0.0 {
            return Err(Error::config(format!(
                "vmax must be a finite number > 0, got {}",
                self.vmax
            )));
        }
        if self.lower.len() != dim || self.upper.len() != dim {
            return Err(Error::config(format!(
                "bounds must have {dim} values each, got lower {} and upper {}",
                self.lower.len(),
                self.upper.len()
            )));
        }
        for (d, (lo, hi)) in self.lower.iter().zip(&self.upper).enumerate() {
            if !lo.is_finite() || !hi.is_finite() || lo >= hi {
                return Err(Error::config(format!(
                    "bounds of dimension {}: need finite lower < upper, got {lo} and {hi}",
                    d + 1
                )));
            }
        }
        Ok(())
    }
}

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The iteration cap.
    Iterations,
    /// No improvement beyond the tolerance for `stall_iterations` iterations.
    Stall,
}

/// One swarm's state.
pub struct Swarm {
    settings: PsoSettings,
    dim: usize,
    rng: ChaCha8Rng,
    x: Vec<f64>,
    v: Vec<f64>,
    pbest_x: Vec<f64>,
    pbest_f: Vec<f64>,
    gbest_x: Vec<f64>,
    gbest_f: f64,
    history: Vec<f64>,
    stop: Option<StopReason>,
}

/// A uniform number in [0, 1) from 53 random bits: portable across machines and crate versions.
#[inline]
fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// `n` points uniform in the box [lower, upper] (particle-major) from a ChaCha8 stream seeded
/// with `seed`: the draws a swarm's initial positions use.
pub fn uniform_in_box(lower: &[f64], upper: &[f64], n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    draw_in_box(&mut rng, lower, upper, n)
}

fn draw_in_box(rng: &mut ChaCha8Rng, lower: &[f64], upper: &[f64], n: usize) -> Vec<f64> {
    let mut x = Vec::with_capacity(n * lower.len());
    for _ in 0..n {
        for (lo, hi) in lower.iter().zip(upper) {
            x.push(lo + uniform(rng) * (hi - lo));
        }
    }
    x
}

impl Swarm {
    /// Positions uniform in the box, velocities uniform in ±v_max, from a ChaCha8 stream seeded
    /// with `seed`.
    pub fn new(settings: &PsoSettings, seed: u64) -> Result<Swarm> {
        let dim = settings.dim();
        settings.validate(dim)?;
        let n = settings.particles;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x = draw_in_box(&mut rng, &settings.lower, &settings.upper, n);
        let vmax = settings.vmax;
        let v = (0..n * dim)
            .map(|_| -vmax + 2.0 * vmax * uniform(&mut rng))
            .collect();
        Ok(Swarm {
            settings: settings.clone(),
            dim,
            rng,
            pbest_x: x.clone(),
            x,
            v,
            pbest_f: vec![f64::INFINITY; n],
            gbest_x: vec![0.0; dim],
            gbest_f: f64::INFINITY,
            history: Vec::with_capacity(settings.iterations),
            stop: None,
        })
    }

    /// The search space's dimension D.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// Positions to evaluate next, particle-major (`particles × dim`).
    pub fn positions(&self) -> &[f64] {
        &self.x
    }
    /// Whether the swarm has stopped (its iterations are spent, or it stalled).
    pub fn is_done(&self) -> bool {
        self.stop.is_some()
    }
    /// The best cost after each iteration so far.
    pub fn history(&self) -> &[f64] {
        &self.history
    }
    /// The best position so far and its cost (+∞ before any finite evaluation).
    pub fn best(&self) -> (&[f64], f64) {
        (&self.gbest_x, self.gbest_f)
    }

    /// The particles whose cost in `costs` (for [`Swarm::positions`]) could make them a best
    /// that steers the swarm in [`Swarm::tell`], and their positions (`k × dim`): in gbest,
    /// those below the swarm's best so far; in a ring, those below their own pBest and below
    /// the best pBest of some neighbourhood they belong to (the swarm's best is then among
    /// them too). On the first iteration, every particle with a finite cost.
    pub fn candidates(&self, costs: &[f64]) -> (Vec<usize>, Vec<f64>) {
        let first = self.history.is_empty();
        let idx: Vec<usize> = match self.settings.topology {
            Topology::Gbest => (0..costs.len())
                .filter(|&i| costs[i] < self.gbest_f)
                .collect(),
            Topology::Ring if first => (0..costs.len()).filter(|&i| costs[i].is_finite()).collect(),
            Topology::Ring => {
                let (n, k) = (self.settings.particles, self.settings.neighbors);
                let ring = |i: usize| (0..=2 * k).map(move |o| (i + n + o - k) % n);
                let hood_best: Vec<f64> = (0..n)
                    .map(|j| {
                        ring(j)
                            .map(|l| self.pbest_f[l])
                            .fold(f64::INFINITY, f64::min)
                    })
                    .collect();
                (0..costs.len())
                    .filter(|&i| {
                        costs[i] < self.pbest_f[i] && ring(i).any(|j| costs[i] < hood_best[j])
                    })
                    .collect()
            }
        };
        let dim = self.dim;
        let x = idx
            .iter()
            .flat_map(|&i| self.x[i * dim..(i + 1) * dim].iter().copied())
            .collect();
        (idx, x)
    }

    /// Takes the costs of [`Swarm::positions`], updates pBest/gBest, records the iteration, and
    /// moves the swarm if iterations remain. NaN costs count as +∞.
    pub fn tell(&mut self, costs: &[f64]) {
        let (n, dim) = (self.settings.particles, self.dim);
        assert_eq!(costs.len(), n, "one cost per particle");
        assert!(!self.is_done(), "tell after the last iteration");
        let first = self.history.is_empty();
        for i in 0..n {
            let f = if costs[i].is_nan() {
                f64::INFINITY
            } else {
                costs[i]
            };
            let xi = &self.x[i * dim..(i + 1) * dim];
            // On the first iteration every particle's pBest is its start, whatever its cost.
            if first || f < self.pbest_f[i] {
                self.pbest_f[i] = f;
                self.pbest_x[i * dim..(i + 1) * dim].copy_from_slice(xi);
            }
            if (first && i == 0) || f < self.gbest_f {
                self.gbest_f = f;
                self.gbest_x.copy_from_slice(xi);
            }
        }
        self.history.push(self.gbest_f);
        if self.history.len() >= self.settings.iterations {
            self.stop = Some(StopReason::Iterations);
        } else if self.stalled() {
            self.stop = Some(StopReason::Stall);
        } else {
            self.advance();
        }
    }

    /// The best cost has not improved by more than the tolerance over the last
    /// `stall_iterations` iterations.
    fn stalled(&self) -> bool {
        let Some(n) = self.settings.stall_iterations else {
            return false;
        };
        let h = &self.history;
        if h.len() <= n {
            return false;
        }
        let (then, now) = (h[h.len() - 1 - n], h[h.len() - 1]);
        if !then.is_finite() {
            return false;
        }
        then - now <= self.settings.stall_tolerance * then.abs()
    }

    /// The attractor of particle i's social term: the swarm's best, or its ring's.
    fn social_best(&self, i: usize) -> &[f64] {
        let dim = self.dim;
        match self.settings.topology {
            Topology::Gbest => &self.gbest_x,
            Topology::Ring => {
                let n = self.settings.particles;
                let k = self.settings.neighbors;
                let mut best = i;
                for off in 1..=k {
                    for j in [(i + off) % n, (i + n - off) % n] {
                        if self.pbest_f[j] < self.pbest_f[best] {
                            best = j;
                        }
                    }
                }
                &self.pbest_x[best * dim..(best + 1) * dim]
            }
        }
    }

    /// Eq. (9): velocity update, velocity clamp, position update, boundary handling.
    fn advance(&mut self) {
        let s = self.settings.clone();
        let dim = self.dim;
        // The inertia weight of the step into iteration k+1 (k = iterations done so far).
        let w = match s.inertia_end {
            None => s.inertia,
            Some(end) => {
                let span = (s.iterations.max(2) - 2) as f64;
                let frac = if span > 0.0 {
                    (self.history.len() - 1) as f64 / span
                } else {
                    1.0
                };
                s.inertia + (end - s.inertia) * frac.min(1.0)
            }
        };
        // Social attractors from the pBests as they stand (a synchronous update).
        let social: Vec<f64> = match s.topology {
            Topology::Gbest => Vec::new(),
            Topology::Ring => (0..s.particles)
                .flat_map(|i| self.social_best(i).to_vec())
                .collect(),
        };
        for i in 0..s.particles {
            for d in 0..dim {
                let k = i * dim + d;
                let r1 = uniform(&mut self.rng);
                let r2 = uniform(&mut self.rng);
                let x = self.x[k];
                let g = match s.topology {
                    Topology::Gbest => self.gbest_x[d],
                    Topology::Ring => social[k],
                };
                let v = w * self.v[k] + s.c1 * r1 * (self.pbest_x[k] - x) + s.c2 * r2 * (g - x);
                let mut v = v.clamp(-s.vmax, s.vmax);
                let (lo, hi) = (s.lower[d], s.upper[d]);
                let mut xn = x + v;
                if xn < lo || xn > hi {
                    match s.boundary {
                        Boundary::Clamp => xn = xn.clamp(lo, hi),
                        Boundary::Reflect => {
                            xn = if xn < lo {
                                lo + (lo - xn)
                            } else {
                                hi - (xn - hi)
                            };
                            xn = xn.clamp(lo, hi);
                            v = -v;
                        }
                        Boundary::Random => xn = lo + uniform(&mut self.rng) * (hi - lo),
                    }
                }
                self.v[k] = v;
                self.x[k] = xn;
            }
        }
    }

    /// The finished swarm's result.
    pub fn into_result(self) -> PsoResult {
        PsoResult {
            best: self.gbest_x,
            best_cost: self.gbest_f,
            evaluations: self.history.len() * self.settings.particles,
            history: self.history,
            stop: self.stop.unwrap_or(StopReason::Iterations),
        }
    }
}

/// What a finished run reports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PsoResult {
    /// The best position found (ks, β1, α2 and, when tuned, α1).
    pub best: Vec<f64>,
    /// Its cost; +∞ when every evaluation diverged.
    pub best_cost: f64,
    /// Best cost so far after each iteration.
    pub history: Vec<f64>,
    /// Gain sets evaluated: iterations run × particles.
    pub evaluations: usize,
    /// Why the run stopped.
    pub stop: StopReason,
}

/// Runs one swarm to the end; `cost` evaluates a whole swarm (`particles × dim` positions) per
/// call. `on_iteration(k, best)` is called after each iteration.
pub fn minimize(
    settings: &PsoSettings,
    seed: u64,
    cost: impl FnMut(&[f64]) -> Result<Vec<f64>>,
    on_iteration: impl FnMut(usize, f64),
) -> Result<PsoResult> {
    minimize_verified(settings, seed, cost, None, on_iteration)
}

/// A verifier: the exact costs of `k × dim` positions.
pub type Verify<'a> = &'a mut dyn FnMut(&[f64]) -> Result<Vec<f64>>;

/// [`minimize`] where, with `verify`, each iteration's [`Swarm::candidates`] are re-evaluated
/// by it before the swarm is told: the best cost is always a verified one.
pub fn minimize_verified(
    settings: &PsoSettings,
    seed: u64,
    cost: impl FnMut(&[f64]) -> Result<Vec<f64>>,
    verify: Option<Verify>,
    on_iteration: impl FnMut(usize, f64),
) -> Result<PsoResult> {
    minimize_until(settings, seed, cost, verify, &never, on_iteration)
}

/// A stop check that never fires: what [`minimize_verified`] and `crate::drive::swarm::tune` pass to the
/// `_until` forms.
pub fn never() -> Result<()> {
    Ok(())
}

/// [`minimize_verified`] with a stop check, as [`crate::study::Waves::stop`] is for a study:
/// `stop()` is asked before every iteration, and an error from it (a signal, a
/// KeyboardInterrupt) ends the run there and is returned. A stop that never fires changes
/// nothing: the run is [`minimize_verified`]'s, to the bit.
pub fn minimize_until(
    settings: &PsoSettings,
    seed: u64,
    mut cost: impl FnMut(&[f64]) -> Result<Vec<f64>>,
    mut verify: Option<Verify>,
    stop: &dyn Fn() -> Result<()>,
    mut on_iteration: impl FnMut(usize, f64),
) -> Result<PsoResult> {
    let mut swarm = Swarm::new(settings, seed)?;
    while !swarm.is_done() {
        stop()?;
        let mut costs = cost(swarm.positions())?;
        if let Some(v) = verify.as_deref_mut() {
            let (idx, x) = swarm.candidates(&costs);
            if !idx.is_empty() {
                for (&i, c) in idx.iter().zip(v(&x)?) {
                    costs[i] = c;
                }
            }
        }
        swarm.tell(&costs);
        on_iteration(swarm.history().len(), swarm.best().1);
    }
    Ok(swarm.into_result())
}

#[cfg(test)]
mod tests;
