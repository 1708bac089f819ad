// Module `rise` (assembled by src/eval/gpu/shader.rs). The RISE law (eqs. 5-8, model/rise.rs) on
// J3 lanes.

// ---- model/rise.rs ----------------------------------------------------------------------

struct RiseLaw { ks1: lane, alpha1: lane, alpha2: lane, beta1: lane, e2_0: J3 }

// b·sgn(x) (sgn 0 = 0, NaN too), by selects.
fn times_sgn(b: lane, x: lane) -> lane {
    return select(select(lane(ZERO), b, x > lane(ZERO)), -b, x < lane(ZERO));
}

// τ − τ_nom = (ks+1) e2 + μ   (eq. 8 with ν = μ + (ks+1) e2(0) + τ_nom).
fn torque(law: RiseLaw, e2: J3, mu: J3) -> J3 {
    return add(scale(law.ks1, e2), mu);
}

fn nu_dot(law: RiseLaw, e2: J3) -> J3 {
    let ka = law.ks1 * law.alpha2;
    return J3(ka * e2.x + times_sgn(law.beta1, e2.x), ka * e2.y + times_sgn(law.beta1, e2.y),
              ka * e2.z + times_sgn(law.beta1, e2.z));
}
