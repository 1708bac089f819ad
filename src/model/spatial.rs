//! The spatial algebra of the articulated-body and Newton–Euler algorithms
//! ([`crate::model::chain`]), written out over [`Real`] on 3-vectors and 3×3 matrices (rows):
//! nothing here is a closure or a loop the compiler cannot unroll, so the chain's kernel
//! vectorizes over its lanes as the paper arm's does.

use crate::model::real::Real;

pub(crate) type V3<T> = [T; 3];
pub(crate) type M3<T> = [[T; 3]; 3];

#[inline(always)]
pub(crate) fn splat3<T: Real>(v: &[f64; 3]) -> V3<T> {
    [T::splat(v[0]), T::splat(v[1]), T::splat(v[2])]
}

#[inline(always)]
pub(crate) fn cross<T: Real>(a: &V3<T>, b: &V3<T>) -> V3<T> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline(always)]
pub(crate) fn dot<T: Real>(a: &V3<T>, b: &V3<T>) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
pub(crate) fn add<T: Real>(a: &V3<T>, b: &V3<T>) -> V3<T> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
pub(crate) fn sub<T: Real>(a: &V3<T>, b: &V3<T>) -> V3<T> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
pub(crate) fn scale<T: Real>(a: &V3<T>, k: T) -> V3<T> {
    [a[0] * k, a[1] * k, a[2] * k]
}

/// m v.
#[inline(always)]
pub(crate) fn mv<T: Real>(m: &M3<T>, v: &V3<T>) -> V3<T> {
    let mut r = [T::default(); 3];
    for i in 0..3 {
        r[i] = m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2];
    }
    r
}

/// mᵀ v.
#[inline(always)]
pub(crate) fn mtv<T: Real>(m: &M3<T>, v: &V3<T>) -> V3<T> {
    let mut r = [T::default(); 3];
    for i in 0..3 {
        r[i] = m[0][i] * v[0] + m[1][i] * v[1] + m[2][i] * v[2];
    }
    r
}

/// a b.
#[inline(always)]
pub(crate) fn mm<T: Real>(a: &M3<T>, b: &M3<T>) -> M3<T> {
    let mut r = [[T::default(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}

/// Eᵀ m E.
#[inline(always)]
pub(crate) fn congruence<T: Real>(e: &M3<T>, m: &M3<T>) -> M3<T> {
    let me = mm(m, e);
    let mut r = [[T::default(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = e[0][i] * me[0][j] + e[1][i] * me[1][j] + e[2][i] * me[2][j];
        }
    }
    r
}

/// m [r]×: column j of the result is m (r × e_j).
#[inline(always)]
pub(crate) fn times_cross<T: Real>(m: &M3<T>, r: &V3<T>) -> M3<T> {
    let mut o = [[T::default(); 3]; 3];
    for i in 0..3 {
        // (m [r]×)_i = row_i(m) [r]× = −(r × row_i)ᵀ ... written out:
        o[i][0] = m[i][1] * r[2] - m[i][2] * r[1];
        o[i][1] = m[i][2] * r[0] - m[i][0] * r[2];
        o[i][2] = m[i][0] * r[1] - m[i][1] * r[0];
    }
    o
}

/// [r]× m: column j of the result is r × (column j of m).
#[inline(always)]
pub(crate) fn cross_times<T: Real>(r: &V3<T>, m: &M3<T>) -> M3<T> {
    let mut o = [[T::default(); 3]; 3];
    for j in 0..3 {
        let c = [m[0][j], m[1][j], m[2][j]];
        let x = cross(r, &c);
        o[0][j] = x[0];
        o[1][j] = x[1];
        o[2][j] = x[2];
    }
    o
}

/// A spatial inertia [A B; Bᵀ C] (angular; linear), acting on a motion (ω, v) as
/// (A ω + B v, Bᵀ ω + C v).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Inertia6<T> {
    pub a: M3<T>,
    pub b: M3<T>,
    pub c: M3<T>,
}

impl<T: Real> Inertia6<T> {
    #[inline(always)]
    pub fn times(&self, w: &V3<T>, v: &V3<T>) -> (V3<T>, V3<T>) {
        (
            add(&mv(&self.a, w), &mv(&self.b, v)),
            add(&mtv(&self.b, w), &mv(&self.c, v)),
        )
    }

    /// Xᵀ I X for X = [E 0; −E [r]× E], the motion transform from the parent frame to this
    /// body's (E rotates parent coordinates into the body's, r is the body's origin in the
    /// parent frame): the same inertia seen from the parent.
    #[inline(always)]
    pub fn seen_from_parent(&self, e: &M3<T>, r: &V3<T>) -> Inertia6<T> {
        let a = congruence(e, &self.a);
        let b = congruence(e, &self.b);
        let c = congruence(e, &self.c);
        // A'' = A − B[r]× + [r]×Bᵀ − [r]×C[r]×, B'' = B + [r]×C, C'' = C.
        let rc = cross_times(r, &c);
        let b2 = {
            let mut o = b;
            for i in 0..3 {
                for j in 0..3 {
                    o[i][j] = b[i][j] + rc[i][j];
                }
            }
            o
        };
        let b_rx = times_cross(&b, r);
        let rcr = times_cross(&rc, r);
        let mut a2 = a;
        for i in 0..3 {
            for j in 0..3 {
                // [r]×Bᵀ = −(B[r]×)ᵀ.
                a2[i][j] = a[i][j] - b_rx[i][j] - b_rx[j][i] - rcr[i][j];
            }
        }
        Inertia6 { a: a2, b: b2, c }
    }
}
