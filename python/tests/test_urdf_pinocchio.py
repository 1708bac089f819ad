"""Robots read from URDF files: the CLI against an independent oracle built on Pinocchio.

What is compared with what:

- The paper's arm as a URDF (tests/data/urdf/paper_arm.urdf): Pinocchio's M(q) and h(q, qdot)
  of that file against the closed form of Section II (src/model/robot.rs), re-written here in
  numpy, to 1e-12 (this checks the URDF itself, and needs no CLI).
- `rise-pso robot --urdf FILE [--tip LINK] --config CFG --states STATES.json --format json`:
  the mass matrix M(q) + diag(armature), the bias h(q, qdot) = C(q, qdot) qdot + g(q) and the
  forward dynamics qddot = (M + diag(a))^-1 (tau - h - b qdot - f sgn qdot) at random states,
  against Pinocchio's CRBA, NLE and ABA (urdf_oracle.dynamics), to 1e-12 norm-wise relative,
  for the Panda (fingers locked), the UR5, the double pendulum, the paper's arm and a copy of it
  with Coulomb friction; armature 0 and 0.1, payload 0 and 0.5 kg.
- `rise-pso evaluate --config CFG --gains ... --metrics` of a URDF robot: every metric against
  urdf_oracle.closed_loop (the CLI's closed loop re-implemented in numpy around pinocchio.aba),
  to 1e-9, for the Panda and the UR5 (armature 0.1; no torque limit, the URDF's efforts, a list
  with anti-windup; RISE and PD), and the double pendulum (RISE, PD, SMC).
- The paper's arm: the oracle on paper_arm.urdf against `rise-pso evaluate` of the built-in
  arm (this needs no URDF support in the CLI), and the CLI on paper_arm.urdf against the CLI's
  built-in arm, to 1e-9.

The example-robot-data wheel and pin (Pinocchio) must be installed (python/ci.sh installs
them); nothing here is skipped.
"""

import json
import math
import os
import pathlib
import zlib

import numpy as np
import pinocchio as pin
import pytest

import urdf_oracle as uo
from conftest import DATA, cli, cli_csv, cli_json

PAPER_ARM = DATA / "urdf" / "paper_arm.urdf"
ERD = uo.example_robot_data_dir()
PANDA = ERD / "panda_description" / "urdf" / "panda.urdf"
UR5 = ERD / "ur_description" / "urdf" / "ur5_robot.urdf"
# The continuous variant: double_pendulum.urdf's revolute joints have lower = upper = 0 and
# effort 0, which leaves no joint range to sample.
PENDULUM = ERD / "double_pendulum_description" / "urdf" / "double_pendulum_continuous.urdf"

DYNAMICS_TOL = 1e-12
LOOP_TOL = 1e-9
PAPER_DESIRED = {
    "amplitude": [1.0, 1.0, 1.0],
    "frequency": [1.0, 1.0, 1.0],
    "phase": [0.0, math.pi / 2, math.pi / 3],
    "offset": [0.0, 0.0, 0.0],
}
PAPER_DISTURBANCE = {
    "amplitude": [0.2, 0.1, 0.1],
    "frequency": [2.0, 2.0, 1.0],
    "phase": [0.0, math.pi / 2, 0.0],
}


# --------------------------------------------------------------------------------------------
# Helpers


def rel_err(x, y) -> float:
    """||x - y|| / max(||y||, 1) (Frobenius for matrices)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    return float(np.linalg.norm(x - y) / max(np.linalg.norm(y), 1.0))


def metric_rel(got: float, want: float) -> float:
    if got == want:  # inf == inf for a diverged run
        return 0.0
    if not (math.isfinite(got) and math.isfinite(want)):
        return math.inf
    return abs(got - want) / max(abs(want), 1e-300)


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return repr(float(v))


def write_config(path: pathlib.Path, tables: dict) -> pathlib.Path:
    """A TOML file of {table name: {key: value}} (values None are left out)."""
    lines = []
    for name, keys in tables.items():
        lines.append(f"[{name}]")
        lines += [f"{k} = {toml_value(v)}" for k, v in keys.items() if v is not None]
        lines.append("")
    path.write_text("\n".join(lines))
    return path


def relative(path: pathlib.Path, folder: pathlib.Path) -> str:
    """`path` relative to `folder` (a config's urdf key is relative to the config's folder)."""
    return os.path.relpath(path, folder)


def seed_of(*parts) -> int:
    return zlib.crc32(repr(parts).encode())


def random_states(model, rng, count=20, zero_qdot=True):
    """q uniform within the joint limits (a continuous joint in [-pi, pi]), qdot ~ U(-2, 2),
    tau ~ U(-10, 10); a few states have qdot_j = 0 exactly (sgn(0) = 0)."""
    lo, hi, _ = uo.joint_limits(model)
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    n = model.nv
    states = []
    for k in range(count):
        q = rng.uniform(lo, hi)
        qdot = rng.uniform(-2.0, 2.0, n)
        tau = rng.uniform(-10.0, 10.0, n)
        if zero_qdot and k % 5 == 4:
            qdot[k % n] = 0.0
        states.append({"q": q.tolist(), "qdot": qdot.tolist(), "tau": tau.tolist()})
    return states


# The robots of the dynamics test: URDF, the tip the CLI must be given (None: the moving joints
# form one chain), the tip a payload sits at, the joint count.
ROBOTS = {
    "panda": (PANDA, "panda_hand", "panda_hand", 7),
    "ur5": (UR5, None, "tool0", 6),
    "double_pendulum": (PENDULUM, None, "link2", 2),
    "paper_arm": (PAPER_ARM, None, "tool", 3),
    "paper_arm_friction": (None, None, "tool", 3),  # written by the fixture below
}


@pytest.fixture(scope="module")
def friction_arm(tmp_path_factory) -> pathlib.Path:
    """paper_arm.urdf with viscous damping and Coulomb friction on every joint."""
    text = PAPER_ARM.read_text()
    dyn = ['damping="0.2" friction="0.3"', 'damping="0.1" friction="0.5"', 'damping="0.05" friction="0.2"']
    parts = text.split('<limit effort="1000" velocity="100"/>')
    assert len(parts) == 4
    out = parts[0]
    for d, rest in zip(dyn, parts[1:]):
        out += f'<limit effort="1000" velocity="100"/>\n    <dynamics {d}/>' + rest
    p = tmp_path_factory.mktemp("urdf") / "paper_arm_friction.urdf"
    p.write_text(out)
    return p


def robot_urdf(name, friction_arm) -> pathlib.Path:
    return friction_arm if name == "paper_arm_friction" else ROBOTS[name][0]


def cli_dynamics(tmp_path, urdf, tip, states, robot_keys):
    """`rise-pso robot` on `states` with the [robot] keys `robot_keys` (urdf relative to the
    config's folder, and also given as --urdf)."""
    cfg = write_config(tmp_path / "robot.toml", {"robot": {"urdf": relative(urdf, tmp_path), **robot_keys}})
    sf = tmp_path / "states.json"
    sf.write_text(json.dumps({"states": states}))
    args = ["robot", "--urdf", urdf, "--config", cfg, "--states", sf]
    if tip is not None:
        args += ["--tip", tip]
    return cli_json(*args)


def check_dynamics(got, model, b, f, states, label):
    n = model.nv
    assert got["n"] == n, label
    assert got["joints"] == uo.joint_names(model), label
    assert len(got["states"]) == len(states), label
    data = model.createData()
    worst = {"mass_matrix": 0.0, "bias": 0.0, "qddot": 0.0}
    for k, (s, g) in enumerate(zip(states, got["states"])):
        for key in ("q", "qdot", "tau"):
            assert np.array_equal(np.asarray(g[key], dtype=float), np.asarray(s[key])), (label, k, key)
        want = uo.dynamics(model, s["q"], s["qdot"], s["tau"], b, f, data)
        assert np.asarray(g["mass_matrix"]).shape == (n, n), (label, k)
        for key in worst:
            e = rel_err(g[key], want[key])
            worst[key] = max(worst[key], e)
            assert e <= DYNAMICS_TOL, f"{label} state {k}: {key} off by {e:.3e}\n got {g[key]}\nwant {want[key].tolist()}"
    return worst


# --------------------------------------------------------------------------------------------
# 1. paper_arm.urdf is the paper's arm (oracle only)


def closed_form(q, qdot, payload=0.0):
    """M(q), C(q, qdot) qdot and G(q) of the paper's planar arm (Section II, Table 1), with a
    point mass `payload` at the tip of link 3, written out independently of the CLI."""
    m1, m2, m3 = 1.2, 1.5, 3.0
    a1, a2, a3 = 0.5, 0.4, 0.3
    i1, i2, i3 = 43.33e-3, 25.08e-3, 32.67e-3
    g = 9.81
    mp = payload
    d1 = ((m1 / 4 + m2 + m3 + mp) * a1**2 + i1) / 2
    d2 = ((m2 / 4 + m3 + mp) * a2**2 + i2) / 2
    d3 = ((m3 / 4 + mp) * a3**2 + i3) / 2
    d4 = (m2 / 2 + m3 + mp) * a1 * a2
    d5 = (m3 / 2 + mp) * a1 * a3
    d6 = (m3 / 2 + mp) * a2 * a3
    q1, q2, q3 = q
    w1, w2, w3 = qdot
    c2, c3, c23 = math.cos(q2), math.cos(q3), math.cos(q2 + q3)
    s2, s3, s23 = math.sin(q2), math.sin(q3), math.sin(q2 + q3)
    m11 = 2 * (d1 + d2 + d3) + 2 * d4 * c2 + 2 * d5 * c23 + 2 * d6 * c3
    m12 = 2 * (d2 + d3) + d4 * c2 + d5 * c23 + 2 * d6 * c3
    m13 = 2 * d3 + d5 * c23 + d6 * c3
    m22 = 2 * (d2 + d3) + 2 * d6 * c3
    m23 = 2 * d3 + d6 * c3
    m33 = 2 * d3
    mm = np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]])
    c = np.array([
        [-w2 * d4 * s2 - d5 * s23 * (w2 + w3) - d6 * s3 * w3,
         -d4 * s2 * (w1 + w2) - d5 * s23 * (w1 + w2 + w3) - d6 * s3 * w3,
         -(d5 * s23 + d6 * s3) * (w1 + w2 + w3)],
        [(d4 * s2 + d5 * s23) * w1 - d6 * s3 * w3, -d6 * s3 * w3, -d6 * s3 * (w1 + w2 + w3)],
        [d5 * s23 * w1 + d6 * s3 * (w1 + w2), d6 * s3 * (w1 + w2), 0.0],
    ])
    gc1 = g * a1 * (m1 / 2 + m2 + m3 + mp)
    gc2 = g * a2 * (m2 / 2 + m3 + mp)
    gc3 = g * a3 * (m3 / 2 + mp)
    c1, c12, c123 = math.cos(q1), math.cos(q1 + q2), math.cos(q1 + q2 + q3)
    grav = np.array([gc1 * c1 + gc2 * c12 + gc3 * c123, gc2 * c12 + gc3 * c123, gc3 * c123])
    return mm, c @ np.asarray(qdot), grav


@pytest.mark.parametrize("payload", [0.0, 0.5])
def test_paper_arm_urdf_matches_closed_form(payload):
    model, b, f = uo.load(PAPER_ARM, tip="tool", payload=payload)
    assert uo.joint_names(model) == ["joint1", "joint2", "joint3"]
    assert b.tolist() == [0.0] * 3 and f.tolist() == [0.0] * 3
    assert uo.joint_limits(model)[2].tolist() == [1000.0] * 3
    rng = np.random.default_rng(seed_of("paper", payload))
    data = model.createData()
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 3)
        qdot = rng.uniform(-2, 2, 3)
        mm, cq, grav = closed_form(q, qdot, payload)
        d = uo.dynamics(model, q, qdot, np.zeros(3), b, f, data)
        assert np.linalg.norm(d["mass_matrix"] - mm) <= 1e-12 * np.linalg.norm(mm)
        assert np.linalg.norm(d["bias"] - (cq + grav)) <= 1e-12 * np.linalg.norm(cq + grav)
        # The gravity and velocity terms one by one (h at qdot = 0 is G alone).
        g0 = uo.dynamics(model, q, np.zeros(3), np.zeros(3), b, f, data)["bias"]
        assert np.linalg.norm(g0 - grav) <= 1e-12 * np.linalg.norm(grav)


def test_oracle_is_consistent():
    """The oracle's own identities: (M + diag a) qddot + h + b qdot + f sgn qdot = tau, the
    armature only on M's diagonal, the damping kept by the reduced (finger-locked) Panda, and
    the lumped fingers' mass."""
    full = uo.pin.buildModelFromUrdf(str(PANDA))
    for armature in (0.0, 0.1, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]):
        model, b, f = uo.load(PANDA, tip="panda_hand", armature=armature, payload=0.5)
        assert model.nv == 7 and model.damping.tolist() == b.tolist()
        assert b.tolist() == [0.003] * 7 and f.tolist() == [0.0] * 7
        bare, _, _ = uo.load(PANDA, tip="panda_hand", payload=0.5)
        rng = np.random.default_rng(3)
        for s in random_states(model, rng, count=5):
            d = uo.dynamics(model, s["q"], s["qdot"], s["tau"], b, f)
            lhs = d["mass_matrix"] @ d["qddot"] + d["bias"] + b * np.asarray(s["qdot"]) + f * uo.sgn(s["qdot"])
            assert rel_err(lhs, s["tau"]) <= 1e-12
            d0 = uo.dynamics(bare, s["q"], s["qdot"], s["tau"], b, f)
            a = np.broadcast_to(np.asarray(armature, dtype=float), (7,))
            assert np.linalg.norm(d["mass_matrix"] - d0["mass_matrix"] - np.diag(a)) <= 1e-13
            assert rel_err(d["bias"], d0["bias"]) <= 1e-14
    # Every link's mass is in the 7-joint model, the fingers' included.
    model, _, _ = uo.load(PANDA, tip="panda_hand")
    total = sum(full.inertias[j].mass for j in range(full.njoints))
    assert abs(sum(model.inertias[j].mass for j in range(model.njoints)) - total) <= 1e-12 * total
    with pytest.raises(ValueError, match="one chain"):
        uo.load(PANDA)


# --------------------------------------------------------------------------------------------
# 2. `rise-pso robot`: dynamics against Pinocchio


DYNAMICS_CASES = [
    (name, armature, payload)
    for name in ROBOTS
    for armature in (0.0, 0.1)
    for payload in (0.0, 0.5)
]


@pytest.mark.parametrize("name,armature,payload", DYNAMICS_CASES)
def test_robot_dynamics_equal_pinocchio(tmp_path, friction_arm, name, armature, payload):
    urdf = robot_urdf(name, friction_arm)
    _, tip, payload_tip, n = ROBOTS[name]
    tip = payload_tip if payload else tip
    model, b, f = uo.load(urdf, tip=tip, armature=armature, payload=payload, friction=True)
    assert model.nv == n
    if name in ("double_pendulum", "paper_arm_friction"):
        assert np.all(b > 0)
    if name == "paper_arm_friction":
        assert np.all(f > 0)
    states = random_states(model, np.random.default_rng(seed_of(name, armature, payload)))
    keys = {"armature": armature or None, "payload": payload or None}
    if tip is not None and name != "panda":
        keys["tip"] = tip  # in the config for these; the Panda's on the command line
        tip = None
    got = cli_dynamics(tmp_path, urdf, tip, states, keys)
    check_dynamics(got, model, b, f, states, f"{name} armature={armature} payload={payload}")


def test_robot_options(tmp_path, friction_arm):
    """Gravity, an armature per joint, friction = false, and --urdf overriding the config's."""
    # The Panda under lunar-ish gravity with one armature per joint.
    arm = [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35]
    model, b, f = uo.load(PANDA, tip="panda_hand", gravity=3.7, armature=arm, payload=0.2)
    states = random_states(model, np.random.default_rng(11))
    got = cli_dynamics(tmp_path, PANDA, "panda_hand", states, {"gravity": 3.7, "armature": arm, "payload": 0.2})
    check_dynamics(got, model, b, f, states, "panda gravity 3.7")
    # Damping and friction switched off.
    for urdf, label in ((PENDULUM, "double_pendulum"), (friction_arm, "paper_arm_friction")):
        model, b, f = uo.load(urdf, friction=False, armature=0.1)
        assert not b.any() and not f.any()
        states = random_states(model, np.random.default_rng(12))
        got = cli_dynamics(tmp_path, urdf, None, states, {"friction": False, "armature": 0.1})
        check_dynamics(got, model, b, f, states, f"{label} friction=false")
    # --urdf wins over the config's urdf (here the paper's arm).
    model, b, f = uo.load(UR5)
    states = random_states(model, np.random.default_rng(13), count=5)
    cfg = write_config(tmp_path / "other.toml", {"robot": {"urdf": relative(PAPER_ARM, tmp_path)}})
    sf = tmp_path / "s.json"
    sf.write_text(json.dumps({"states": states}))
    got = cli_json("robot", "--urdf", UR5, "--config", cfg, "--states", sf)
    check_dynamics(got, model, b, f, states, "ur5 over the config's paper arm")


# --------------------------------------------------------------------------------------------
# 3. `rise-pso evaluate` of a URDF robot: the closed loop against the oracle


def mid_range_desired(model, amplitude, offset=None):
    """Sinusoids of `amplitude` about the middle of each joint's range (0 for a continuous
    joint, or `offset`), with frequencies 1, 1.25, ... rad/s and phases 0, 0.4, ... rad."""
    lo, hi, _ = uo.joint_limits(model)
    n = model.nv
    if offset is None:
        offset = np.where(np.isfinite(lo) & np.isfinite(hi), (lo + hi) / 2, 0.0)
    des = {
        "amplitude": [float(amplitude)] * n,
        "frequency": [1.0 + 0.25 * j for j in range(n)],
        "phase": [0.4 * j for j in range(n)],
        "offset": [float(x) for x in offset],
    }
    for j in range(n):
        assert lo[j] < des["offset"][j] - amplitude and des["offset"][j] + amplitude < hi[j]
    return des


URDF_DEFAULT = "leave the key out"


def loop_config(path, urdf, task, robot_keys):
    """The TOML of a URDF robot's closed loop `task` (the keys urdf_oracle.closed_loop reads).
    torque_limit goes in as task["torque_limit_key"] when there is one ("urdf", or
    URDF_DEFAULT for no key at all), else as the oracle's list ([] for None)."""
    limit = task.get("torque_limit_key")
    if limit is None:
        limit = [] if task.get("torque_limit") is None else list(task["torque_limit"])
    controller = {
        "kind": task["kind"],
        "alpha1": task.get("alpha1"),
        "torque_limit": None if limit == URDF_DEFAULT else limit,
        "anti_windup": "conditional" if task.get("anti_windup") else None,
    }
    if task.get("setpoint_steps"):
        controller["sample_period"] = task["setpoint_steps"] * task["dt"]
        controller["hold"] = "setpoint"
    tables = {
        "robot": {"urdf": relative(urdf, path.parent), **robot_keys},
        "controller": controller,
        "scenario": {
            "horizon": task["horizon"],
            "dt": task["dt"],
            "start": task["start"],
            "divergence_bound": task.get("divergence_bound"),
        },
        "scenario.desired": task["desired"],
    }
    if task.get("disturbance") is not None:
        tables["scenario.disturbance"] = task["disturbance"]
    return write_config(path, tables)


def cli_metrics(*args):
    return cli_csv("evaluate", "--backend", "cpu", "--metrics", *args)


def gains_args(gain_sets):
    out = []
    for g in gain_sets:
        out += ["--gains", ",".join(repr(float(x)) for x in g)]
    return out


def compare_loop(tmp_path, label, urdf, robot, task, gain_sets, check_header=False):
    """The CLI's metrics of every gain set of `task` against the oracle's; returns the oracle's."""
    model, b, f = robot
    cfg = loop_config(tmp_path / f"{label}.toml", urdf, task, task["robot_keys"])
    if check_header and task["kind"] == "rise":
        header = cli("evaluate", "--backend", "cpu", "--metrics", "--config", cfg, *gains_args(gain_sets[:1]))
        assert header.splitlines()[0] == "ks,beta1,alpha2,mrse,rms_tau,peak_tau,tv_tau,max_e"
    rows = cli_metrics("--config", cfg, *gains_args(gain_sets))
    assert len(rows) == len(gain_sets), label
    out = []
    for g, row in zip(gain_sets, rows):
        want = uo.closed_loop(model, b, f, dict(task, gains=g))
        for k in uo.METRICS:
            e = metric_rel(row[k], want[k])
            assert e <= LOOP_TOL, f"{label} gains {g}: {k} = {row[k]!r}, oracle {want[k]!r} (rel {e:.2e})"
        out.append(want)
    return out


ARM_LOOPS = {
    # robot: (urdf, tip, desired offset override, start)
    "panda": (PANDA, "panda_hand", None, "zero"),
    "ur5": (UR5, None, [0.0, -1.0, 1.0, -1.0, 0.0, 0.0], "zero"),
}
RISE_GAINS = [[20.0, 5.0, 10.0], [30.0, 10.0, 30.0], [10.0, 2.0, 5.0]]
PD_GAINS = [[400.0, 40.0]]


@pytest.mark.parametrize("name", list(ARM_LOOPS))
@pytest.mark.parametrize("limit", ["none", "urdf", "list"])
def test_arm_closed_loop_equals_oracle(tmp_path, name, limit):
    urdf, tip, offset, start = ARM_LOOPS[name]
    model, b, f = uo.load(urdf, tip=tip, armature=0.1)
    n = model.nv
    effort = uo.joint_limits(model)[2]
    task = {
        "horizon": 1.0,
        "dt": 1e-3,
        "alpha1": 5.0,
        "start": start,
        "desired": mid_range_desired(model, 0.3, offset),
        "disturbance": {"amplitude": [0.5] * n, "frequency": [2.0] * n, "phase": [0.3 * j for j in range(n)]},
        "robot_keys": {"tip": tip, "armature": 0.1},
        "anti_windup": False,
    }
    if limit == "none":
        task["torque_limit"] = None
    elif limit == "urdf":
        task["torque_limit"] = effort.tolist()
        task["torque_limit_key"] = "urdf"
    else:
        task["torque_limit"] = (0.6 * effort).tolist()
        task["anti_windup"] = True
    rise = compare_loop(tmp_path, f"{name}-{limit}-rise", urdf, (model, b, f), dict(task, kind="rise"), RISE_GAINS,
                        check_header=limit == "none")
    pd = compare_loop(tmp_path, f"{name}-{limit}-pd", urdf, (model, b, f), dict(task, kind="pd", anti_windup=False),
                      PD_GAINS)
    position = compare_loop(tmp_path, f"{name}-{limit}-position", urdf, (model, b, f),
                            dict(task, kind="position", anti_windup=False), PD_GAINS)
    # A setpoint streamed every 4 ms to a drive whose loop is closed continuously (hold =
    # "setpoint"): the position servo and RISE.
    held = dict(task, kind="position", anti_windup=False, setpoint_steps=4)
    position += compare_loop(tmp_path, f"{name}-{limit}-position-held", urdf, (model, b, f), held, PD_GAINS)
    rise += compare_loop(tmp_path, f"{name}-{limit}-rise-held", urdf, (model, b, f),
                         dict(task, kind="rise", setpoint_steps=4), RISE_GAINS[:1])
    runs = rise + pd + position
    assert all(math.isfinite(r["mrse"]) for r in runs), runs
    if limit != "none":
        # The limits bite: some run's peak torque is a joint's limit.
        lims = task["torque_limit"]
        assert any(abs(r["peak_tau"] - L) <= 1e-12 * L for r in runs for L in lims), runs


def test_panda_default_torque_limit_is_urdf(tmp_path):
    """No torque_limit key: a URDF robot's default is its <limit effort>."""
    model, b, f = uo.load(PANDA, tip="panda_hand", armature=0.1)
    n = model.nv
    task = {
        "kind": "rise",
        "horizon": 0.5,
        "dt": 1e-3,
        "alpha1": 5.0,
        "start": "zero",
        "desired": mid_range_desired(model, 0.3),
        "disturbance": None,
        "torque_limit": uo.joint_limits(model)[2].tolist(),
        "torque_limit_key": URDF_DEFAULT,
        "robot_keys": {"tip": "panda_hand", "armature": 0.1},
    }
    runs = compare_loop(tmp_path, "panda-default", PANDA, (model, b, f), task, [[30.0, 10.0, 30.0]])
    assert runs[0]["peak_tau"] == 87.0


PENDULUM_LOOPS = [
    ("rise", [[1.0, 0.05, 5.0], [3.0, 0.2, 10.0]]),
    ("pd", [[5.0, 0.5]]),
    ("position", [[5.0, 0.5]]),
    ("smc", [[5.0, 0.5, 0.02]]),
]


@pytest.mark.parametrize("limit", [None, [0.4, 0.15]])
def test_double_pendulum_closed_loop_equals_oracle(tmp_path, limit):
    # Its links weigh 0.27 and 0.33 kg: armature 0.01 and small gains keep RK4 at 1 ms stable.
    model, b, f = uo.load(PENDULUM, armature=0.01)
    assert np.all(b == 0.05)
    task = {
        "horizon": 1.0,
        "dt": 1e-3,
        "alpha1": 5.0,
        "start": "trajectory",
        "desired": {"amplitude": [0.2, 0.3], "frequency": [1.0, 1.5], "phase": [0.0, 0.5], "offset": [0.3, -0.2]},
        "disturbance": {"amplitude": [0.01, 0.01], "frequency": [3.0, 2.0], "phase": [0.0, 0.0]},
        "torque_limit": limit,
        "robot_keys": {"armature": 0.01},
    }
    for kind, gains in PENDULUM_LOOPS:
        runs = compare_loop(tmp_path, f"pendulum-{kind}", PENDULUM, (model, b, f),
                            dict(task, kind=kind, anti_windup=limit is not None and kind == "rise"), gains)
        assert all(math.isfinite(r["mrse"]) for r in runs), runs


# --------------------------------------------------------------------------------------------
# 4. The paper's arm: paper_arm.urdf against the built-in arm


PAPER_TASK = {
    "horizon": 10.0,
    "dt": 1e-3,
    "alpha1": 5.0,
    "desired": PAPER_DESIRED,
    "disturbance": PAPER_DISTURBANCE,
    "torque_limit": None,
    "robot_keys": {},
}


def builtin_metrics(gain_sets, *args):
    return cli_metrics(*args, *gains_args(gain_sets))


@pytest.mark.parametrize("kind,gains,start", [
    ("rise", [25.32, 16.7, 29.3], "zero"),
    ("rise", [30.0, 30.0, 30.0], "trajectory"),
    ("pd", [100.0, 10.0], "zero"),
    ("position", [100.0, 10.0], "zero"),
    ("position", [400.0, 30.0], "trajectory"),
])
def test_paper_arm_oracle_equals_builtin(kind, gains, start):
    """The oracle on paper_arm.urdf, the paper's task (T = 10 s), against the CLI's built-in
    arm (today's CLI has it)."""
    model, b, f = uo.load(PAPER_ARM)
    want = uo.closed_loop(model, b, f, dict(PAPER_TASK, kind=kind, gains=gains, start=start))
    row = builtin_metrics([gains], "--controller", kind, "--start", start)[0]
    for k in uo.METRICS:
        assert metric_rel(row[k], want[k]) <= LOOP_TOL, (k, row[k], want[k])


PAPER_GAINS = [[25.32, 16.7, 29.3], [30.0, 29.9907, 30.0], [10.0, 1.0, 5.0], [2.0, 0.5, 3.0], [10.0, 5.0, 20.0, 2.0]]


@pytest.mark.parametrize("start", ["zero", "trajectory"])
def test_paper_arm_urdf_equals_builtin(tmp_path, start):
    """The CLI on paper_arm.urdf (the paper's task written out) against its built-in arm:
    unlimited, with the URDF's default limits (1000 N m, against the built-in arm limited to
    the same), and with a payload at the tool."""
    task = dict(PAPER_TASK, kind="rise", start=start)
    cases = [
        ({}, {}),
        ({}, {"controller": {"torque_limit": [1000.0] * 3}}),  # the URDF's efforts
        ({"tip": "tool", "payload": 0.5}, {"robot": {"payload": 0.5}}),
    ]
    for k, (robot_keys, builtin_tables) in enumerate(cases):
        t = dict(task, robot_keys=robot_keys)
        if k == 1:
            t["torque_limit_key"] = URDF_DEFAULT  # no key: the URDF's <limit effort>
        cfg = loop_config(tmp_path / f"paper-{k}.toml", PAPER_ARM, t, robot_keys)
        got = cli_metrics("--config", cfg, *gains_args(PAPER_GAINS))
        args = []
        if builtin_tables:
            args = ["--config", write_config(tmp_path / f"builtin-{k}.toml", builtin_tables)]
        want = builtin_metrics(PAPER_GAINS, "--start", start, *args)
        assert len(got) == len(want) == len(PAPER_GAINS)
        for g, r, w in zip(PAPER_GAINS, got, want):
            for m in uo.METRICS:
                e = metric_rel(r[m], w[m])
                assert e <= LOOP_TOL, f"case {k} gains {g}: {m} = {r[m]!r}, built-in {w[m]!r} (rel {e:.2e})"
        if k == 1 and start == "zero":
            # The limit bites for (2, 0.5, 3), whose unlimited peak is about 1578 N m.
            assert any(r["peak_tau"] == 1000.0 for r in got)


# --------------------------------------------------------------------------------------------
# An uncertainty set of a URDF robot: every plant against the oracle on a perturbed model


def perturbed_model(base, tip, plant, payload):
    """`base` (loaded without payload) with body j's mass scaled by 1 + mass[j] and its
    inertia about its centre of mass by 1 + inertia[j], the centre of mass kept, then the
    robot's payload plus the plant's as a point mass at the tip link's origin."""
    model = pin.Model(base)
    n = model.nv
    dm = plant.get("mass", [0.0] * n)
    di = plant.get("inertia", [0.0] * n)
    for j in range(1, model.njoints):
        i = model.inertias[j]
        model.inertias[j] = pin.Inertia(i.mass * (1 + dm[j - 1]), i.lever, i.inertia * (1 + di[j - 1]))
    total = payload + plant.get("payload", 0.0)
    if total != 0.0:
        frame = model.frames[model.getFrameId(tip, pin.BODY)]
        point = pin.Inertia(float(total), np.zeros(3), np.zeros((3, 3)))
        model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + frame.placement.act(point)
    return model



def test_uncertainty_set_plants_equal_the_oracle_on_perturbed_models(tmp_path):
    """`evaluate --metrics --uncertainty` of the Panda (armature 0.1, a 0.3 kg payload): each
    plant (listed: per-body mass and inertia changes, an extra payload, a scaled disturbance,
    offsets of q(0) and qdot(0)) equals the loop around pinocchio.aba on the model perturbed
    in the test, to 1e-9."""
    urdf, tip, payload = PANDA, "panda_hand", 0.3
    base, b, f = uo.load(urdf, tip=tip, armature=0.1)
    n = base.nv
    rng = np.random.default_rng(31)
    plants = [
        {},
        {
            "mass": rng.uniform(-0.3, 0.3, n).tolist(),
            "inertia": rng.uniform(-0.3, 0.3, n).tolist(),
            "payload": 0.7,
            "disturbance_scale": 2.5,
            "q0_offset": rng.uniform(-0.05, 0.05, n).tolist(),
            "qdot0_offset": rng.uniform(-0.1, 0.1, n).tolist(),
        },
        # The last body scaled: the robot's payload is taken out, not scaled with it.
        {"mass": [0.0] * (n - 1) + [0.4], "inertia": [0.0] * (n - 1) + [-0.5], "payload": -0.2},
    ]
    lines = ['aggregate = "worst"', ""]
    for p in plants:
        lines.append("[[plant]]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in p.items()]
        lines.append("")
    ufile = tmp_path / "u.toml"
    ufile.write_text("\n".join(lines))
    task = {
        "kind": "rise",
        "horizon": 1.0,
        "dt": 1e-3,
        "alpha1": 5.0,
        "start": "zero",
        "desired": mid_range_desired(base, 0.3),
        "disturbance": {"amplitude": [0.5] * n, "frequency": [2.0] * n, "phase": [0.3 * j for j in range(n)]},
        "torque_limit": None,
        "anti_windup": False,
    }
    cfg = loop_config(tmp_path / "panda.toml", urdf, task, {"tip": tip, "armature": 0.1, "payload": payload})
    rows = cli_metrics("--config", cfg, "--uncertainty", ufile, *gains_args(RISE_GAINS))
    assert len(rows) == len(RISE_GAINS) * len(plants)
    worst = cli_csv("evaluate", "--backend", "cpu", "--config", cfg, "--uncertainty", ufile, *gains_args(RISE_GAINS))
    for gi, g in enumerate(RISE_GAINS):
        mrse = []
        for k, p in enumerate(plants):
            row = rows[gi * len(plants) + k]
            assert row["plant"] == k
            model = perturbed_model(base, tip, p, payload)
            t = dict(task, gains=g)
            t["disturbance"] = dict(task["disturbance"])
            t["disturbance"]["amplitude"] = [a * p.get("disturbance_scale", 1.0) for a in task["disturbance"]["amplitude"]]
            t["initial_offset"] = {"q": p.get("q0_offset", [0.0] * n), "qdot": p.get("qdot0_offset", [0.0] * n)}
            want = uo.closed_loop(model, b, f, t)
            for m in uo.METRICS:
                e = metric_rel(row[m], want[m])
                assert e <= LOOP_TOL, f"plant {k}, gains {g}: {m} = {row[m]!r}, oracle {want[m]!r} (rel {e:.2e})"
            mrse.append(want["mrse"])
        # The fitness is the worst plant's.
        assert metric_rel(worst[gi]["worst_mrse"], max(mrse)) <= LOOP_TOL
