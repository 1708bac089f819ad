"""MuJoCo's actuator law in rise-pso against MuJoCo stepping it (PyPI `mujoco`).

What is compared with what:

- `rise-pso simulate --mjcf panda_nohand.xml` with `controller.kind = "position"` (per joint,
  the gains the file's actuators ship, from `robot --format json`), `hold = "setpoint"` and
  sample_period = dt: every sample of q against MuJoCo's own rollout of the same file, its
  integrator set to RK4 and its timestep to dt, with ctrl = q_d(t_k) written before each
  mj_step (MuJoCo holds ctrl over the RK4 step and evaluates the actuators at every stage).
  Joint limits and contacts are disabled in MuJoCo (rise-pso has neither); the Panda has no
  frictionloss; damping and armature are on in both. The run starts at q = 0, away from q_d, so
  the force ranges (±87 N m, ±12 on joints 5-7) clamp in part of it: 1e-9 relative.
- Cases: the shipped gains at dt = 0.5 ms, and a quarter of them at Menagerie's 2 ms (the
  shipped gains at 2 ms are chaotic under RK4: see CASES). And rise-pso's default
  `hold = "torque"` for contrast: that one differs from MuJoCo's rollout by far more than
  1e-9, so the comparison above can fail.

mujoco and numpy must be installed (python/ci.sh installs them).
"""

import math

import mujoco
import numpy as np
import pytest

from conftest import DATA, cli, cli_json

PANDA = DATA / "mjcf" / "panda_nohand.xml"
TOL = 1e-9


def shipped_gains():
    robot = cli_json("robot", "--mjcf", PANDA)
    acts = robot["robot"]["actuators"]
    kp = [a["kp"] for a in acts]
    kv = [a["kv"] for a in acts]
    return kp, kv


def simulate(tmp_path, kp, kv, hold, dt, horizon=0.6):
    cfg = tmp_path / f"position-{hold}-{dt}.toml"
    cfg.write_text(
        f'[robot]\nmjcf = "{PANDA}"\n'
        f'[controller]\nkind = "position"\nper_joint = true\nsample_period = {dt}\nhold = "{hold}"\n'
        f'[scenario]\nhorizon = {horizon}\ndt = {dt}\nstart = "zero"\nintegrator = "rk4"\n'
    )
    gains = ",".join(repr(float(x)) for x in list(kp) + list(kv))
    text = cli("simulate", "--config", cfg, "--gains", gains)
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("rise-pso")]
    header = lines[0].split(",")
    rows = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    n = sum(1 for h in header if h.startswith("q_") and not h.startswith("q_des"))
    q = rows[:, 1:1 + n]
    qd = rows[:, 1 + n:1 + 2 * n]
    tau = rows[:, [i for i, h in enumerate(header) if h.startswith("tau_")]]
    return rows[:, 0], q, qd, tau


def mujoco_rollout(qd, kp, kv, dt):
    spec = mujoco.MjSpec.from_file(str(PANDA))
    for a, p, v in zip(spec.actuators, kp, kv):
        a.gainprm[0] = p
        a.biasprm[1] = -p
        a.biasprm[2] = -v
    m = spec.compile()
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
    m.opt.timestep = dt
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_LIMIT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    assert np.all(m.dof_frictionloss == 0.0)
    d = mujoco.MjData(m)
    d.qpos[:] = 0.0
    d.qvel[:] = 0.0
    out = [d.qpos.copy()]
    for k in range(len(qd) - 1):
        d.ctrl[:] = qd[k]
        mujoco.mj_step(m, d)
        out.append(d.qpos.copy())
    return np.array(out), m


def rel(a, b):
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


# (gain scale, dt): the shipped gains at 0.5 ms, and a quarter of them at Menagerie's 2 ms. The
# shipped gains at 2 ms are beyond RK4's reach on joint 1 (the stages' torques alternate
# between the force range's ends), a chaotic run that no two implementations follow to 1e-9
# (test_shipped_gains_at_2ms_are_chaotic_under_rk4); the test checks that each case it
# compares is not one (gains changed by 1e-12 move q by < 1e-11). `pytest -s` prints the
# differences docs/urdf.md quotes.
CASES = [(1.0, 0.0005), (0.25, 0.002)]


@pytest.mark.parametrize("scale,dt", CASES)
def test_position_servo_with_held_setpoint_equals_mujoco_rk4(tmp_path, scale, dt):
    kp, kv = shipped_gains()
    kp = [scale * x for x in kp]
    kv = [scale * x for x in kv]
    t, q, qd, tau = simulate(tmp_path, kp, kv, "setpoint", dt)
    assert math.isclose(t[1] - t[0], dt, rel_tol=1e-12)
    _, q2, _, _ = simulate(tmp_path, [x * (1 + 1e-12) for x in kp], kv, "setpoint", dt)
    assert rel(q2, q) < 1e-11, "a chaotic case: no comparison to 1e-9 is meaningful"
    mj, m = mujoco_rollout(qd, kp, kv, dt)
    # The force ranges clamp in part of the run.
    limits = np.abs(m.actuator_forcerange[:, 1])
    clamped = np.isclose(np.abs(tau), limits[None, :], rtol=0, atol=1e-12)
    assert clamped.any() and not clamped.all(), "the force ranges must clamp in part of the run"
    e = rel(q, mj)
    print(f"scale {scale}, dt {dt}: q against MuJoCo's RK4 {e:.2e}, "
          f"moved by a 1e-12 change of kp {rel(q2, q):.2e}")
    assert e <= TOL, f"scale {scale}: max relative difference {e:.2e}"


def test_shipped_gains_at_2ms_are_chaotic_under_rk4(tmp_path):
    """The case the comparison above leaves out, measured: at 2 ms a 1e-12 change of kp moves q
    by far more than 1e-9, and MuJoCo's rollout leaves rise-pso's by as much within 0.1 s."""
    kp, kv = shipped_gains()
    t, q, qd, _ = simulate(tmp_path, kp, kv, "setpoint", 0.002)
    _, q2, _, _ = simulate(tmp_path, [x * (1 + 1e-12) for x in kp], kv, "setpoint", 0.002)
    mj, _ = mujoco_rollout(qd, kp, kv, 0.002)
    k = int(round(0.1 / 0.002))
    own, against = rel(q2, q), rel(q[:k + 1], mj[:k + 1])
    print(f"shipped gains at 2 ms: a 1e-12 change of kp moves q by {own:.2e}; "
          f"MuJoCo's RK4 leaves rise-pso's by {against:.2e} within 0.1 s")
    assert own > 1e-7 and against > 1e-7


def test_held_torque_is_not_what_mujoco_steps(tmp_path):
    kp, kv = shipped_gains()
    _, q, qd, _ = simulate(tmp_path, kp, kv, "torque", 0.0005)
    mj, _ = mujoco_rollout(qd, kp, kv, 0.0005)
    print(f"hold = torque against MuJoCo's RK4: {rel(q, mj):.2e}")
    assert rel(q, mj) > 1e-6


def test_python_shipped_equals_cli():
    """Evaluator(mjcf=..., shipped=True): the actuators' gains and their metrics, as
    `rise-pso evaluate --shipped --metrics` prints them."""
    import rise_pso

    ev = rise_pso.Evaluator(mjcf=PANDA, shipped=True, backend="cpu", horizon=0.5)
    kp, kv = shipped_gains()
    assert list(ev.shipped_gains) == kp + kv
    got = ev.metrics(ev.shipped_gains[None, :])
    text = cli("evaluate", "--mjcf", PANDA, "--shipped", "--metrics", "--backend", "cpu", "--horizon", "0.5")
    header, row = text.splitlines()[:2]
    want = dict(zip(header.split(","), map(float, row.split(","))))
    for k in ("mrse", "rms_tau", "peak_tau", "tv_tau", "max_e"):
        assert float(got[k][0][0]) == want[k], k
    with pytest.raises(ValueError, match="a URDF has no actuators"):
        rise_pso.Evaluator(urdf=DATA / "urdf" / "paper_arm.urdf", shipped=True, backend="cpu")
