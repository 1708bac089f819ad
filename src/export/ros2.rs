//! The `ros2-control` export: a parameter file for ros2_controllers'
//! `joint_trajectory_controller` on an effort command interface, whose per-joint PID computes
//! τ = ff_velocity_scale·q̇_d + p·e + i·∫e + d·ė (e = q_d − q, ė = q̇_d − q̇), clamped to
//! [u_clamp_min, u_clamp_max], once per controller-manager update. It expresses PD exactly
//! (p = kp, d = kd, i = 0) and the position servo too (p = kp, d = kv, ff_velocity_scale = −kv:
//! kv ė − kv q̇_d = −kv q̇); RISE and the sliding modes it cannot, and they are refused.
//!
//! The keys are those of the release named in [`RELEASE`]; tests/python check the file
//! against a copy of its parameter definition.

use super::TunedLaw;
use crate::model::controller::{Hold, Kind};

/// The ros2_controllers release whose parameter definition the file follows.
pub const RELEASE: &str = "ros2_controllers 6.9.0 (rolling, commit 94e74de, 2026-08-18): joint_trajectory_controller/src/joint_trajectory_controller_parameters.yaml";

/// Why `law` cannot be written as this file, or None.
pub fn refusal(law: &TunedLaw) -> Option<String> {
    if !matches!(law.kind, Kind::Pd | Kind::Position) {
        return Some(format!(
            "ros2_control's joint_trajectory_controller runs a PID, which cannot express controller.kind = \"{}\": export it as c (a header for a ros2_control plugin or firmware)",
            law.kind
        ));
    }
    let Some(ts) = law.settings.sample_period else {
        return Some("ros2_control runs the law once per update, and this tune ran it continuously: tune with controller.sample_period set (1/update_rate)".into());
    };
    if law.settings.hold == Hold::Setpoint {
        return Some("ros2_control holds its effort command between updates, and this tune held the setpoint: tune with controller.hold = \"torque\"".into());
    }
    let rate = 1.0 / ts;
    if (rate - rate.round()).abs() > 1e-9 * rate {
        return Some(format!(
            "the controller manager's update_rate is a whole number of Hz, and 1/sample_period = {rate} Hz: tune with a sample period of 1/k s"
        ));
    }
    None
}

/// `x` as a YAML float every YAML reader takes for one (a point, a signed exponent).
pub fn yaml_number(x: f64) -> String {
    if x == f64::INFINITY {
        return ".inf".into();
    }
    if x == f64::NEG_INFINITY {
        return "-.inf".into();
    }
    let s = super::literal(x);
    match s.split_once('e') {
        None => s,
        Some((m, e)) => {
            let m = if m.contains('.') {
                m.to_string()
            } else {
                format!("{m}.0")
            };
            let e = if e.starts_with('-') {
                e.to_string()
            } else {
                format!("+{e}")
            };
            format!("{m}e{e}")
        }
    }
}

/// The parameter file of `law`; call [`refusal`] first.
pub fn parameters(law: &TunedLaw) -> String {
    let ts = law.settings.sample_period.unwrap_or(f64::NAN);
    let rate = (1.0 / ts).round() as u64;
    let position = law.kind == Kind::Position;
    let mut s = format!(
        "# rise-pso export (ros2-control): the {kind} gains of {prov}.\n\
         # For {RELEASE}.\n\
         # Effort command interface: tau = p (q_d - q) + d (qdot_d - qdot){ff}, clamped to\n\
         # [u_clamp_min, u_clamp_max], once per update at update_rate = 1/{ts} s.\n\
         controller_manager:\n  ros__parameters:\n    update_rate: {rate}\n\
         \x20   joint_trajectory_controller:\n      type: joint_trajectory_controller/JointTrajectoryController\n\n\
         joint_trajectory_controller:\n  ros__parameters:\n    joints:\n",
        kind = law.kind,
        prov = law.provenance,
        ff = if position {
            " + ff_velocity_scale qdot_d\n# (ff_velocity_scale = -kv: MuJoCo's position servo, kp (q_d - q) - kv qdot)"
        } else {
            ""
        },
        ts = super::literal(ts),
    );
    for j in &law.joints {
        s += &format!("      - {}\n", quoted(j));
    }
    s += "    command_interfaces:\n      - effort\n    state_interfaces:\n      - position\n      - velocity\n    gains:\n";
    for (j, name) in law.joints.iter().enumerate() {
        let (p, d) = (law.gains[j][0], law.gains[j][1]);
        s += &format!(
            "      {}:\n        p: {}\n        i: 0.0\n        d: {}\n        ff_velocity_scale: {}\n",
            quoted(name),
            yaml_number(p),
            yaml_number(d),
            yaml_number(if position { 0.0 - d } else { 0.0 })
        );
        let l = law.limit_of(j);
        if l.is_finite() {
            s += &format!(
                "        u_clamp_max: {}\n        u_clamp_min: {}\n",
                yaml_number(l),
                yaml_number(-l)
            );
        }
    }
    s
}

/// A YAML double-quoted string: a joint's name read as a string whatever it looks like.
fn quoted(name: &str) -> String {
    format!("\"{}\"", name.replace('\\', "\\\\").replace('"', "\\\""))
}
