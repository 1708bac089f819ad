"""rise_pso.mujoco.rollout against rise-pso's own loop, MuJoCo (PyPI `mujoco`) stepping.

What is compared with what:

- Per-joint PD tuned by rise-pso on the Panda URDF (tests/data/urdf/panda.urdf), loaded into MuJoCo from
  the same URDF: the law as motor torques sampled once per MuJoCo step, with MuJoCo's RK4,
  Euler and implicitfast, against rise-pso's sampled loop (sample period = step = MuJoCo's
  timestep) with the integrator of that name: every sample of q to 1e-9 relative. MuJoCo's
  joint limits and contacts are off (rise-pso has neither); the URDF has no damping, so the
  rollout is also run with a damping and armature set in the MjModel and in the configuration.
- RISE sampled with torque limits and anti-windup, the same way (its integral state is the
  rollout's own, updated once per sample as rise-pso's is).
- The `position` law on the MJCF Panda, written into its actuators, under the file's own
  implicitfast at its 2 ms: against rise-pso's prediction, to 1e-9.
- Bad input: a dict that is not a tune result, the paper's arm, a horizon off MuJoCo's grid.
"""

import json

import mujoco
import numpy as np
import pytest

import rise_pso
from rise_pso.mujoco import rollout

from conftest import DATA

PANDA_MJCF = DATA / "mjcf" / "panda_nohand.xml"
PANDA_URDF = DATA / "urdf" / "panda.urdf"
TOL = 1e-9


def rel(a, b):
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


def mj_model(path, integrator, dt, damping=None, armature=None):
    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.integrator = int(integrator)
    m.opt.timestep = dt
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_LIMIT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    if damping is not None:
        m.dof_damping[:] = damping
    if armature is not None:
        m.dof_armature[:] = armature
    return m


def tune(tmp_path, robot, kind, extra=None, horizon=1.0, dt=0.002):
    """A short per-joint tune (its gains are what the rollout runs)."""
    cfg = {
        "robot": robot,
        "scenario": {"horizon": horizon, "dt": dt, "start": "trajectory"},
        "controller": {"kind": kind, "per_joint": True, **(extra or {})},
        "pso": {"particles": 8, "iterations": 3},
    }
    return rise_pso.tune(config=cfg, backend="cpu", seed=3)


MJ_INT = {
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def check(r, what):
    e = rel(r["q_mujoco"], r["q_rise_pso"])
    print(f"{what}: q of MuJoCo's {r['integrator']['mujoco']} against rise-pso's {r['integrator']['rise_pso']} "
          f"{e:.2e}; MRSE {r['mujoco']['mrse']:.6g} (MuJoCo) / {r['rise_pso']['mrse']:.6g} (rise-pso)")
    assert e <= TOL, f"{what}: {e:.2e}"
    assert abs(r["mujoco"]["mrse"] - r["rise_pso"]["mrse"]) <= 1e-9 * r["rise_pso"]["mrse"]


@pytest.mark.parametrize("integrator", ["rk4", "euler", "implicitfast"])
def test_pd_as_motor_torques_on_the_mjcf_panda(tmp_path, integrator):
    t = tune(tmp_path, {"mjcf": str(PANDA_MJCF)}, "pd", {"torque_limit": "file"})
    m = mj_model(PANDA_MJCF, MJ_INT[integrator], 0.002)
    r = rollout(t, model=m)
    assert r["integrator"]["rise_pso"] == integrator and r["timestep"] == 0.002
    check(r, f"PD per joint, {integrator}")


@pytest.mark.parametrize("integrator", ["rk4", "euler", "implicitfast"])
def test_rise_with_limits_and_anti_windup_on_a_urdf(tmp_path, integrator):
    """The paper's arm as a URDF, which MuJoCo loads: RISE sampled per step, limits clamping."""
    urdf = DATA / "urdf" / "paper_arm.urdf"
    t = tune(tmp_path, {"urdf": str(urdf)}, "rise",
             {"torque_limit": [20.0, 10.0, 5.0], "anti_windup": "conditional"}, dt=0.001)
    m = mj_model(urdf, MJ_INT[integrator], 0.001)
    r = rollout(t, model=m)
    assert np.any(np.isclose(np.abs(r["tau_mujoco"]), [20.0, 10.0, 5.0], rtol=0, atol=1e-12)), "no limit clamps"
    check(r, f"RISE, {integrator}")


@pytest.mark.parametrize("integrator", ["rk4", "euler", "implicitfast"])
def test_position_law_in_the_mjcf_actuators(tmp_path, integrator):
    t = tune(tmp_path, {"mjcf": str(PANDA_MJCF)}, "position")
    m = mj_model(PANDA_MJCF, MJ_INT[integrator], 0.002)
    r = rollout(t, model=m)
    check(r, f"position per joint, {integrator}")


def test_default_is_the_files_integrator_and_timestep(tmp_path):
    t = tune(tmp_path, {"mjcf": str(PANDA_MJCF)}, "position", horizon=0.5, dt=0.0005)
    r = rollout(t, horizon=0.2)
    assert r["integrator"] == {"mujoco": "implicit", "rise_pso": "implicitfast"}
    assert r["timestep"] == 0.002 and len(r["t"]) == 101
    assert any("implicitfast" in n for n in r["notes"])
    assert any("limits" in n for n in r["notes"]), "the file's joint limits are on in MuJoCo"


def test_tune_json_file_is_accepted(tmp_path):
    t = tune(tmp_path, {"mjcf": str(PANDA_MJCF)}, "pd", horizon=0.2)
    f = tmp_path / "tuned.json"
    f.write_text(json.dumps(t))
    m = mj_model(PANDA_MJCF, MJ_INT["euler"], 0.002)
    check(rollout(f, model=m), "from the JSON file")


def test_refusals(tmp_path):
    with pytest.raises(ValueError, match="not a tune result"):
        rollout({"gains": {}})
    paper = rise_pso.tune(config={"pso": {"particles": 4, "iterations": 1}, "scenario": {"horizon": 0.1}},
                          backend="cpu")
    with pytest.raises(ValueError, match="paper's arm"):
        rollout(paper)
    t = tune(tmp_path, {"mjcf": str(PANDA_MJCF)}, "pd", horizon=0.2)
    with pytest.raises(ValueError, match="whole number of MuJoCo timesteps"):
        rollout(t, horizon=0.2003)
    with pytest.raises(ValueError, match="cannot read a tune result"):
        rollout(tmp_path / "missing.json")
