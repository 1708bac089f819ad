//! MJCF's orientations, as MuJoCo's documentation defines them (`quat` w x y z, `axisangle`,
//! `euler` with the compiler's `eulerseq`, `xyaxes`, `zaxis`), each to a rotation matrix R whose
//! columns are the frame's axes in its parent's.

use nalgebra::{Matrix3, Unit, UnitQuaternion, Vector3};

use super::xml::{exactly, El};

/// The compiler's angle unit and Euler sequence.
#[derive(Clone, Debug)]
pub(super) struct Angles {
    /// Radians per unit of an angle in the file (π/180 for `angle="degree"`, MuJoCo's default).
    pub(super) scale: f64,
    /// `eulerseq`: three of x, y, z (rotating axes) or X, Y, Z (fixed axes).
    pub(super) eulerseq: [char; 3],
}

impl Default for Angles {
    fn default() -> Self {
        Angles {
            scale: std::f64::consts::PI / 180.0,
            eulerseq: ['x', 'y', 'z'],
        }
    }
}

/// The attributes that give an orientation.
const SPECIFIERS: [&str; 5] = ["quat", "axisangle", "euler", "xyaxes", "zaxis"];

/// The orientation `el` gives (identity without one); more than one is refused, as MuJoCo
/// refuses it. `extra` is another attribute that excludes them (an inertial's fullinertia).
pub(super) fn orientation(
    el: &El,
    angles: &Angles,
    extra: Option<&str>,
) -> Result<Matrix3<f64>, String> {
    let what = el.what();
    let given: Vec<&str> = SPECIFIERS
        .iter()
        .copied()
        .chain(extra)
        .filter(|k| el.attr(k).is_some())
        .collect();
    if given.len() > 1 {
        return Err(format!(
            "{what}: at most one of {} may be given, not {}",
            SPECIFIERS.join(", ") + extra.map_or("", |_| ", fullinertia"),
            given.join(" and ")
        ));
    }
    let Some(&key) = given.first().filter(|k| Some(**k) != extra) else {
        return Ok(Matrix3::identity());
    };
    let text = el.attr(key).unwrap_or_default();
    let at = format!("{what} {key}");
    match key {
        "quat" => quat(exactly::<4>(text, &at)?, &at),
        "axisangle" => {
            let [x, y, z, a] = exactly::<4>(text, &at)?;
            axis_angle(Vector3::new(x, y, z), a * angles.scale, &at)
        }
        "euler" => Ok(euler(
            exactly::<3>(text, &at)?.map(|a| a * angles.scale),
            angles.eulerseq,
        )),
        "xyaxes" => xyaxes(exactly::<6>(text, &at)?, &at),
        _ => zaxis(exactly::<3>(text, &at)?, &at),
    }
}

/// `quat="w x y z"`, normalized.
pub(super) fn quat(q: [f64; 4], what: &str) -> Result<Matrix3<f64>, String> {
    let [w, x, y, z] = q;
    let n = (w * w + x * x + y * y + z * z).sqrt();
    if n.is_nan() || n < 1e-12 {
        return Err(format!("{what}: a zero quaternion"));
    }
    let (w, x, y, z) = (w / n, x / n, y / n, z / n);
    Ok(Matrix3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ))
}

/// The rotation by `angle` \[rad\] about `axis` (normalized).
pub(super) fn axis_angle(
    axis: Vector3<f64>,
    angle: f64,
    what: &str,
) -> Result<Matrix3<f64>, String> {
    let n = axis.norm();
    if n.is_nan() || n < 1e-12 {
        return Err(format!("{what}: the axis is zero"));
    }
    let half = 0.5 * angle;
    let (s, c) = half.sin_cos();
    let a = axis / n;
    quat([c, s * a.x, s * a.y, s * a.z], what)
}

/// `euler` angles \[rad\] in the sequence `seq`: each rotation about a rotating axis
/// (lowercase) multiplies from the right, about a fixed axis (uppercase) from the left.
pub(super) fn euler(angles: [f64; 3], seq: [char; 3]) -> Matrix3<f64> {
    let mut r = Matrix3::identity();
    for (a, c) in angles.into_iter().zip(seq) {
        let axis = match c.to_ascii_lowercase() {
            'x' => Vector3::x_axis(),
            'y' => Vector3::y_axis(),
            _ => Vector3::z_axis(),
        };
        let ri = *UnitQuaternion::from_axis_angle(&axis, a)
            .to_rotation_matrix()
            .matrix();
        r = if c.is_ascii_lowercase() {
            r * ri
        } else {
            ri * r
        };
    }
    r
}

/// `xyaxes="x1 x2 x3 y1 y2 y3"`: x normalized, y made orthogonal to it and normalized, z = x × y.
pub(super) fn xyaxes(v: [f64; 6], what: &str) -> Result<Matrix3<f64>, String> {
    let x = Vector3::new(v[0], v[1], v[2]);
    let y = Vector3::new(v[3], v[4], v[5]);
    let xn = x.norm();
    if xn.is_nan() || xn < 1e-12 {
        return Err(format!("{what}: the x axis is zero"));
    }
    let x = x / xn;
    let y = y - x * x.dot(&y);
    let yn = y.norm();
    if yn.is_nan() || yn < 1e-12 {
        return Err(format!("{what}: the y axis is parallel to the x axis"));
    }
    let y = y / yn;
    Ok(Matrix3::from_columns(&[x, y, x.cross(&y)]))
}

/// `zaxis="x y z"`: the smallest rotation that takes the z axis to the vector.
pub(super) fn zaxis(v: [f64; 3], what: &str) -> Result<Matrix3<f64>, String> {
    let to = Vector3::from(v);
    let n = to.norm();
    if n.is_nan() || n < 1e-12 {
        return Err(format!("{what}: the z axis is zero"));
    }
    let to = to / n;
    let z = Vector3::z();
    let cross = z.cross(&to);
    let s = cross.norm();
    if s < 1e-14 {
        return Ok(if to.z > 0.0 {
            Matrix3::identity()
        } else {
            // Anti-parallel: half a turn about x, as MuJoCo's mju_quatZ2Vec.
            Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)
        });
    }
    let angle = s.atan2(z.dot(&to));
    axis_angle(Unit::new_normalize(cross).into_inner(), angle, what)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn el(attrs: &[(&str, &str)]) -> El {
        El {
            tag: "body".into(),
            attrs: attrs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
            children: Vec::new(),
        }
    }

    fn close(a: &Matrix3<f64>, b: &Matrix3<f64>) {
        assert!((a - b).abs().max() < 1e-12, "{a} != {b}");
    }

    /// Rotations written out by hand: Rx, Ry, Rz by angle t.
    fn rx(t: f64) -> Matrix3<f64> {
        let (s, c) = t.sin_cos();
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
    }
    fn ry(t: f64) -> Matrix3<f64> {
        let (s, c) = t.sin_cos();
        Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
    }
    fn rz(t: f64) -> Matrix3<f64> {
        let (s, c) = t.sin_cos();
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    }

    #[test]
    fn a_quaternion_is_w_x_y_z_and_normalized() {
        // (1, 1, 0, 0)/√2: a quarter turn about x (Menagerie's Panda writes it unnormalized).
        let r = orientation(&el(&[("quat", "1 1 0 0")]), &Angles::default(), None).unwrap();
        close(&r, &rx(FRAC_PI_2));
        let r = orientation(&el(&[("quat", "0 0 0 2")]), &Angles::default(), None).unwrap();
        close(&r, &rz(std::f64::consts::PI));
    }

    #[test]
    fn axisangle_follows_the_compiler_angle() {
        let deg = Angles::default();
        let r = orientation(&el(&[("axisangle", "0 2 0 30")]), &deg, None).unwrap();
        close(&r, &ry(30f64.to_radians()));
        let rad = Angles {
            scale: 1.0,
            ..Angles::default()
        };
        let r = orientation(&el(&[("axisangle", "0 0 1 0.4")]), &rad, None).unwrap();
        close(&r, &rz(0.4));
    }

    #[test]
    fn euler_lowercase_is_intrinsic_and_uppercase_extrinsic() {
        let (a, b, c) = (0.3, -0.7, 1.1);
        let text = format!("{a} {b} {c}");
        let with = |seq: [char; 3]| {
            let angles = Angles {
                scale: 1.0,
                eulerseq: seq,
            };
            orientation(&el(&[("euler", &text)]), &angles, None).unwrap()
        };
        // Rotating axes: R = R1 R2 R3; fixed axes: R = R3 R2 R1.
        close(&with(['x', 'y', 'z']), &(rx(a) * ry(b) * rz(c)));
        close(&with(['z', 'y', 'x']), &(rz(a) * ry(b) * rx(c)));
        close(&with(['X', 'Y', 'Z']), &(rz(c) * ry(b) * rx(a)));
        close(&with(['z', 'X', 'z']), &(rx(b) * rz(a) * rz(c)));
        // Degrees by default: 90° about x takes y to z.
        let r = orientation(&el(&[("euler", "90 0 0")]), &Angles::default(), None).unwrap();
        assert!((r * Vector3::y() - Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn xyaxes_orthogonalizes_y() {
        let r = orientation(&el(&[("xyaxes", "0 2 0 -1 1 0")]), &Angles::default(), None).unwrap();
        // x along y, y along −x: a quarter turn about z.
        close(&r, &rz(FRAC_PI_2));
    }

    #[test]
    fn zaxis_is_the_smallest_rotation() {
        let r = orientation(&el(&[("zaxis", "1 0 0")]), &Angles::default(), None).unwrap();
        close(&r, &ry(FRAC_PI_2));
        let r = orientation(&el(&[("zaxis", "0 0 -3")]), &Angles::default(), None).unwrap();
        close(&r, &rx(std::f64::consts::PI));
        let r = orientation(&el(&[("zaxis", "0 0 5")]), &Angles::default(), None).unwrap();
        close(&r, &Matrix3::identity());
        // Any direction: z goes to it, and a vector along z × v stays put.
        let v = Vector3::new(0.2, -0.5, 0.4).normalize();
        let r = orientation(&el(&[("zaxis", "0.2 -0.5 0.4")]), &Angles::default(), None).unwrap();
        assert!((r * Vector3::z() - v).norm() < 1e-12);
        let k = Vector3::z().cross(&v);
        assert!((r * k - k).norm() < 1e-12);
    }

    #[test]
    fn two_orientations_are_refused() {
        let e = orientation(
            &el(&[("quat", "1 0 0 0"), ("euler", "0 0 0")]),
            &Angles::default(),
            None,
        )
        .unwrap_err();
        assert!(e.contains("quat and euler"), "{e}");
        let e = orientation(
            &el(&[("quat", "1 0 0 0"), ("fullinertia", "1 1 1 0 0 0")]),
            &Angles::default(),
            Some("fullinertia"),
        )
        .unwrap_err();
        assert!(e.contains("quat and fullinertia"), "{e}");
        assert!(orientation(&el(&[("quat", "0 0 0 0")]), &Angles::default(), None).is_err());
    }
}
