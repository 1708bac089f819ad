//! The whole configuration: robot, scenario, controller and PSO settings, each with the
//! paper's defaults. Loaded from TOML; command-line flags override it.

pub mod chain;
mod robot_file;
pub mod sections;
pub mod template;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::eval::Ensemble;
use crate::model::controller::ControllerParams;
use crate::model::cost::Cost;
use crate::model::robot::RobotParams;
use crate::model::scenario::{Desired, Scenario};
use crate::model::trajectory::with_base_dir;
use crate::model::uncertainty::Uncertainty;
use crate::pso::PsoSettings;
use crate::sim::ClosedLoop;

/// Everything a run is set up from, as one TOML file holds it; [`Config::default`] is the
/// paper's setup (Tables 1 and 2, Section V).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// The arm: masses, lengths, inertias (Table 1), gravity and payload.
    pub robot: RobotParams,
    /// The task: q_d, τ_d, initial state, horizon T and step dt (Section V).
    pub scenario: Scenario,
    /// The controller's untuned setting α1 (eq. 6).
    pub controller: ControllerParams,
    /// The swarm: size, iterations, box, velocity bound and coefficients (Table 2, eqs. 9, 11–12).
    pub pso: PsoSettings,
    /// What a run is scored by: weights of the MRSE, the RMS torque and the torque's total
    /// variation (default: the paper's MRSE alone).
    #[serde(skip_serializing_if = "Cost::is_mrse")]
    pub cost: Cost,
    /// Tune and evaluate over perturbed plants (absent: the nominal arm alone).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<Uncertainty>,
}

/// The error of a setting that only means something with an uncertainty set.
pub fn needs_uncertainty(flag: &str) -> Error {
    Error::config(format!(
        "{flag} needs an uncertainty set (--uncertainty FILE or [uncertainty] in the config)"
    ))
}

/// `settings` in the reports: every setting after the flags, and a URDF robot's uncertainty
/// set (lists of one value per joint) where the paper's arm has its own, so that both robots'
/// `settings` have the same keys. A robot read from a file writes its own sections
/// (`chain`: [`sections::chain_settings`]), so that its `settings` reload as its configuration.
#[derive(Clone, Debug)]
pub struct Settings<C> {
    /// The configuration (a chain robot's: the sections read as for the paper's arm).
    pub config: C,
    /// A URDF robot's uncertainty set.
    pub uncertainty: Option<crate::model::uncertainty::ChainUncertainty>,
    /// A chain robot's settings as they reload, written in place of `config`.
    pub chain: Option<serde_json::Value>,
}

impl<C: Serialize> Serialize for Settings<C> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Written<'a, C> {
            #[serde(flatten)]
            config: &'a C,
            #[serde(skip_serializing_if = "Option::is_none")]
            uncertainty: &'a Option<crate::model::uncertainty::ChainUncertainty>,
        }
        match &self.chain {
            None => Written {
                config: &self.config,
                uncertainty: &self.uncertainty,
            }
            .serialize(s),
            Some(v) => Written {
                config: v,
                uncertainty: &self.uncertainty,
            }
            .serialize(s),
        }
    }
}

impl Config {
    /// Reads a TOML file; a missing field takes the paper's default, an unknown one is an error.
    /// A relative `[scenario.desired]` `file` is taken from the file's folder.
    pub fn load(path: &Path) -> Result<Config> {
        let text =
            std::fs::read_to_string(path).map_err(|e| Error::io("cannot read config", path, e))?;
        let dir = path.parent().unwrap_or(Path::new(""));
        with_base_dir(dir, || Config::parse(&text))
            .map_err(|msg| Error::config(format!("{}: {msg}", path.display())))
    }

    /// Parses TOML text; the error is one line, with its line number. A relative
    /// `[scenario.desired]` `file` is taken from the current directory.
    pub fn parse(text: &str) -> std::result::Result<Config, String> {
        toml::from_str::<Config>(text).map_err(|e| {
            let msg = e.message().trim().replace('\n', " ");
            match e.span() {
                Some(span) => {
                    let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                    format!("line {line}: {msg}")
                }
                None => msg,
            }
        })
    }

    /// Parses JSON text with the TOML file's sections and keys (a section is an object): the
    /// same configuration, defaults and refusals as [`Config::parse`] of the equivalent TOML
    /// (an unknown key is an error; JSON `null` is no TOML value and is refused too; a relative
    /// `[scenario.desired]` `file` is taken from the current directory).
    pub fn parse_json(text: &str) -> std::result::Result<Config, String> {
        let value: toml::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
        value
            .try_into::<Config>()
            .map_err(|e| e.message().trim().replace('\n', " "))
    }

    /// The configuration as TOML with a comment on every section and key: what
    /// `rise-pso config --print-default` prints. It loads back to the same configuration.
    pub fn to_commented_toml(&self) -> std::result::Result<String, String> {
        let plain = toml::to_string(self).map_err(|e| e.to_string())?;
        let mut out = String::from(
            "# rise-pso configuration: the paper's settings. Every key is optional (a missing key\n\
             # takes the value shown); command-line flags override this file.\n",
        );
        let mut section = String::new();
        for line in plain.lines() {
            let t = line.trim();
            if t.starts_with('[') {
                section = t.trim_matches(|c| c == '[' || c == ']').to_string();
                if !out.ends_with("\n\n") {
                    out.push('\n');
                }
                let c = match (section.as_str(), &self.scenario.desired) {
                    ("scenario.desired", Desired::Sums { .. }) => Some(DESIRED_SUMS),
                    ("scenario.desired", Desired::Spline(_)) => Some(DESIRED_SPLINE),
                    (s, _) => comment(s),
                };
                if let Some(c) = c {
                    out.push_str(&format!("# {c}\n"));
                }
            } else if let Some((key, _)) = t.split_once(" = ") {
                if let Some(c) = comment(&format!("{section}.{key}")) {
                    out.push_str(&format!("# {c}\n"));
                }
            }
            out.push_str(line);
            out.push('\n');
        }
        if self.controller.torque_limit.is_none()
            && self.controller.sample_period.is_none()
            && self.cost.is_mrse()
        {
            out.push_str(REAL_ARM_EXAMPLE);
        }
        if self.uncertainty.is_none() {
            out.push_str(UNCERTAINTY_EXAMPLE);
        }
        Ok(out)
    }

    /// The search box of `controller.kind`: `[pso]` lower/upper are RISE's; for another kind
    /// they become its `[controller.<kind>]` box (or its default), and must then have been left
    /// at RISE's default. Every command that tunes calls this once on its configuration.
    pub fn resolve_controller_box(&mut self) -> Result<()> {
        let kind = self.controller.kind;
        if kind.is_rise() {
            return Ok(());
        }
        let rise = PsoSettings::default();
        if self.pso.lower != rise.lower || self.pso.upper != rise.upper {
            return Err(Error::config(format!(
                "with controller.kind = \"{kind}\" the search box is [controller.{kind}] lower and upper ({}), not [pso]'s",
                kind.gain_names().join(", ")
            )));
        }
        self.controller.validate()?;
        let (lower, upper) = self.controller.kind_box();
        self.pso.lower = lower;
        self.pso.upper = upper;
        Ok(())
    }

    /// The validated closed loop this configuration describes (the nominal plant).
    pub fn closed_loop(&self) -> Result<ClosedLoop> {
        ClosedLoop::new(&self.robot, &self.scenario, &self.controller)?.with_cost(self.cost)
    }

    /// The plants a gain set is evaluated on: the nominal one, or the uncertainty set's M.
    pub fn ensemble(&self) -> Result<Ensemble> {
        let nominal = self.closed_loop()?;
        let Some(u) = &self.uncertainty else {
            return Ok(Ensemble::nominal(nominal));
        };
        let loops = u
            .plants(&self.robot, &self.scenario)?
            .iter()
            .map(|(r, s)| ClosedLoop::new(r, s, &self.controller)?.with_cost(self.cost))
            .collect::<Result<Vec<_>>>()?;
        Ensemble::new(loops, u.aggregate)
    }
}

/// What `to_commented_toml` says about the optional `[uncertainty]` section.
const UNCERTAINTY_EXAMPLE: &str = "
# Optional: tune over perturbed plants (or give the same keys in a file: --uncertainty FILE).
# Without this section the nominal arm above is the only plant.
# [uncertainty]
# aggregate = \"mean\"          # fitness over the M plants: mean, worst or mean+Kstd (e.g. mean+2std)
# include_nominal = false     # the nominal plant first
# [[uncertainty.plant]]        # a listed plant; every key optional
# mass = [0.1, 0.0, -0.1]     # relative changes of m1..m3 (0.1 = +10 %); also length, inertia
# payload = 0.5               # point mass at the tip of link 3 [kg]
# disturbance_scale = 1.5     # factor on tau_d
# q0_offset = [0.05, 0.0, 0.0]  # added to q(0) [rad]; also qdot0_offset [rad/s]
# [uncertainty.sample]         # plants drawn uniformly, seeded
# count = 16
# seed = 1
# mass = 0.2                  # half-width: m_i (1 + U(-0.2, 0.2)); also length, inertia
# payload = [0.0, 0.5]        # [lo, hi] kg
# disturbance_scale = [0.5, 1.5]
# q0_offset = 0.05            # half-width [rad]; also qdot0_offset [rad/s]
";

/// What `to_commented_toml` says about the optional real-arm keys.
const REAL_ARM_EXAMPLE: &str = "
# Optional: a real arm (see \"Tuning for a real arm\" in the README). In [controller]:
# kind = \"rise\"                     # or \"pd\", \"smc\", \"smc-sat\", \"position\"; boxes in
#                                   # [controller.pd] etc. (lower, upper), not [pso]
# torque_limit = [50.0, 50.0, 50.0]  # |tau_j| <= L_j [N m] (absent: unlimited)
# anti_windup = \"conditional\"      # hold nu_j at 0 while tau_j is clamped and nu_j pushes further
# sample_period = 0.001             # zero-order-hold controller at Ts [s], a multiple of dt
# hold = \"torque\"                   # held over Ts: \"torque\", or \"setpoint\" (q_d, qdot_d; feedback live)
# [scenario.noise]                  # needs sample_period: noise on what the controller measures
# q = [1e-3, 1e-3, 1e-3]            # standard deviation per joint [rad]
# qdot = [1e-2, 1e-2, 1e-2]         # [rad/s]
# seed = 1
# [cost]                            # fitness = mrse MRSE + rms_tau rms_tau + tv_tau tv_tau
# mrse = 1.0
# rms_tau = 0.0                     # weight of the RMS torque [1/(N m)]
# tv_tau = 0.0                      # weight of the torque's total variation per second
";

/// The comment above `[scenario.desired]` when it holds a sum of sinusoids per joint.
const DESIRED_SUMS: &str =
    "Desired trajectory q_d,j = sum over k of amplitude_jk sin(frequency_jk t + phase_jk), plus offset_j.";

/// The comment above `[scenario.desired]` when it holds a spline (from a `file`).
const DESIRED_SPLINE: &str = "Desired trajectory: per joint a C2 cubic spline with not-a-knot ends (the first two and the\n\
     # last two intervals one cubic each) through the samples t, q1, q2, q3, as from file = \"x.csv\"\n\
     # (header t,q1,q2,q3; t [s] strictly increasing from <= 0 to >= T; q [rad]).";

/// The comment `to_commented_toml` puts above a section or key.
fn comment(key: &str) -> Option<&'static str> {
    Some(match key {
        "robot" => "The 3-DOF planar arm of Table 1 (index 0 is joint 1).",
        "robot.masses" => "Link masses m_i [kg].",
        "robot.lengths" => "Link lengths a_i [m].",
        "robot.inertias" => "Moments of inertia I_oi [kg m^2].",
        "robot.gravity" => "Gravitational acceleration g [m/s^2].",
        "robot.payload" => "A point mass at the tip of link 3 [kg].",
        "scenario" => "The simulated task (Section V).",
        "scenario.horizon" => "Horizon T [s].",
        "scenario.dt" => "RK4 step and MRSE sampling period [s]; T/dt must be a whole number.",
        "scenario.integrator" => "How each step is integrated: \"rk4\" (the law at every stage), or MuJoCo's \"euler\" (damping implicit) or \"implicitfast\" (damping and the position law's kv implicit), the law once per step.",
        "scenario.start" => "Initial state: \"zero\" (q = qdot = 0, the paper's) or \"trajectory\" (on q_d).",
        "scenario.initial_offset" => "Added to the initial state that start chooses.",
        "scenario.initial_offset.q" => "Offset of q(0) [rad].",
        "scenario.initial_offset.qdot" => "Offset of qdot(0) [rad/s].",
        "scenario.divergence_bound" => "A run diverges (fitness +inf) once |q|, |qdot| or |nu| exceeds this.",
        "scenario.desired" => "Desired trajectory q_d,j = amplitude_j sin(frequency_j t + phase_j).",
        "scenario.disturbance" => "Disturbance tau_d,j = amplitude_j sin(frequency_j t + phase_j), in M qdd + C qd + G + tau_d = tau.",
        "scenario.desired.amplitude" | "scenario.disturbance.amplitude" => "Amplitudes ([rad] for q_d, [N m] for tau_d).",
        // Keys the default does not print: an offset, and the points a file's spline is written
        // back as (a `file` key is never written; README, "The desired trajectory").
        "scenario.desired.offset" => "Added to q_d [rad] (with one sinusoid or a sum of sinusoids per joint).",
        "scenario.desired.t" => "Sample times [s] (what a file's samples are written back as).",
        "scenario.desired.q1" | "scenario.desired.q2" | "scenario.desired.q3" => "Sampled q_d of one joint [rad] at the times t.",
        "scenario.desired.frequency" | "scenario.disturbance.frequency" => "Angular frequencies [rad/s].",
        "scenario.desired.phase" | "scenario.disturbance.phase" => "Phases [rad].",
        "controller" => "The RISE controller (eqs. 5-8).",
        "controller.alpha1" => "a in alpha1 = a I (eq. 6); the paper does not give it.",
        "controller.kind" => "The control law: \"rise\" (the paper's), \"pd\", \"smc\", \"smc-sat\" or \"position\" (MuJoCo's position actuator).",
        "controller.position" => "The position servo's search box (kp, kv), instead of [pso]'s.",
        "controller.pd" => "PD's search box (kp, kd), instead of [pso]'s.",
        "controller.pd.lower" | "controller.smc.lower" | "controller.smc-sat.lower" | "controller.position.lower" => "Lower bounds of the kind's gains.",
        "controller.pd.upper" | "controller.smc.upper" | "controller.smc-sat.upper" | "controller.position.upper" => "Upper bounds of the kind's gains.",
        "controller.smc" => "SMC's search box (lambda, k, eta), instead of [pso]'s.",
        "controller.smc-sat" => "SMC-sat's search box (lambda, k, eta, phi), instead of [pso]'s.",
        "controller.torque_limit" => "Per-joint torque limits L [N m]: the arm receives clamp(tau, -L, L).",
        "controller.anti_windup" => "\"none\" (nu integrates as in eq. 8) or \"conditional\" (nu_j held while clamped and pushing further).",
        "controller.sample_period" => "Zero-order-hold controller: sample period Ts [s], a whole multiple of dt.",
        "controller.hold" => "What is held over a sample period: \"torque\" (the default) or \"setpoint\" (q_d and qdot_d; the feedback evaluated at every RK4 stage).",
        "scenario.noise" => "Gaussian noise on what the sampled controller measures (not on the MRSE).",
        "scenario.noise.q" => "Standard deviation per joint of the measured q [rad].",
        "scenario.noise.qdot" => "Standard deviation per joint of the measured qdot [rad/s].",
        "scenario.noise.seed" => "Seed of the realization (plant k of an uncertainty set: stream k).",
        "cost" => "fitness = mrse MRSE + rms_tau rms_tau + tv_tau tv_tau (the paper's: the MRSE alone).",
        "cost.mrse" => "Weight of the MRSE (eq. 10).",
        "cost.rms_tau" => "Weight of the RMS torque [N m].",
        "cost.tv_tau" => "Weight of tv_tau, the torque's total variation per second [N m/s] (chattering).",
        "pso" => "Particle swarm optimization (Table 2). Optional keys: inertia_end = W (inertia falls\n# linearly to W by the last iteration), stall_iterations = N (stop after N iterations without\n# improvement beyond stall_tolerance).",
        "pso.particles" => "Population size.",
        "pso.iterations" => "Iterations; the first evaluates the initial swarm.",
        "pso.inertia" => "Inertia weight w = chi (eq. 12).",
        "pso.c1" => "Cognitive factor c1 = chi phi1.",
        "pso.c2" => "Social factor c2 = chi phi2.",
        "pso.vmax" => "Velocity bound, every dimension.",
        "pso.lower" => "Lower bounds of (ks, beta1, alpha2).",
        "pso.upper" => "Upper bounds of (ks, beta1, alpha2).",
        "pso.topology" => "\"gbest\" (the paper's: every particle follows the swarm's best) or \"ring\" (lbest).",
        "pso.neighbors" => "Neighbours on each side in the ring topology.",
        "pso.boundary" => "A coordinate leaving the box: \"clamp\" (the paper's), \"reflect\" or \"random\".",
        "pso.stall_tolerance" => "Relative improvement below which an iteration counts as stalled.",
        "pso.verify_best" => "With an f32 GPU backend: re-evaluate every gain set that would become a swarm's best on\n# the f64 CPU reference first, so the best cost and the history are the reference's.",
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commented_default_loads_back_unchanged() {
        let text = Config::default().to_commented_toml().unwrap();
        assert_eq!(Config::parse(&text).unwrap(), Config::default());
        // Every key carries a comment.
        let keys = text
            .lines()
            .filter(|l| !l.starts_with('#') && l.contains(" = "))
            .count();
        let lines: Vec<&str> = text.lines().collect();
        let commented = lines
            .windows(2)
            .filter(|w| !w[1].starts_with('#') && w[1].contains(" = ") && w[0].starts_with('#'))
            .count();
        assert_eq!(keys, commented, "{text}");
    }

    #[test]
    fn real_arm_example_parses_when_uncommented() {
        let body: String = REAL_ARM_EXAMPLE
            .lines()
            .filter(|l| l.starts_with("# ") && l.contains(" = ") || l.starts_with("# ["))
            .map(|l| format!("{}\n", l.trim_start_matches("# ")))
            .collect();
        let c = Config::parse(&format!("[controller]\n{body}")).unwrap();
        assert_eq!(c.controller.torque_limit, Some([50.0; 3]));
        assert_eq!(c.controller.sample_period, Some(0.001));
        assert!(c.scenario.noise.is_some());
        assert!(c.closed_loop().is_ok());
        // A configuration with them prints them, each with its comment, and loads back.
        let text = c.to_commented_toml().unwrap();
        assert_eq!(Config::parse(&text).unwrap(), c);
        for key in [
            "torque_limit",
            "anti_windup",
            "sample_period",
            "[scenario.noise]",
        ] {
            let at = text.lines().position(|l| l.starts_with(key)).unwrap();
            assert!(text.lines().nth(at - 1).unwrap().starts_with('#'), "{key}");
        }
    }

    #[test]
    fn uncertainty_example_parses_when_uncommented() {
        let text: String = UNCERTAINTY_EXAMPLE
            .lines()
            .skip_while(|l| !l.starts_with("# [uncertainty]"))
            .map(|l| format!("{}\n", l.trim_start_matches("# ")))
            .collect();
        let cfg = Config::parse(&text).unwrap();
        let e = cfg.ensemble().unwrap();
        // One listed plant and sixteen sampled.
        assert_eq!(e.plants(), 17);
        assert_eq!(e.loops[0].robot.payload, 0.5);
    }

    /// "Every key is optional" holds inside every table: a file that sets any one key of the
    /// default configuration alone (to its default value) loads as the default.
    #[test]
    fn every_key_alone_loads_as_the_default() {
        fn leaves(
            v: &toml::Value,
            path: &mut Vec<String>,
            out: &mut Vec<(Vec<String>, toml::Value)>,
        ) {
            match v {
                toml::Value::Table(t) => {
                    for (k, x) in t {
                        path.push(k.clone());
                        leaves(x, path, out);
                        path.pop();
                    }
                }
                other => out.push((path.clone(), other.clone())),
            }
        }
        let default = toml::Value::try_from(Config::default()).unwrap();
        let mut keys = Vec::new();
        leaves(&default, &mut Vec::new(), &mut keys);
        assert!(keys.len() > 20, "{keys:?}");
        for (path, value) in keys {
            let mut v = value;
            for k in path.iter().rev() {
                let mut t = toml::map::Map::new();
                t.insert(k.clone(), v);
                v = toml::Value::Table(t);
            }
            let text = toml::to_string(&v).unwrap();
            assert_eq!(
                Config::parse(&text),
                Ok(Config::default()),
                "{} alone: {text}",
                path.join(".")
            );
        }
        // And a changed key keeps its table's other defaults.
        let c = Config::parse("[scenario.desired]\nfrequency = [2.0, 2.0, 2.0]\n").unwrap();
        let paper = crate::model::scenario::Sinusoids::paper_trajectory();
        let Desired::Sinusoids { sines, offset } = &c.scenario.desired else {
            panic!("{:?}", c.scenario.desired)
        };
        assert_eq!(sines.frequency, [2.0; 3]);
        assert_eq!(sines.amplitude, paper.amplitude);
        assert_eq!(sines.phase, paper.phase);
        assert_eq!(*offset, [0.0; 3]);
        let c = Config::parse("[scenario.disturbance]\namplitude = [0.0, 0.0, 0.0]\n").unwrap();
        let paper = crate::model::scenario::Sinusoids::paper_disturbance();
        assert_eq!(c.scenario.disturbance.frequency, paper.frequency);
        assert!(Config::parse("[scenario.desired]\nfreq = [2.0, 2.0, 2.0]\n").is_err());
    }

    #[test]
    fn json_config_is_the_toml_config() {
        let toml = "[scenario]\nhorizon = 2.0\nstart = \"trajectory\"\n[controller]\nalpha1 = 2\n[pso]\nlower = [1, 1, 1]\n";
        let json = r#"{"scenario": {"horizon": 2.0, "start": "trajectory"}, "controller": {"alpha1": 2}, "pso": {"lower": [1, 1, 1]}}"#;
        let a = Config::parse(toml).unwrap();
        assert_eq!(Config::parse_json(json).unwrap(), a);
        assert_eq!(a.controller.alpha1, 2.0);
        assert_eq!(Config::parse_json("{}").unwrap(), Config::default());
        for bad in [
            r#"{"robot": {"mass": [1, 2, 3]}}"#,
            r#"{"nonsense": {}}"#,
            r#"{"robot": {"masses": [1, 2]}}"#,
            r#"{"controller": {"alpha1": null}}"#,
            r#"{"controller": {"alpha1": "five"}}"#,
            "[1, 2]",
            "{",
        ] {
            assert!(Config::parse_json(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn bad_config_is_refused_with_its_line() {
        let e = Config::parse("[robot]\nmasses = [1.0, 2.0]\n").unwrap_err();
        assert!(e.starts_with("line 2"), "{e}");
        assert!(Config::parse("[robot]\nmass = 3\n").is_err());
        assert!(Config::parse("[nonsense]\n").is_err());
    }
}
