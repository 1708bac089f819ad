//! What a rigid body's mass and inertia must be, checked as MuJoCo's compiler checks its
//! bodies (`src/user/user_objects.cc`): a moving body needs a mass and three principal moments
//! above [`MIN_VALUE`], no body has a negative one, and a real body's principal moments satisfy
//! the triangle inequality A + B ≥ C. MuJoCo refuses the last unless told to balance the
//! inertia; a reader here accepts it with a warning ([`breaks_triangle`]), since vendors'
//! URDFs have such links (rounded CAD values) and the dynamics stay well defined.
//!
//! Principal moments are computed, so an inertia on the edge (a point mass: 0; a thin disc:
//! A + B = C) comes out a few ulps either side of it: each test allows [`RELATIVE`] of the
//! inertia's size.

use nalgebra::{Matrix3, Vector3};

/// The smallest mass \[kg\] or principal moment [kg m²] of a moving body: MuJoCo's mjMINVAL.
pub const MIN_VALUE: f64 = 1e-15;

/// The rounding allowed in the tests, relative to the inertia's size.
pub const RELATIVE: f64 = 1e-12;

/// The principal moments of the symmetric inertia `i`, ascending.
pub fn principal_moments(i: &Matrix3<f64>) -> [f64; 3] {
    let e = i.symmetric_eigenvalues();
    let mut m = [e[0], e[1], e[2]];
    m.sort_by(f64::total_cmp);
    m
}

/// Why `i` (a link's inertia about its centre of mass) is no body's: a principal moment below
/// zero by more than rounding. None if it is one.
pub fn negative(i: &Matrix3<f64>) -> Option<String> {
    let m = principal_moments(i);
    let size = m[0].abs().max(m[2].abs());
    (m[0] < -RELATIVE * size).then(|| {
        format!(
            "its inertia has a negative principal moment ({}): no body has one",
            moments(m)
        )
    })
}

/// Why a body of `mass`, centre of mass `com` (in a frame whose origin is its joint's) and
/// inertia `i` about it cannot move: a mass or a principal moment of at most [`MIN_VALUE`],
/// or a smallest principal moment that is rounding (a point mass, or point masses on one
/// line). The reason reads after "the body": "has mass 0 kg (...)". None if it can move.
pub fn immovable(mass: f64, com: &Vector3<f64>, i: &Matrix3<f64>) -> Option<String> {
    if mass.is_nan() || mass <= MIN_VALUE {
        return Some(format!(
            "has mass {mass} kg (a moving body needs more than {MIN_VALUE:e} kg)"
        ));
    }
    let m = principal_moments(i);
    // The lumped inertia is a difference of terms of the size m |c|² (the parallel-axis
    // shift): its rounding is relative to that, not to the moments alone.
    let size = m[2].abs() + mass * com.norm_squared();
    (m[0].is_nan() || m[0] <= MIN_VALUE || m[0] <= RELATIVE * size).then(|| {
        format!(
            "has an inertia about its centre of mass that is not positive definite (principal \
             moments {} kg m²; a moving body needs all three above {MIN_VALUE:e} kg m²)",
            moments(m)
        )
    })
}

/// Why the principal moments of `i` are no rigid body's: A + B < C by more than rounding
/// (the second moments of its mass would be negative). None if they are one's.
pub fn breaks_triangle(i: &Matrix3<f64>) -> Option<String> {
    let m = principal_moments(i);
    let size = m[0].abs() + m[1].abs() + m[2].abs();
    let gap = m[2] - m[0] - m[1];
    (gap > RELATIVE * size).then(|| {
        format!(
            "its principal moments ({} kg m²) break the triangle inequality A + B >= C by {gap:.3e} \
             kg m²: no rigid body has them (MuJoCo refuses them unless balanceinertia is set); \
             used as written",
            moments(m)
        )
    })
}

fn moments(m: [f64; 3]) -> String {
    format!("{:.6e}, {:.6e}, {:.6e}", m[0], m[1], m[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn diag(a: f64, b: f64, c: f64) -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::new(a, b, c))
    }

    /// `i` turned by a rotation that mixes every axis: the tests must not depend on the
    /// inertia being diagonal.
    fn turned(i: Matrix3<f64>) -> Matrix3<f64> {
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -1.1, 2.2).into_inner();
        r * i * r.transpose()
    }

    #[test]
    fn principal_moments_are_the_eigenvalues_ascending() {
        let m = principal_moments(&turned(diag(3.0, 1.0, 2.0)));
        for (got, want) in m.iter().zip([1.0, 2.0, 3.0]) {
            assert!((got - want).abs() < 1e-14, "{m:?}");
        }
    }

    #[test]
    fn a_negative_moment_is_named_and_rounding_is_not() {
        assert!(negative(&turned(diag(-1e-3, 1.0, 1.0))).is_some());
        assert!(negative(&diag(0.0, 0.0, 0.0)).is_none());
        assert!(negative(&turned(diag(0.0, 0.5, 0.5))).is_none());
        assert!(negative(&diag(1.0, 2.0, 2.5)).is_none());
    }

    #[test]
    fn a_moving_body_needs_mass_and_three_moments() {
        let c = Vector3::new(0.1, 0.0, 0.3);
        assert!(immovable(1.0, &c, &turned(diag(0.1, 0.2, 0.25))).is_none());
        for (mass, i) in [
            (0.0, diag(0.1, 0.1, 0.1)),
            (-1.0, diag(0.1, 0.1, 0.1)),
            (f64::NAN, diag(0.1, 0.1, 0.1)),
            (1.0, diag(0.0, 0.0, 0.0)),
            (1.0, turned(diag(0.0, 0.1, 0.1))),
            (1.0, diag(-0.1, 0.1, 0.1)),
        ] {
            assert!(immovable(mass, &c, &i).is_some(), "{mass} {i}");
        }
        // A point mass of 100 kg at 1 m lumped into a body: the parallel-axis terms cancel to
        // rounding, here above MIN_VALUE; it is a point mass all the same.
        let at = Vector3::new(0.6, -0.7, 0.4);
        let noise = turned(diag(2e-14, 3e-14, 5e-14));
        assert!(immovable(100.0, &at, &noise).is_some());
        assert!(immovable(100.0, &at, &turned(diag(2e-6, 3e-6, 5e-6))).is_none());
    }

    #[test]
    fn the_triangle_inequality_allows_rounding_only() {
        assert!(breaks_triangle(&turned(diag(0.01, 0.02, 0.04))).is_some());
        // A thin disc: A + B = C, turned.
        assert!(breaks_triangle(&turned(diag(0.25, 0.25, 0.5))).is_none());
        assert!(breaks_triangle(&diag(0.0, 0.0, 0.0)).is_none());
        // 1e-6 relative below: a warning (the RML63 camera link's size of miss).
        assert!(breaks_triangle(&diag(0.25, 0.25, 0.5 * (1.0 + 1e-6))).is_some());
    }
}
