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
}

/// A symmetric 3×3 matrix by its upper triangle: (s00, s11, s22, s01, s02, s12).
pub(crate) type Sym3<T> = [T; 6];

/// The symmetric matrix's entry (i, j).
#[inline(always)]
pub(crate) fn sym_at<T: Copy>(s: &Sym3<T>, i: usize, j: usize) -> T {
    const IDX: [[usize; 3]; 3] = [[0, 3, 4], [3, 1, 5], [4, 5, 2]];
    s[IDX[i][j]]
}

/// s v for a symmetric s.
#[inline(always)]
pub(crate) fn sym_mv<T: Real>(s: &Sym3<T>, v: &V3<T>) -> V3<T> {
    [
        s[0] * v[0] + s[3] * v[1] + s[4] * v[2],
        s[3] * v[0] + s[1] * v[1] + s[5] * v[2],
        s[4] * v[0] + s[5] * v[1] + s[2] * v[2],
    ]
}

/// R s Rᵀ for a symmetric s: the symmetric matrix s in the frame R rotates into.
#[inline(always)]
pub(crate) fn sym_rotated<T: Real>(r: &M3<T>, s: &Sym3<T>) -> Sym3<T> {
    // t = R s, then (t Rᵀ)_ij = row_i(t) · row_j(R) for the upper triangle.
    let mut t = [[T::default(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] =
                r[i][0] * sym_at(s, 0, j) + r[i][1] * sym_at(s, 1, j) + r[i][2] * sym_at(s, 2, j);
        }
    }
    [
        dot(&t[0], &r[0]),
        dot(&t[1], &r[1]),
        dot(&t[2], &r[2]),
        dot(&t[0], &r[1]),
        dot(&t[0], &r[2]),
        dot(&t[1], &r[2]),
    ]
}

/// s − xk xᵀ, symmetric (xk a multiple of x).
#[inline(always)]
fn sym_less_outer<T: Real>(s: &Sym3<T>, x: &V3<T>, xk: &V3<T>) -> Sym3<T> {
    [
        s[0] - xk[0] * x[0],
        s[1] - xk[1] * x[1],
        s[2] - xk[2] * x[2],
        s[3] - xk[0] * x[1],
        s[4] - xk[0] * x[2],
        s[5] - xk[1] * x[2],
    ]
}

/// A spatial inertia [A B; Bᵀ C] with A and C symmetric (angular; linear), acting on a motion
/// (ω, v) as (A ω + B v, Bᵀ ω + C v): a rigid body's or an articulated body's, in world
/// coordinates about the world's origin.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct SymInertia<T> {
    pub a: Sym3<T>,
    pub b: M3<T>,
    pub c: Sym3<T>,
}

impl<T: Real> SymInertia<T> {
    /// The rigid body of mass m whose centre of mass is at `com` and whose inertia about it is
    /// `ic`: A = I_c + m(|c|²1 − c cᵀ), B = m [c]×, C = m 1.
    #[inline(always)]
    pub fn rigid(m: T, com: &V3<T>, ic: &Sym3<T>) -> SymInertia<T> {
        let mc = scale(com, m);
        let d = dot(&mc, com);
        let z = T::splat(0.0);
        SymInertia {
            a: [
                ic[0] + d - mc[0] * com[0],
                ic[1] + d - mc[1] * com[1],
                ic[2] + d - mc[2] * com[2],
                ic[3] - mc[0] * com[1],
                ic[4] - mc[0] * com[2],
                ic[5] - mc[1] * com[2],
            ],
            b: [[z, -mc[2], mc[1]], [mc[2], z, -mc[0]], [-mc[1], mc[0], z]],
            c: [m, m, m, z, z, z],
        }
    }

    #[inline(always)]
    pub fn times(&self, w: &V3<T>, v: &V3<T>) -> (V3<T>, V3<T>) {
        (
            add(&sym_mv(&self.a, w), &mv(&self.b, v)),
            add(&mtv(&self.b, w), &sym_mv(&self.c, v)),
        )
    }

    /// Takes (ut; ub)(ut; ub)ᵀ · k from the inertia, in place.
    #[inline(always)]
    pub fn less_outer(&mut self, ut: &V3<T>, ub: &V3<T>, k: T) {
        let (tk, bk) = (scale(ut, k), scale(ub, k));
        self.a = sym_less_outer(&self.a, ut, &tk);
        for (r, row) in self.b.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                *x = *x - tk[r] * ub[c];
            }
        }
        self.c = sym_less_outer(&self.c, ub, &bk);
    }

    /// Makes the inertia `o` + itself (of bodies about the same point, in the same axes),
    /// in place.
    #[inline(always)]
    pub fn add_to(&mut self, o: &SymInertia<T>) {
        for k in 0..6 {
            self.a[k] = o.a[k] + self.a[k];
            self.c[k] = o.c[k] + self.c[k];
        }
        for i in 0..3 {
            for j in 0..3 {
                self.b[i][j] = o.b[i][j] + self.b[i][j];
            }
        }
    }
}
