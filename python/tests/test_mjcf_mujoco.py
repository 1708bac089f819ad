"""Robots read from MuJoCo MJCF files: the CLI against MuJoCo itself (PyPI `mujoco`).

What is compared with what:

- `rise-pso robot --mjcf FILE [--tip BODY] --states STATES.json --format json` at random states:
  the mass matrix M(q) + diag(armature) against MuJoCo's mj_fullM, the bias h(q, qdot) against
  qfrc_bias, and qddot against mj_forward's qacc, to 1e-10 norm-wise relative.
  MuJoCo runs with actuation and constraints disabled (no joint limits, no frictionloss
  constraint, no contacts), qfrc_applied = tau - f sgn(qdot): rise-pso models frictionloss f as
  that Coulomb term, so it is applied to MuJoCo by hand, and damping and armature stay on in
  both. Joints off rise-pso's chain are locked there (lumped at q = 0), so the MuJoCo copy has
  them deleted (MjSpec), which is the same rigid body.
- Models: tests/data/mjcf/classes.xml (default classes through an include, nested classes,
  childclass and class=, every orientation with eulerseq zyx in degrees, diaginertia with an
  orientation and fullinertia, a slide joint, joints at pos != 0, gears != 1, an off-chain
  branch with a joint, frictionloss), radian.xml (radians, eulerseq XYZ),
  panda_nohand.xml (Menagerie's Panda without meshes), and example-robot-data's URDFs (Panda,
  UR5, double pendulum) converted to MJCF by MuJoCo's own URDF loader (visuals and collisions
  stripped, fusestatic off) and saved with mj_saveLastXML.
- The Panda's actuators: their joint-space position gains (Actuator::shipped_position through
  the robot command's JSON) are Menagerie's kp and kv = kp / 10, and their force ranges the
  torque limits.

mujoco, numpy and example-robot-data must be installed (python/ci.sh installs them).
"""

import json
import pathlib
import re
import zlib

import mujoco
import numpy as np
import pytest

import urdf_oracle as uo
from conftest import DATA, cli_json

MJCF = DATA / "mjcf"
TOL = 1e-10

ERD = uo.example_robot_data_dir()
URDFS = {
    "panda": (ERD / "panda_description" / "urdf" / "panda.urdf", "panda_hand"),
    "ur5": (ERD / "ur_description" / "urdf" / "ur5_robot.urdf", None),
    "double_pendulum": (ERD / "double_pendulum_description" / "urdf" / "double_pendulum_continuous.urdf", None),
}


def rel_err(x, y) -> float:
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return float(np.linalg.norm(x - y) / max(np.linalg.norm(y), 1e-300))


def cli_robot(path, tip, states, tmp_path):
    sf = tmp_path / "states.json"
    sf.write_text(json.dumps({"states": states}))
    args = ["robot", "--mjcf", path, "--states", sf]
    if tip is not None:
        args += ["--tip", tip]
    return cli_json(*args)


def mujoco_copy(path, chain):
    """MuJoCo's model of `path` with every joint off `chain` deleted (and the actuators and
    equality constraints, which are disabled anyway and may name them)."""
    spec = mujoco.MjSpec.from_file(str(path))
    for a in list(spec.actuators) + list(spec.equalities):
        spec.delete(a)
    for j in list(spec.joints):
        if j.name not in chain:
            spec.delete(j)
    m = spec.compile()
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    return m


def random_states(n, rng, count=12):
    states = []
    for k in range(count):
        q = rng.uniform(-2.0, 2.0, n)
        qdot = rng.uniform(-2.0, 2.0, n)
        if k % 4 == 0:
            qdot[rng.integers(n)] = 0.0
        tau = rng.uniform(-5.0, 5.0, n)
        states.append({"q": q.tolist(), "qdot": qdot.tolist(), "tau": tau.tolist()})
    return states


def check_against_mujoco(path, tip, tmp_path, seed):
    head = cli_robot(path, tip, [], tmp_path)
    names = head["joints"]
    n = head["n"]
    friction = np.array([j["friction"] for j in head["robot"]["joints"]])
    states = random_states(n, np.random.default_rng(seed))
    got = cli_robot(path, tip, states, tmp_path)
    m = mujoco_copy(path, set(names))
    assert m.nv == n, (path, m.nv, n)
    d = mujoco.MjData(m)
    qadr = [m.joint(j).qposadr[0] for j in names]
    vadr = [m.joint(j).dofadr[0] for j in names]
    worst = 0.0
    for k, (s, g) in enumerate(zip(states, got["states"])):
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0
        d.qpos[qadr] = s["q"]
        d.qvel[vadr] = s["qdot"]
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[vadr] = np.asarray(s["tau"]) - friction * np.sign(s["qdot"])
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        want = {
            "mass_matrix": full[np.ix_(vadr, vadr)],
            "bias": d.qfrc_bias[vadr],
            "qddot": d.qacc[vadr],
        }
        for key, w in want.items():
            e = rel_err(g[key], w)
            worst = max(worst, e)
            assert e <= TOL, f"{path.name} state {k}: {key} off by {e:.3e}\n got {g[key]}\nwant {w.tolist()}"
    return head, worst


@pytest.mark.parametrize(
    "name, tip",
    [("classes.xml", "hand"), ("radian.xml", None), ("panda_nohand.xml", None)],
)
def test_test_models_match_mujoco(tmp_path, name, tip):
    check_against_mujoco(MJCF / name, tip, tmp_path, zlib.crc32(name.encode()))


def test_classes_model_reads_as_mujoco_compiles_it(tmp_path):
    """The classes, gears and ranges of classes.xml as MuJoCo compiles them."""
    head = cli_robot(MJCF / "classes.xml", "hand", [], tmp_path)
    m = mujoco.MjModel.from_xml_path(str(MJCF / "classes.xml"))
    r = head["robot"]
    assert r["timestep"] == m.opt.timestep == 0.001
    assert r["gravity"] == -m.opt.gravity[2]
    assert r["integrator"] == "RK4"
    for j in r["joints"]:
        mj = m.joint(j["name"])
        dof = mj.dofadr[0]
        assert j["armature"] == pytest.approx(m.dof_armature[dof], abs=0, rel=1e-15)
        assert j["damping"] == pytest.approx(m.dof_damping[dof], abs=0, rel=1e-15)
        assert j["friction"] == pytest.approx(m.dof_frictionloss[dof], abs=0, rel=1e-15)
        if m.jnt_limited[mj.id]:
            assert j["limits"] == pytest.approx(list(m.jnt_range[mj.id]), rel=1e-15)
        else:
            assert j["limits"] is None
    acts = {a["name"]: a for a in r["actuators"]}
    for i in range(m.nu):
        a = acts[m.actuator(i).name]
        assert a["gear"] == m.actuator_gear[i][0]
        if m.actuator_forcelimited[i]:
            assert a["forcerange"] == list(m.actuator_forcerange[i])
        g = m.actuator_gear[i][0]
        kp, bias = m.actuator_gainprm[i][0], m.actuator_biasprm[i][:3]
        if m.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_AFFINE and bias[1] == -kp and bias[0] == 0:
            assert (a["kp"], a["kv"]) == (g * g * kp, -g * g * bias[2])
        else:
            assert a["kp"] is None and "servo" in a
    # Torque limits: |gear| x the force range, the joint's actuatorfrcrange, the smaller.
    assert [j["effort"] for j in r["joints"]] == [15.0, 20.0, 15.0, 3.0]


def test_panda_actuators_are_menageries_servos(tmp_path):
    head = cli_robot(MJCF / "panda_nohand.xml", None, [], tmp_path)
    acts = head["robot"]["actuators"]
    kp = [4500, 4500, 3500, 3500, 2000, 2000, 2000]
    assert [a["kp"] for a in acts] == kp
    assert [a["kv"] for a in acts] == [k / 10 for k in kp]
    assert [a["joint"] for a in acts] == [f"joint{i}" for i in range(1, 8)]
    assert [j["torque_limit"] for j in head["robot"]["joints"]] == [87, 87, 87, 87, 12, 12, 12]


def converted(urdf: pathlib.Path, folder: pathlib.Path) -> pathlib.Path:
    """`urdf` through MuJoCo's URDF loader, saved as MJCF: a copy without <visual> and
    <collision> (their meshes are not needed) and with fusestatic off, so that every link stays
    a body."""
    text = urdf.read_text()
    text = re.sub(r"<visual>.*?</visual>|<visual .*?</visual>", "", text, flags=re.S)
    text = re.sub(r"<collision>.*?</collision>|<collision .*?</collision>", "", text, flags=re.S)
    text = re.sub(r"(<robot[^>]*>)", r'\1<mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco>', text, count=1)
    src = folder / urdf.name
    src.write_text(text)
    mujoco.MjModel.from_xml_path(str(src))
    out = folder / (urdf.stem + ".xml")
    mujoco.mj_saveLastXML(str(out), mujoco.MjModel.from_xml_path(str(src)))
    return out


@pytest.mark.parametrize("name", sorted(URDFS))
def test_urdfs_converted_by_mujoco_match_it(tmp_path, name):
    urdf, tip = URDFS[name]
    xml = converted(urdf, tmp_path)
    head, _ = check_against_mujoco(xml, tip, tmp_path, zlib.crc32(name.encode()))
    assert head["robot"]["mjcf"] == str(xml)
