//! A C² cubic spline through sampled joint angles: the desired trajectory of a
//! `[scenario.desired]` `file` (see [`crate::model::trajectory`]).
//!
//! On each interval [t_i, t_{i+1}] of length h the spline of one joint is, with
//! a = (t_{i+1} − t)/h, b = (t − t_i)/h and M_i its second derivative at knot i,
//!
//! ```text
//! s(t) = a q_i + b q_{i+1} + ((a³ − a) M_i + (b³ − b) M_{i+1}) h²/6
//! ```
//!
//! so s interpolates the knots, s'' = a M_i + b M_{i+1} is continuous by construction, and the
//! tridiagonal system for the M_i makes s' continuous. The two missing conditions are
//! *not-a-knot*: s''' is continuous at t_1 and at t_{n−2} (the first two and the last two
//! intervals are one cubic each), which keeps the O(h⁴) accuracy of sampled smooth motion up
//! to the ends, where a *natural* spline would force q̈_d = 0.

use std::path::Path;
use std::sync::Arc;

use crate::error::{Error, Result};

/// A not-a-knot cubic spline per joint on shared knots t_0 < t_1 < … < t_{n−1} (n ≥ 4).
///
/// The knot data sits behind an [`Arc`]: cloning a spline (a scenario per plant) copies no
/// knots. Outside [t_0, t_{n−1}] the end cubics continue. Two splines are equal when their
/// knots are (wherever they were read from).
#[derive(Clone, Debug)]
pub struct CubicSpline {
    knots: Arc<Knots>,
    /// The file the points were read from, for messages.
    source: Option<Arc<Path>>,
}

#[derive(Debug)]
struct Knots {
    t: Vec<f64>,
    /// The sampled angles, per joint.
    q: [Vec<f64>; 3],
    /// The spline's second derivatives at the knots, per joint.
    m: [Vec<f64>; 3],
}

impl PartialEq for CubicSpline {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.knots, &other.knots)
            || (self.knots.t == other.knots.t && self.knots.q == other.knots.q)
    }
}

impl CubicSpline {
    /// The spline through the points (t_i, q_i) of each joint: `t` strictly increasing, at
    /// least 4 points, every number finite; the error (an [`Error::Config`]) names the first
    /// point (1-based) that breaks a rule.
    pub fn new(t: Vec<f64>, q: [Vec<f64>; 3]) -> Result<CubicSpline> {
        let n = t.len();
        if let Some(j) = (0..3).find(|&j| q[j].len() != n) {
            return Err(Error::config(format!(
                "{n} times but {} angles of joint {}",
                q[j].len(),
                j + 1
            )));
        }
        if n < 4 {
            return Err(Error::config(format!(
                "{n} points; a cubic spline needs at least 4"
            )));
        }
        for i in 0..n {
            if !t[i].is_finite() || q.iter().any(|qj| !qj[i].is_finite()) {
                return Err(Error::config(format!(
                    "point {}: not a finite number",
                    i + 1
                )));
            }
            if i > 0 && t[i] <= t[i - 1] {
                return Err(Error::config(format!(
                    "point {}: t = {} is not after the previous t = {} (t must increase strictly)",
                    i + 1,
                    t[i],
                    t[i - 1]
                )));
            }
        }
        let m = not_a_knot_moments(&t, &q);
        Ok(CubicSpline {
            knots: Arc::new(Knots { t, q, m }),
            source: None,
        })
    }

    /// The same spline, marked as read from `path` (which messages then name).
    pub fn with_source(mut self, path: &Path) -> CubicSpline {
        self.source = Some(Arc::from(path));
        self
    }

    /// The file the points were read from, if they were.
    pub fn source(&self) -> Option<&Path> {
        self.source.as_deref()
    }

    /// The knot times t_0 … t_{n−1} \[s\].
    pub fn times(&self) -> &[f64] {
        &self.knots.t
    }

    /// The sampled angles of joint `j` (0, 1 or 2) at the knots \[rad\].
    pub fn angles(&self, j: usize) -> &[f64] {
        &self.knots.q[j]
    }

    /// The number of knots.
    pub fn len(&self) -> usize {
        self.knots.t.len()
    }

    /// Always false: a spline has at least 4 knots.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The interval [t_i, t_{i+1}] holding t (the first or last one outside the knots).
    #[inline]
    fn interval(&self, t: f64) -> usize {
        let ts = &self.knots.t;
        ts.partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(ts.len() - 2)
    }

    /// q_d and q̇_d at t.
    #[inline]
    pub fn eval(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let (q, dq, _) = self.eval_in(self.interval(t), t);
        (q, dq)
    }

    /// q̈_d at t.
    #[inline]
    pub fn second_derivative(&self, t: f64) -> [f64; 3] {
        self.eval_in(self.interval(t), t).2
    }

    /// Value, first and second derivative at t of the cubic of interval i.
    #[inline]
    fn eval_in(&self, i: usize, t: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let k = &*self.knots;
        let h = k.t[i + 1] - k.t[i];
        let a = (k.t[i + 1] - t) / h;
        let b = (t - k.t[i]) / h;
        let mut v = [0.0; 3];
        let mut dv = [0.0; 3];
        let mut ddv = [0.0; 3];
        for j in 0..3 {
            let (q0, q1) = (k.q[j][i], k.q[j][i + 1]);
            let (m0, m1) = (k.m[j][i], k.m[j][i + 1]);
            v[j] = a * q0 + b * q1 + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * (h * h / 6.0);
            dv[j] =
                (q1 - q0) / h + ((1.0 - 3.0 * a * a) * m0 + (3.0 * b * b - 1.0) * m1) * (h / 6.0);
            ddv[j] = a * m0 + b * m1;
        }
        (v, dv, ddv)
    }
}

/// The second derivatives M_0 … M_{n−1} of the not-a-knot spline of each joint (n ≥ 4).
///
/// Continuity of s' at the interior knots i = 1 … n−2 reads
/// h_{i−1} M_{i−1} + 2(h_{i−1} + h_i) M_i + h_i M_{i+1} = 6 (Δ_i − Δ_{i−1}), Δ_i the slope of
/// interval i. Not-a-knot gives M_0 = ((h_0 + h_1) M_1 − h_0 M_2)/h_1 and its mirror at the
/// right end; putting them into the first and last rows leaves a strictly diagonally dominant
/// tridiagonal system in M_1 … M_{n−2}, solved without pivoting (Thomas), once for the three
/// joints.
fn not_a_knot_moments(t: &[f64], q: &[Vec<f64>; 3]) -> [Vec<f64>; 3] {
    let n = t.len();
    let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    // Row r (0-based) of the system is interior knot i = r + 1: sub[r] M_i−1 + diag[r] M_i +
    // sup[r] M_i+1.
    let k = n - 2;
    let mut sub: Vec<f64> = (0..k).map(|r| h[r]).collect();
    let mut diag: Vec<f64> = (0..k).map(|r| 2.0 * (h[r] + h[r + 1])).collect();
    let mut sup: Vec<f64> = (0..k).map(|r| h[r + 1]).collect();
    let (h0, h1) = (h[0], h[1]);
    diag[0] += h0 * (h0 + h1) / h1;
    sup[0] -= h0 * h0 / h1;
    let (hl, hp) = (h[n - 2], h[n - 3]);
    diag[k - 1] += hl * (hl + hp) / hp;
    sub[k - 1] -= hl * hl / hp;
    // Forward elimination, shared by the joints.
    let mut c = vec![0.0; k];
    let mut denom = vec![0.0; k];
    denom[0] = diag[0];
    for r in 1..k {
        c[r - 1] = sup[r - 1] / denom[r - 1];
        denom[r] = diag[r] - sub[r] * c[r - 1];
    }
    std::array::from_fn(|j| {
        let y = &q[j];
        let slope = |i: usize| (y[i + 1] - y[i]) / h[i];
        let mut m = vec![0.0; n];
        // Forward substitution into m[1..=k], then back substitution.
        for r in 0..k {
            let d = 6.0 * (slope(r + 1) - slope(r));
            m[r + 1] = if r == 0 {
                d / denom[0]
            } else {
                (d - sub[r] * m[r]) / denom[r]
            };
        }
        for r in (0..k - 1).rev() {
            m[r + 1] -= c[r] * m[r + 2];
        }
        m[0] = ((h0 + h1) * m[1] - h0 * m[2]) / h1;
        m[n - 1] = ((hl + hp) * m[n - 2] - hl * m[n - 3]) / hp;
        m
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uneven knots and three unrelated joints.
    fn uneven() -> CubicSpline {
        let t: Vec<f64> = (0..40)
            .map(|i| {
                let x = i as f64;
                0.3 * x + 0.1 * (1.7 * x).sin()
            })
            .collect();
        let q = [
            t.iter().map(|x| (1.3 * x).sin() + 0.2 * x).collect(),
            t.iter().map(|x| (0.4 * x * x).cos()).collect(),
            t.iter().map(|x| 2.0 - x.exp() / 1e4).collect(),
        ];
        CubicSpline::new(t, q).unwrap()
    }

    #[test]
    fn interpolates_the_knots_and_is_c2() {
        let s = uneven();
        let k = &*s.knots;
        let n = s.len();
        for i in 0..n {
            let (q, _) = s.eval(k.t[i]);
            for j in 0..3 {
                let want = k.q[j][i];
                assert!(
                    (q[j] - want).abs() <= 1e-15 * want.abs().max(1.0),
                    "knot {i} joint {j}: {} vs {want}",
                    q[j]
                );
            }
        }
        // At each interior knot the cubics on either side agree in value, slope and curvature;
        // the slopes agreeing is what the tridiagonal solve is for.
        let mut worst = [0.0f64; 3];
        for i in 1..n - 1 {
            let (l, r) = (s.eval_in(i - 1, k.t[i]), s.eval_in(i, k.t[i]));
            for j in 0..3 {
                let scale = l.2[j].abs().max(1.0);
                worst[0] = worst[0].max((l.0[j] - r.0[j]).abs());
                worst[1] = worst[1].max((l.1[j] - r.1[j]).abs() / scale);
                worst[2] = worst[2].max((l.2[j] - r.2[j]).abs() / scale);
            }
        }
        eprintln!("largest jumps at the interior knots (value, slope, curvature): {worst:?}");
        assert!(worst[0] <= 1e-15, "{worst:?}");
        assert!(worst[1] <= 1e-12, "{worst:?}");
        assert!(worst[2] <= 1e-9, "{worst:?}");
    }

    #[test]
    fn not_a_knot_ends_and_cubics_reproduced() {
        // A cubic polynomial is its own not-a-knot spline, q̈ at the ends included (a natural
        // spline would give 0 there).
        let t: Vec<f64> = vec![-1.0, -0.2, 0.5, 0.9, 2.0, 3.5];
        let p = |x: f64| 0.5 - x + 0.25 * x * x - 0.125 * x * x * x;
        let dp = |x: f64| -1.0 + 0.5 * x - 0.375 * x * x;
        let ddp = |x: f64| 0.5 - 0.75 * x;
        let q = [
            t.iter().map(|&x| p(x)).collect(),
            t.iter().map(|&x| 2.0 * p(x)).collect(),
            t.iter().map(|&x| -p(x)).collect(),
        ];
        let s = CubicSpline::new(t, q).unwrap();
        for x in [-1.3, -1.0, -0.7, 0.0, 1.1, 2.7, 3.5, 3.9] {
            let (v, dv) = s.eval(x);
            let ddv = s.second_derivative(x);
            for (j, f) in [1.0, 2.0, -1.0].into_iter().enumerate() {
                assert!((v[j] - f * p(x)).abs() < 1e-13, "{x} {j}");
                assert!((dv[j] - f * dp(x)).abs() < 1e-13, "{x} {j}");
                assert!((ddv[j] - f * ddp(x)).abs() < 1e-12, "{x} {j}");
            }
        }
        // Four points: one cubic.
        let t = vec![0.0, 1.0, 1.5, 4.0];
        let q = std::array::from_fn(|_| t.iter().map(|&x| p(x)).collect());
        let s = CubicSpline::new(t, q).unwrap();
        assert!((s.second_derivative(0.0)[0] - ddp(0.0)).abs() < 1e-13);
        // Third derivative continuous at t_1 and t_{n−2} on uneven knots.
        let s = uneven();
        let k = &*s.knots;
        let n = s.len();
        let third = |i: usize, j: usize| (k.m[j][i + 1] - k.m[j][i]) / (k.t[i + 1] - k.t[i]);
        for j in 0..3 {
            for (a, b) in [(0, 1), (n - 3, n - 2)] {
                let (x, y) = (third(a, j), third(b, j));
                assert!((x - y).abs() <= 1e-9 * x.abs().max(1.0), "{j}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn bad_points_are_refused() {
        let t = || vec![0.0, 1.0, 2.0, 3.0];
        let q = |v: Vec<f64>| [v.clone(), v.clone(), v];
        assert!(CubicSpline::new(t(), q(vec![0.0; 4])).is_ok());
        let e = |t: Vec<f64>, q: [Vec<f64>; 3]| CubicSpline::new(t, q).unwrap_err().to_string();
        assert!(e(vec![0.0, 1.0, 2.0], q(vec![0.0; 3])).contains("at least 4"));
        assert!(e(t(), q(vec![0.0; 3])).contains("4 times but 3"));
        assert!(e(vec![0.0, 1.0, 1.0, 3.0], q(vec![0.0; 4])).contains("point 3"));
        assert!(e(vec![0.0, 1.0, 2.0, f64::NAN], q(vec![0.0; 4])).contains("point 4"));
        assert!(e(t(), q(vec![0.0, f64::INFINITY, 0.0, 0.0])).contains("point 2"));
    }
}
