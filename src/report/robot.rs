//! `robot`: what was read from a URDF or MJCF file, and its dynamics at given states.

use serde::Serialize;

use super::num;
use crate::config::chain::{ChainConfig, RobotFile};
use crate::config::Config;
use crate::model::chain::JointKind;
use crate::sim::chain::DynamicsAt;

/// One joint as read.
#[derive(Serialize)]
pub struct JointSummary {
    /// Its name in the URDF.
    pub name: String,
    /// `revolute` or `prismatic`.
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// The mass it moves (its body, with everything lumped into it) \[kg\].
    pub mass: f64,
    /// Its position limits, if any.
    pub limits: Option<(f64, f64)>,
    /// Its effort limit, if any.
    pub effort: Option<f64>,
    /// The torque limit the controller runs with (None: unlimited).
    pub torque_limit: Option<f64>,
    /// Armature, damping and friction.
    pub armature: f64,
    /// See `armature`.
    pub damping: f64,
    /// See `armature`.
    pub friction: f64,
}

/// One MJCF actuator as read.
#[derive(Serialize)]
pub struct ActuatorSummary {
    /// Its name.
    pub name: String,
    /// The joint it drives.
    pub joint: String,
    /// `motor`, `position`, `velocity` or `general`.
    pub kind: String,
    /// Its gear.
    pub gear: f64,
    /// A position servo's joint-space kp and kv (None: not a servo; `servo` says why).
    pub kp: Option<f64>,
    /// See `kp`.
    pub kv: Option<f64>,
    /// Why it is not a position servo, if it is not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub servo: Option<String>,
    /// Its force range, if limited.
    pub forcerange: Option<(f64, f64)>,
    /// Its control range, if limited.
    pub ctrlrange: Option<(f64, f64)>,
}

/// The robot a command ran on: a URDF or MJCF robot as read (file, names, chain), or the paper's
/// closed-form arm in the same words.
#[derive(Serialize)]
pub struct RobotSummary {
    /// The robot's name in the URDF; `paper` for the paper's arm.
    pub name: String,
    /// Where its dynamics come from: `urdf` (the chain's articulated-body algorithm) or
    /// `closed-form` (the paper's arm, Section II).
    pub model: &'static str,
    /// The URDF file (null for the paper's arm and an MJCF robot).
    pub urdf: Option<String>,
    /// The MJCF file (absent for the others).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mjcf: Option<String>,
    /// An MJCF's timestep \[s\] and integrator, as written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timestep: Option<f64>,
    /// See `timestep`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub integrator: Option<String>,
    /// An MJCF's actuators on the chain's joints, base to tip.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actuators: Option<Vec<ActuatorSummary>>,
    /// The root link (fixed base) and the tip link.
    pub root: String,
    /// See `root`.
    pub tip: String,
    /// Gravity along −z of the root link [m/s²].
    pub gravity: f64,
    /// The moving joints, base to tip.
    pub joints: Vec<JointSummary>,
}

impl RobotSummary {
    /// One line: `robot 'NAME' (N joints, FILE, tip LINK)`.
    pub fn headline(&self) -> String {
        format!(
            "robot '{}' ({} joints, {}, tip {})\n",
            self.name,
            self.joints.len(),
            self.source(),
            self.tip
        )
    }

    /// The URDF or MJCF file, or `the paper's closed form`.
    pub fn source(&self) -> &str {
        self.urdf
            .as_deref()
            .or(self.mjcf.as_deref())
            .unwrap_or("the paper's closed form")
    }

    /// The paper's arm of `cfg` in a URDF robot's words: three revolute joints from `base` to
    /// `link3` (the names of its URDF twin, tests/data/urdf/paper_arm.urdf), each moving its
    /// link's mass (the third with the payload), no limits, armature, damping or friction.
    pub fn paper(cfg: &Config) -> RobotSummary {
        let r = &cfg.robot;
        RobotSummary {
            name: "paper".to_string(),
            model: "closed-form",
            urdf: None,
            mjcf: None,
            timestep: None,
            integrator: None,
            actuators: None,
            root: "base".to_string(),
            tip: "link3".to_string(),
            gravity: r.gravity,
            joints: (0..3)
                .map(|j| JointSummary {
                    name: format!("joint{}", j + 1),
                    kind: "revolute",
                    mass: r.masses[j] + if j == 2 { r.payload } else { 0.0 },
                    limits: None,
                    effort: None,
                    torque_limit: cfg.controller.torque_limit.map(|l| l[j]),
                    armature: 0.0,
                    damping: 0.0,
                    friction: 0.0,
                })
                .collect(),
        }
    }

    /// The summary of a chain robot's configuration: its closed loop's chain, read from its
    /// file.
    pub fn of(u: &ChainConfig) -> RobotSummary {
        let cl = &u.closed_loop;
        let m = &cl.model;
        let file = Some(u.robot.path().display().to_string());
        let is_mjcf = matches!(u.robot, RobotFile::Mjcf(_));
        RobotSummary {
            name: m.name.clone(),
            model: if is_mjcf { "mjcf" } else { "urdf" },
            urdf: file.clone().filter(|_| !is_mjcf),
            mjcf: file.filter(|_| is_mjcf),
            timestep: u.mjcf.as_ref().map(|x| x.timestep),
            integrator: u.mjcf.as_ref().map(|x| x.integrator.clone()),
            actuators: u.mjcf.as_ref().map(|x| {
                x.actuators
                    .iter()
                    .flatten()
                    .map(|a| {
                        let servo = a.shipped_position();
                        ActuatorSummary {
                            name: a.name.clone(),
                            joint: a.joint.clone(),
                            kind: a.kind.clone(),
                            gear: a.gear,
                            kp: servo.as_ref().ok().map(|s| s.0),
                            kv: servo.as_ref().ok().map(|s| s.1),
                            servo: servo.err(),
                            forcerange: a.forcerange,
                            ctrlrange: a.ctrlrange,
                        }
                    })
                    .collect()
            }),
            root: m.root.clone(),
            tip: m.tip.clone(),
            gravity: m.gravity,
            joints: m
                .bodies
                .iter()
                .enumerate()
                .map(|(j, b)| JointSummary {
                    name: b.joint.clone(),
                    kind: match b.kind {
                        JointKind::Revolute => "revolute",
                        JointKind::Prismatic => "prismatic",
                    },
                    mass: b.mass,
                    limits: b.limits,
                    effort: b.effort,
                    torque_limit: cl
                        .controller
                        .torque_limit
                        .as_ref()
                        .map(|l| l[j])
                        .filter(|l| l.is_finite()),
                    armature: b.armature,
                    damping: b.damping,
                    friction: b.friction,
                })
                .collect(),
        }
    }

    /// As text: one line for the robot, one per joint.
    pub fn text(&self) -> String {
        let mut s = format!(
            "robot '{}' ({}): {} joints from '{}' to '{}', gravity {}\n",
            self.name,
            self.source(),
            self.joints.len(),
            self.root,
            self.tip,
            num(self.gravity)
        );
        let opt = |x: Option<f64>| x.map_or("-".to_string(), num);
        for (j, b) in self.joints.iter().enumerate() {
            s.push_str(&format!(
                "{:>3} {} ({}): mass {} kg, limits {}, effort {}, torque limit {}, armature {}, damping {}, friction {}\n",
                j + 1,
                b.name,
                b.kind,
                num(b.mass),
                b.limits.map_or("-".to_string(), |(lo, hi)| format!("[{}, {}]", num(lo), num(hi))),
                opt(b.effort),
                opt(b.torque_limit),
                num(b.armature),
                num(b.damping),
                num(b.friction)
            ));
        }
        for a in self.actuators.iter().flatten() {
            let range = |r: Option<(f64, f64)>| {
                r.map_or("-".to_string(), |(lo, hi)| {
                    format!("[{}, {}]", num(lo), num(hi))
                })
            };
            let servo = match (a.kp, a.kv) {
                (Some(kp), Some(kv)) => format!(", position servo kp {} kv {}", num(kp), num(kv)),
                _ => String::new(),
            };
            s.push_str(&format!(
                "    actuator {} on {} (<{}>, gear {}){servo}, force range {}\n",
                a.name,
                a.joint,
                a.kind,
                num(a.gear),
                range(a.forcerange)
            ));
        }
        s
    }
}

/// One state of `robot --states` and the dynamics there.
#[derive(Serialize)]
pub struct StateDynamics {
    /// q.
    pub q: Vec<f64>,
    /// q̇.
    pub qdot: Vec<f64>,
    /// τ.
    pub tau: Vec<f64>,
    /// M(q) + diag(a), h(q, q̇), q̈.
    #[serde(flatten)]
    pub at: DynamicsAt,
}

/// `robot --format json`.
#[derive(Serialize)]
pub struct RobotReport {
    /// Joints N.
    pub n: usize,
    /// Their names.
    pub joints: Vec<String>,
    /// The robot as read.
    pub robot: RobotSummary,
    /// With `--states`: the dynamics at each.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub states: Vec<StateDynamics>,
    /// How stiff RISE's default box makes the loop at dt, if too stiff for RK4.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warning: Option<String>,
}
