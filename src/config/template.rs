//! The commented configuration of a robot read from a file, every default written out: what
//! `rise-pso config --print-default --urdf FILE` (or `--mjcf FILE`) prints.

use std::path::Path;

use crate::model::chain::ChainModel;
use crate::model::chain_task::JointSinusoids;
use crate::model::scenario::Integrator;

/// A list of numbers as TOML.
fn list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// What a robot's template says of its file: a URDF, or an MJCF with its timestep and
/// integrator.
#[derive(Clone, Copy, Debug)]
pub enum Format {
    /// A URDF file.
    Urdf,
    /// An MJCF file, its `<option timestep>` \[s\] and the integrator its `<option
    /// integrator>` is run with.
    Mjcf(f64, Integrator),
}

/// The commented configuration of a URDF robot with every default written out (`rise-pso
/// config --print-default --urdf FILE`).
pub fn urdf(urdf: &Path, m: &ChainModel) -> String {
    template(urdf, m, Format::Urdf)
}

/// The commented configuration of an MJCF robot (`config --print-default --mjcf FILE`).
pub fn mjcf(mjcf: &Path, m: &ChainModel, timestep: f64, integrator: Integrator) -> String {
    template(mjcf, m, Format::Mjcf(timestep, integrator))
}

/// The `[robot]` section's lines that depend on the file's format.
fn robot_lines(format: Format, m: &ChainModel) -> String {
    match format {
        Format::Urdf => "\
# The URDF file (relative to this file's folder) and the link its chain ends at.\n\
urdf = {file:?}\n\
tip = {tip:?}\n\
# Gravitational acceleration along -z of the root link [m/s^2].\n\
gravity = 9.81\n\
# Whether the URDF's <dynamics damping friction> are part of the plant.\n\
friction = true\n\
# Armature (rotor inertia through the gearbox) per joint [kg m^2; kg on a prismatic joint]:\n\
# one number or a list. URDF has none; without it a light wrist makes RISE too stiff for RK4.\n\
armature = 0.0\n"
            .to_string(),
        Format::Mjcf(..) => {
            let a: Vec<f64> = m.bodies.iter().map(|b| b.armature).collect();
            format!(
                "\
# The MJCF file (relative to this file's folder) and the body its chain ends at.\n\
mjcf = {{file:?}}\n\
tip = {{tip:?}}\n\
# Gravitational acceleration along -z [m/s^2] (the file's <option gravity>).\n\
gravity = {g:?}\n\
# Whether the joints' damping and frictionloss (as f sgn(qdot)) are part of the plant.\n\
friction = true\n\
# Armature per joint [kg m^2; kg on a slide joint]: absent, the file's ({a}).\n\
# armature = {a}\n",
                g = m.gravity,
                a = list(&a),
            )
        }
    }
}

fn template(file: &Path, m: &ChainModel, format: Format) -> String {
    let canonical = std::fs::canonicalize(file)
        .unwrap_or_else(|_| file.to_path_buf())
        .display()
        .to_string();
    let robot = robot_lines(format, m)
        .replace("{file:?}", &format!("{canonical:?}"))
        .replace("{tip:?}", &format!("{:?}", m.tip));
    let (dt, dt_note, integrator, integrator_note) = match format {
        Format::Urdf => (0.001, "", Integrator::Rk4, ""),
        Format::Mjcf(ts, i) => (
            ts,
            " (the file's <option timestep>)",
            i,
            " (the file's <option integrator>; MuJoCo's implicit\n\
             # is run as implicitfast, without its Coriolis derivatives)",
        ),
    };
    let n = m.joints();
    let names: Vec<String> = m.joint_names();
    let limits: Vec<String> = m
        .bodies
        .iter()
        .map(|b| {
            b.limits
                .map_or("none".to_string(), |(lo, hi)| format!("[{lo}, {hi}]"))
        })
        .collect();
    let q = JointSinusoids::default_for(m);
    format!(
        "# rise-pso configuration for the robot '{name}' of {file}: {n} joints from '{root}' to\n\
         # '{tip}'. Every key is optional (a missing key takes the value shown); each list has one\n\
         # value per joint: {joints}.\n\
         # [pso] and [cost] are as `rise-pso config --print-default` shows them.\n\
         \n\
         [robot]\n\
         {robot}\
         # A point mass at the origin of the tip link [kg].\n\
         payload = 0.0\n\
         \n\
         [scenario]\n\
         # Horizon T [s].\n\
         horizon = 10.0\n\
         # Integration step and MRSE sampling period [s]{dt_note}; T/dt must be a whole number.\n\
         dt = {dt:?}\n\
         # How each step is integrated{integrator_note}: \"rk4\" (the law at every stage), or\n\
         # MuJoCo's \"euler\" (damping implicit) or \"implicitfast\" (damping and the position law's kv\n\
         # implicit), the law once per step.\n\
         integrator = \"{integrator}\"\n\
         # Initial state: \"zero\" (q = qdot = 0) or \"trajectory\" (on q_d).\n\
         start = \"zero\"\n\
         # A run diverges (fitness inf) once |q|, |qdot| or |nu| exceeds this.\n\
         divergence_bound = 1000000.0\n\
         \n\
         # Desired trajectory q_d,j = offset_j + amplitude_j sin(frequency_j t + phase_j), inside the\n\
         # joint limits read: {limits}.\n\
         [scenario.desired]\n\
         amplitude = {amp}\n\
         frequency = {freq}\n\
         phase = {phase}\n\
         offset = {offset}\n\
         \n\
         # A disturbance tau_d,j = amplitude_j sin(frequency_j t + phase_j) (none unless given):\n\
         # [scenario.disturbance]\n\
         # amplitude = {zeros}\n\
         # frequency = {ones}\n\
         # phase = {zeros}\n\
         \n\
         # Offsets of the initial state from the start (none unless given):\n\
         # [scenario.initial_offset]\n\
         # q = {zeros}\n\
         # qdot = {zeros}\n\
         \n\
         # Sensor noise on what a sampled controller measures (needs controller.sample_period): a\n\
         # standard deviation per joint, drawn once per plant from the seed.\n\
         # [scenario.noise]\n\
         # q = {zeros}\n\
         # qdot = {zeros}\n\
         # seed = 1\n\
         \n",
        name = m.name,
        file = canonical,
        root = m.root,
        tip = m.tip,
        joints = names.join(", "),
        limits = limits.join(", "),
        amp = list(&q.amplitude),
        freq = list(&q.frequency),
        phase = list(&q.phase),
        offset = list(&q.offset),
        zeros = list(&vec![0.0; n]),
        ones = list(&vec![1.0; n]),
    ) + &controller_and_uncertainty(m, format)
}

/// The `[controller]` and `[uncertainty]` sections of [`urdf`]'s template.
fn controller_and_uncertainty(m: &ChainModel, format: Format) -> String {
    let n = m.joints();
    let efforts: Vec<String> = m
        .bodies
        .iter()
        .map(|b| match b.effort {
            Some(e) if e > 0.0 => format!("{e}"),
            _ => "none".to_string(),
        })
        .collect();
    let c = crate::model::controller::ControllerParams::default();
    let (limit, from) = match format {
        Format::Urdf => ("urdf", "each joint's <limit effort>"),
        Format::Mjcf(..) => ("file", "the actuators' force ranges x gear"),
    };
    format!(
        "[controller]\n\
         # The control law: rise, pd, smc, smc-sat or position (MuJoCo's position servo).\n\
         kind = \"rise\"\n\
         # Gains shared by the joints (false), or one of each gain per joint (true: the gain set\n\
         # is ks_1..ks_N, beta1_1..beta1_N, alpha2_1..alpha2_N, each in its gain's box).\n\
         per_joint = false\n\
         # a in alpha1 = a I (eq. 6).\n\
         alpha1 = {alpha1:?}\n\
         # Per-joint torque limits: \"{limit}\" ({from}: {efforts}), [] for none,\n\
         # or one limit per joint [N m; N].\n\
         torque_limit = \"{limit}\"\n\
         # What nu does while a joint's torque is clamped: \"none\" or \"conditional\".\n\
         anti_windup = \"none\"\n\
         \n\
         # Optional: tune over perturbed plants (or the same keys in a file: --uncertainty FILE).\n\
         # [uncertainty]\n\
         # aggregate = \"mean\"          # the fitness over the plants: mean, worst or mean+Kstd\n\
         # include_nominal = true\n\
         # [[uncertainty.plant]]        # a listed plant; every key optional, lists one per joint\n\
         # mass = {zeros}               # relative change of each body's mass\n\
         # inertia = {zeros}            # ... of its inertia about its centre of mass\n\
         # payload = 0.5                # [kg] added at the tip link's origin\n\
         # disturbance_scale = 1.0\n\
         # q0_offset = {zeros}\n\
         # qdot0_offset = {zeros}\n\
         # [uncertainty.sample]         # plants drawn uniformly, seeded\n\
         # count = 16\n\
         # seed = 1\n\
         # mass = 0.2                   # each body's mass x (1 + U(-0.2, 0.2))\n\
         # inertia = 0.2\n\
         # payload = [0.0, 1.0]\n\
         # disturbance_scale = [1.0, 1.0]\n\
         # q0_offset = 0.05             # each q_j(0) + U(-0.05, 0.05)\n\
         # qdot0_offset = 0.0\n",
        efforts = efforts.join(", "),
        zeros = list(&vec![0.0; n]),
        alpha1 = c.alpha1,
    )
}
