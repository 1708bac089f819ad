"""rise-pso's `scenario.integrator = "euler"` and `"implicitfast"` against MuJoCo's integrators
of those names stepping the same MJCF file (PyPI `mujoco`).

What is compared with what:

- `rise-pso simulate --mjcf panda_nohand.xml` with `controller.kind = "position"` per joint
  (the shipped gains, and other gains), at Menagerie's own 2 ms, against MuJoCo's rollout of the
  same file with its integrator set to `mjINT_EULER` or `mjINT_IMPLICITFAST`, ctrl = q_d(t_k)
  written before each mj_step. Under both integrators the law is evaluated once per step, at
  its start, so rise-pso's continuous law is what MuJoCo steps: every sample of q, to 1e-9
  relative. Joint limits and contacts are disabled in MuJoCo (rise-pso has neither); the
  Panda's damping (1 N m s/rad) and armature (0.1) are on in both, and its damping is what
  `euler` takes implicitly.
- The run starts at q = 0, away from q_d, so the force ranges clamp in part of it (over a
  hundred joint-samples): the case where `implicitfast` must leave a clamped actuator's kv out
  of the implicit term (counting it anyway moves q̇ by 0.17 rad/s in one step on the Panda).
- rise-pso's `hold = "setpoint"` with sample_period = dt gives the same bits as the continuous
  law under these integrators (the law is evaluated once per step either way).

mujoco and numpy must be installed (python/ci.sh installs them).
"""

import subprocess

import mujoco
import numpy as np
import pytest

from conftest import DATA, cli, cli_json, cli_path

PANDA = DATA / "mjcf" / "panda_nohand.xml"
TOL = 1e-9
MJ = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}


def shipped_gains():
    acts = cli_json("robot", "--mjcf", PANDA)["robot"]["actuators"]
    return [a["kp"] for a in acts], [a["kv"] for a in acts]


def simulate(tmp_path, kp, kv, integrator, dt=0.002, horizon=1.0, hold=None):
    cfg = tmp_path / f"int-{integrator}-{hold}.toml"
    held = f'sample_period = {dt}\nhold = "{hold}"\n' if hold else ""
    cfg.write_text(
        f'[robot]\nmjcf = "{PANDA}"\n'
        f'[controller]\nkind = "position"\nper_joint = true\n{held}'
        f'[scenario]\nhorizon = {horizon}\ndt = {dt}\nstart = "zero"\nintegrator = "{integrator}"\n'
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


def mujoco_rollout(qd, kp, kv, dt, integrator):
    """MuJoCo's own rollout of the file with these gains in its actuators."""
    spec = mujoco.MjSpec.from_file(str(PANDA))
    for a, p, v in zip(spec.actuators, kp, kv):
        a.gainprm[0] = p
        a.biasprm[1] = -p
        a.biasprm[2] = -v
    m = spec.compile()
    m.opt.integrator = int(MJ[integrator])
    m.opt.timestep = dt
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_LIMIT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    assert np.all(m.dof_frictionloss == 0.0) and np.all(m.dof_damping == 1.0)
    d = mujoco.MjData(m)
    out = [d.qpos.copy()]
    for k in range(len(qd) - 1):
        d.ctrl[:] = qd[k]
        mujoco.mj_step(m, d)
        out.append(d.qpos.copy())
    return np.array(out), m


def rel(a, b):
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


# (integrator, gain scale): the shipped gains under implicitfast, and smaller ones. Under euler
# the shipped gains at 2 ms are chaotic (kv is explicit there, and kv·dt/I ≈ 1.3 on joint 1:
# a 1e-12 change of kp moves q by 4e-2, test_shipped_gains_are_chaotic_under_euler), a run no
# two implementations follow to 1e-9; each case compared is first checked not to be one.
CASES = [("implicitfast", 1.0), ("implicitfast", 0.3), ("euler", 0.3), ("euler", 0.1)]


@pytest.mark.parametrize("integrator,scale", CASES)
def test_position_servo_equals_mujoco_integrator(tmp_path, integrator, scale):
    kp, kv = shipped_gains()
    kp = [scale * x for x in kp]
    kv = [scale * x for x in kv]
    t, q, qd, tau = simulate(tmp_path, kp, kv, integrator)
    assert abs((t[1] - t[0]) - 0.002) < 1e-15
    _, q2, _, _ = simulate(tmp_path, [x * (1 + 1e-12) for x in kp], kv, integrator)
    assert rel(q2, q) < 1e-11, "a chaotic case: no comparison to 1e-9 is meaningful"
    mj, m = mujoco_rollout(qd, kp, kv, 0.002, integrator)
    limits = np.abs(m.actuator_forcerange[:, 1])
    clamped = np.isclose(np.abs(tau), limits[None, :], rtol=0, atol=1e-12)
    assert clamped.any() and not clamped.all(), "the force ranges must clamp in part of the run"
    e = rel(q, mj)
    print(f"{integrator}, gains x {scale}: q against MuJoCo's {integrator} {e:.2e} "
          f"({clamped.sum()} of {clamped.size} joint-samples clamped)")
    assert e <= TOL, f"{integrator} x {scale}: max relative difference {e:.2e}"


def test_shipped_gains_are_chaotic_under_euler(tmp_path):
    kp, kv = shipped_gains()
    _, q, _, _ = simulate(tmp_path, kp, kv, "euler")
    _, q2, _, _ = simulate(tmp_path, [x * (1 + 1e-12) for x in kp], kv, "euler")
    print(f"shipped gains under euler at 2 ms: a 1e-12 change of kp moves q by {rel(q2, q):.2e}")
    assert rel(q2, q) > 1e-7


@pytest.mark.parametrize("integrator", ["euler", "implicitfast"])
def test_held_setpoint_every_step_is_the_continuous_law(tmp_path, integrator):
    kp, kv = shipped_gains()
    _, q, _, tau = simulate(tmp_path, kp, kv, integrator)
    _, qs, _, taus = simulate(tmp_path, kp, kv, integrator, hold="setpoint")
    assert np.array_equal(q, qs) and np.array_equal(tau, taus)


def test_mjcf_default_is_the_files_integrator(tmp_path):
    """No scenario.integrator: the file's `implicit` is run as implicitfast; the template says
    so, and tune's settings write it out beside the robot's integrator as written."""
    kp, kv = shipped_gains()
    cfg = tmp_path / "default.toml"
    cfg.write_text(
        f'[robot]\nmjcf = "{PANDA}"\n[controller]\nkind = "position"\nper_joint = true\n'
        '[scenario]\nhorizon = 0.2\nstart = "zero"\n'
    )
    gains = ",".join(repr(float(x)) for x in kp + kv)
    r = subprocess.run([str(cli_path()), "simulate", "--config", str(cfg), "--gains", gains],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    template = cli("config", "--print-default", "--mjcf", PANDA)
    assert 'integrator = "implicitfast"' in template and "implicit\n# is run as implicitfast" in template
    tuned = cli_json("tune", "--config", cfg, "--particles", "4", "--iterations", "1", "--backend", "cpu")
    assert tuned["robot"]["integrator"] == "implicit"
    assert tuned["settings"]["scenario"]["integrator"] == "implicitfast"
    _, q, _, _ = simulate(tmp_path, kp, kv, "implicitfast", horizon=0.2)
    rows = [ln for ln in r.stdout.splitlines() if ln and not ln.startswith("rise-pso")]
    got = np.array([[float(x) for x in ln.split(",")] for ln in rows[1:]])[:, 1:8]
    assert np.array_equal(got, q)


@pytest.mark.parametrize("integrator", ["euler", "implicitfast"])
def test_gpu_f64_mrse_equals_mujocos(tmp_path, integrator):
    """The GPU kernel in f64 (lavapipe in CI) against MuJoCo directly: the MRSE of MuJoCo's own
    rollout (samples 1..S of ||q_d - q||, eq. 10) against `evaluate --backend gpu --precision
    f64` of the same gains, to 1e-9 relative."""
    kp, kv = shipped_gains()
    kp = [0.3 * x for x in kp]
    kv = [0.3 * x for x in kv]
    _, _, qd, _ = simulate(tmp_path, kp, kv, integrator)
    mj, _ = mujoco_rollout(qd, kp, kv, 0.002, integrator)
    want = float(np.mean(np.linalg.norm(qd[1:] - mj[1:], axis=1)))
    cfg = tmp_path / f"int-{integrator}-None.toml"
    gains = ",".join(repr(float(x)) for x in kp + kv)
    text = cli("evaluate", "--config", cfg, "--gains", gains, "--backend", "gpu", "--precision", "f64")
    got = float(text.splitlines()[1].split(",")[-1])
    print(f"{integrator}: GPU f64 MRSE {got:.12g}, MuJoCo's {want:.12g}, {abs(got - want) / want:.1e}")
    assert abs(got - want) <= 1e-9 * want
