//! The `c` export: one self-contained C99 header (`<math.h>` only, no allocation) that runs
//! the tuned law exactly as the simulation samples it (`sim::step::sample`): at each sample
//! the measured q, q̇ and the reference q_d, q̇_d give the torque held until the next one,
//! limited as the arm receives it; RISE's ν advances by Ts·ν̇ after the anti-windup. The
//! arithmetic is the simulation's, operation for operation, so a replay of `simulate`'s
//! samples gives its torque column (tests/export_c.rs).
//!
//! The interface is fixed, so that code written against one export compiles against the
//! next: `RISE_PSO_N`, `rise_pso_state`, `rise_pso_init(s)` and `rise_pso_step(s, q, qdot,
//! q_d, qdot_d, tau)`, called once per sample period from t = 0.

use super::{literal, TunedLaw};
use crate::model::controller::{Hold, Kind};

/// Why `law` cannot be written as a sampled C law, or None.
pub fn refusal(law: &TunedLaw) -> Option<String> {
    if law.settings.sample_period.is_none() {
        return Some(
            "the c export runs a sampled law, and this tune ran the law continuously (at every RK4 stage): tune with controller.sample_period set".into(),
        );
    }
    if law.settings.hold == Hold::Setpoint {
        return Some(
            "the c export holds the torque between samples, and this tune held the setpoint (a drive's inner loop, evaluated at every stage): tune with controller.hold = \"torque\", or export it as mjcf".into(),
        );
    }
    None
}

/// A per-joint constant array.
fn array(name: &str, v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| c_number(*x)).collect();
    format!(
        "static const double {name}[RISE_PSO_N] = {{{}}};\n",
        items.join(", ")
    )
}

/// `x` as a C double: its round-trip literal, or INFINITY.
fn c_number(x: f64) -> String {
    if x == f64::INFINITY {
        "INFINITY".into()
    } else {
        literal(x)
    }
}

/// What the law computes from e1, ė1 (and q̇, e2) into `t`, and RISE's rate into `rate`:
/// the body of the joint loop before the limit.
fn law_body(law: &TunedLaw) -> (String, String) {
    let n = law.n();
    let mut consts = String::new();
    let body = match law.kind {
        Kind::Rise => {
            let ks1: Vec<f64> = law.gain(0).iter().map(|ks| ks + 1.0).collect();
            consts += &array("rise_pso_ks1_", &ks1);
            consts += &array("rise_pso_beta1_", &law.gain(1));
            consts += &array("rise_pso_alpha2_", &law.gain(2));
            consts += &array("rise_pso_alpha1_", &law.alpha1[..n]);
            "        double e2 = e1_dot + rise_pso_alpha1_[j] * e1;\n\
             \x20       if (!s->started) {\n\
             \x20           s->e2_0[j] = e2;\n\
             \x20       }\n\
             \x20       t = rise_pso_ks1_[j] * (e2 - s->e2_0[j]) + s->nu[j];\n\
             \x20       rate = rise_pso_ks1_[j] * rise_pso_alpha2_[j] * e2 + rise_pso_beta1_[j] * rise_pso_sgn_(e2);\n"
                .to_string()
        }
        Kind::Pd => {
            consts += &array("rise_pso_kp_", &law.gain(0));
            consts += &array("rise_pso_kd_", &law.gain(1));
            "        t = rise_pso_kp_[j] * e1 + rise_pso_kd_[j] * e1_dot;\n".to_string()
        }
        Kind::Position => {
            consts += &array("rise_pso_kp_", &law.gain(0));
            consts += &array("rise_pso_kv_", &law.gain(1));
            "        t = rise_pso_kp_[j] * e1 - rise_pso_kv_[j] * qdot[j];\n".to_string()
        }
        Kind::Smc | Kind::SmcSat => {
            consts += &array("rise_pso_lambda_", &law.gain(0));
            consts += &array("rise_pso_k_", &law.gain(1));
            consts += &array("rise_pso_eta_", &law.gain(2));
            let switch = if law.kind == Kind::Smc {
                "rise_pso_sgn_(sv)".to_string()
            } else {
                let inv: Vec<f64> = law.gain(3).iter().map(|phi| 1.0 / phi).collect();
                consts += &array("rise_pso_inv_phi_", &inv);
                "rise_pso_clamp_(sv * rise_pso_inv_phi_[j], 1.0)".to_string()
            };
            format!(
                "        double sv = e1_dot + rise_pso_lambda_[j] * e1;\n\
                 \x20       t = rise_pso_k_[j] * sv + rise_pso_eta_[j] * {switch};\n"
            )
        }
    };
    (consts, body)
}

/// The law's name and formula for the header's comment.
fn describe(kind: Kind) -> &'static str {
    match kind {
        Kind::Rise => {
            "RISE (the paper's eqs. 5-8): e1 = q_d - q, e2 = (qdot_d - qdot) + alpha1 e1,\n * tau = (ks+1)(e2 - e2(0)) + nu, nu advances by Ts [(ks+1) alpha2 e2 + beta1 sgn(e2)]"
        }
        Kind::Pd => "PD: tau = kp (q_d - q) + kd (qdot_d - qdot)",
        Kind::Position => {
            "MuJoCo's position servo: tau = kp (q_d - q) - kv qdot"
        }
        Kind::Smc => {
            "sliding mode: s = (qdot_d - qdot) + lambda (q_d - q), tau = k s + eta sgn(s)"
        }
        Kind::SmcSat => {
            "sliding mode with a boundary layer: s as in smc, tau = k s + eta clamp(s/phi, -1, 1)"
        }
    }
}

/// The header of `law` (see the module's documentation); call [`refusal`] first.
pub fn header(law: &TunedLaw) -> String {
    let n = law.n();
    let ts = law.settings.sample_period.unwrap_or(f64::NAN);
    let (consts, body) = law_body(law);
    let limited = law.limited();
    let mut s = format!(
        "/* rise-pso export (c): the sampled controller of {provenance}.\n\
         \x20* Robot '{robot}', joints {joints}.\n\
         \x20* Law: {what}.\n\
         \x20* Sampled every Ts = {ts_lit} s, the torque held until the next sample{lim}.\n\
         \x20*\n\
         \x20* Use: rise_pso_init(&s) once, then rise_pso_step(&s, q, qdot, q_d, qdot_d, tau) once per\n\
         \x20* sample period from t = 0 (the first call sees the initial error) with the measured\n\
         \x20* q [rad], qdot [rad/s] and the reference; tau [N m] is what the joints receive.\n\
         \x20* C99, <math.h> only, no allocation. */\n\
         #ifndef RISE_PSO_EXPORT_H\n#define RISE_PSO_EXPORT_H\n\n#include <math.h>\n\n\
         #define RISE_PSO_N {n}\n#define RISE_PSO_SAMPLE_PERIOD {ts_lit}\n\n\
         typedef struct {{\n    int started; /* 0 until the first sample */\n",
        provenance = law.provenance.replace("*/", "* /"),
        robot = law.robot.replace("*/", "* /"),
        joints = law.joints.join(", ").replace("*/", "* /"),
        what = describe(law.kind),
        ts_lit = literal(ts),
        lim = if limited {
            if law.settings.anti_windup && law.kind.is_rise() {
                ", clamped to +-L per joint, nu's rate held at 0 on a clamped joint while it would push further (conditional anti-windup)"
            } else {
                ", clamped to +-L per joint"
            }
        } else {
            ""
        },
    );
    if law.kind.is_rise() {
        s += "    double e2_0[RISE_PSO_N]; /* e2 at the first sample */\n";
        s += "    double nu[RISE_PSO_N]; /* the integral of eq. 8 */\n";
    }
    s += "} rise_pso_state;\n\n";
    s += &consts;
    if limited {
        let l: Vec<f64> = (0..n).map(|j| law.limit_of(j)).collect();
        s += &array("rise_pso_limit_", &l);
    }
    s += "\nstatic inline double rise_pso_sgn_(double x) {\n    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);\n}\n\n";
    s += "/* x clamped to [-l, l] (NaN stays NaN). */\nstatic inline double rise_pso_clamp_(double x, double l) {\n    double y = x > l ? l : x;\n    return x < -l ? -l : y;\n}\n\n";
    s += "static inline void rise_pso_init(rise_pso_state *s) {\n";
    if law.kind.is_rise() {
        s += "    int j;\n    for (j = 0; j < RISE_PSO_N; ++j) {\n        s->e2_0[j] = 0.0;\n        s->nu[j] = 0.0;\n    }\n";
    }
    s += "    s->started = 0;\n}\n\n";
    s += "static inline void rise_pso_step(rise_pso_state *s, const double q[RISE_PSO_N],\n\
          \x20                                const double qdot[RISE_PSO_N], const double q_d[RISE_PSO_N],\n\
          \x20                                const double qdot_d[RISE_PSO_N], double tau[RISE_PSO_N]) {\n\
          \x20   int j;\n    for (j = 0; j < RISE_PSO_N; ++j) {\n\
          \x20       double e1 = q_d[j] - q[j];\n";
    if law.kind == Kind::Position {
        // The servo damps q̇ itself: the reference velocity is not used.
        s += "        (void)qdot_d;\n";
    } else {
        s += "        double e1_dot = qdot_d[j] - qdot[j];\n";
    }
    s += "        double t;\n";
    if law.kind.is_rise() {
        s += "        double rate;\n";
    }
    s += &body;
    if limited && law.kind.is_rise() && law.settings.anti_windup {
        s += "        if (fabs(t) > rise_pso_limit_[j] && t * rate > 0.0) {\n            rate = 0.0;\n        }\n";
    }
    if limited {
        s += "        tau[j] = rise_pso_clamp_(t, rise_pso_limit_[j]);\n";
    } else {
        s += "        tau[j] = t;\n";
    }
    if law.kind.is_rise() {
        s += "        s->nu[j] = s->nu[j] + RISE_PSO_SAMPLE_PERIOD * rate;\n";
    }
    s += "    }\n    s->started = 1;\n}\n\n#endif /* RISE_PSO_EXPORT_H */\n";
    s
}
