"""rise_pso.export (and `rise-pso export`) against what runs the exported gains.

- **mjcf against MuJoCo** (PyPI `mujoco`): the `position` law and PD, tuned per joint with the
  setpoint held over each sample (sample period = the step, as MuJoCo holds ctrl over a step),
  are exported into Menagerie's Panda (tests/data/mjcf/panda_nohand.xml) and, for the Panda
  URDF (with an armature of 0.1 kg m² per joint, as Menagerie's Panda has: without one these
  gains make RK4 at 2 ms chaotic on the light wrist, a 1e-16 difference of the two codes' sums
  growing to 1e-12 in 15 steps), into a minimal MJCF of its chain. MuJoCo loads the file, runs RK4 at the sample period
  with ctrl = q_d (and q̇_d for PD's velocity actuators) written each step; its q equals
  rise-pso's `simulate` to 1e-9 relative at every step. Force limits low enough to clamp in
  part of the run; MuJoCo's joint limits, contacts and frictionloss are off (rise-pso has
  none of them; the Panda has no frictionloss).
- **ros2-control against its schema**: the file parses as YAML and every key is one of the
  parameter definition of the release it names (the key lists below, copied from it), with
  the tuned gains and the limits as clamps.
- Bad input, one line each and nothing written: not a tune result, a law a format cannot
  express, an MJCF whose actuators name joints it does not have, an existing output file.
"""

import json
import os
import subprocess

import mujoco
import numpy as np
import pytest
import yaml

import rise_pso

from conftest import DATA

PANDA_MJCF = DATA / "mjcf" / "panda_nohand.xml"
PANDA_URDF = DATA / "urdf" / "panda.urdf"
TOL = 1e-9
LIMITS = [30.0, 30.0, 30.0, 30.0, 6.0, 6.0, 6.0]

# ros2_controllers 6.9.0 (rolling, commit 94e74de, 2026-08-18),
# joint_trajectory_controller/src/joint_trajectory_controller_parameters.yaml: the top-level
# parameters and those of `gains.__map_joints`.
JTC_KEYS = {
    "joints", "command_joints", "command_interfaces", "state_interfaces", "speed_scaling",
    "allow_partial_joints_goal", "allow_trajectory_replacement", "interpolate_from_desired_state",
    "allow_integration_in_goal_trajectories", "set_last_command_interface_value_as_state_on_activation",
    "action_monitor_rate", "interpolation_method", "positions_upsampling",
    "allow_nonzero_velocity_at_trajectory_end", "cmd_timeout", "gains", "constraints",
}
JTC_GAIN_KEYS = {
    "p", "i", "d", "ff_velocity_scale", "u_clamp_max", "u_clamp_min", "i_clamp_max", "i_clamp_min",
    "antiwindup_strategy", "tracking_time_constant", "error_deadband",
}
JTC_COMMAND_INTERFACES = {"position", "velocity", "acceleration", "effort"}
JTC_STATE_INTERFACES = {"position", "velocity", "acceleration"}
# ros2_control's controller_manager/src/controller_manager_parameters.yaml (commit 04be644):
# update_rate, an int; `<controller>.type` is how the controller manager loads a controller.
CM_KEYS = {"update_rate", "hardware_components_initial_state", "diagnostics"}


def rel(a, b):
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


def config(robot, kind, dt=0.002, horizon=1.0, hold="setpoint", limits=LIMITS):
    c = {
        "robot": robot,
        "scenario": {"horizon": horizon, "dt": dt, "start": "trajectory", "integrator": "rk4"},
        "controller": {"kind": kind, "per_joint": True, "sample_period": dt, "hold": hold,
                       "torque_limit": limits},
        "pso": {"particles": 8, "iterations": 3},
    }
    if kind in ("pd", "position"):
        c["controller"][kind] = {"lower": [0.0, 0.0], "upper": [3000.0, 300.0]}
    return c


def gains_of(tuned):
    return list(tuned["gains"].values())


def mujoco_run(path, sim, dt, joints, limits=LIMITS, one_step=False):
    """The exported file in MuJoCo: RK4 at dt, ctrl = q_d (and q̇_d) each step; q per step, and
    the steps after which MuJoCo's qfrc_actuator (of the step's last evaluation) has a joint at
    its limit: the clamp was in play. `one_step`: each step starts from
    rise-pso's state at its start, so that a difference is the step's own, not one grown over
    the run (a chaotic closed loop grows a difference of rounding without bound)."""
    m = mujoco.MjModel.from_xml_path(str(path))
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_RK4)
    m.opt.timestep = dt
    m.opt.disableflags |= (int(mujoco.mjtDisableBit.mjDSBL_LIMIT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
                           | int(mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS))
    d = mujoco.MjData(m)
    qadr = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in joints]
    vadr = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in joints]
    ctrl = []  # (actuator, joint index, velocity?)
    for a in range(m.nu):
        jid = m.actuator_trnid[a, 0]
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, jid)
        ctrl.append((a, joints.index(name), mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a).endswith("_kd")))
    d.qpos[qadr] = sim["q"][0]
    d.qvel[vadr] = sim["qdot"][0]
    q = [d.qpos[qadr].copy()]
    clamped = 0
    for k in range(len(sim["t"]) - 1):
        if one_step:
            d.qpos[qadr] = sim["q"][k]
            d.qvel[vadr] = sim["qdot"][k]
        for a, j, vel in ctrl:
            d.ctrl[a] = sim["qdot_des"][k][j] if vel else sim["q_des"][k][j]
        mujoco.mj_step(m, d)
        q.append(d.qpos[qadr].copy())
        clamped += int(np.any(np.isclose(np.abs(d.qfrc_actuator[vadr]), limits, rtol=0, atol=1e-9)))
    return np.array(q), clamped


@pytest.mark.parametrize("kind", ["position", "pd"])
@pytest.mark.parametrize("robot", ["mjcf", "urdf"])
def test_the_exported_mjcf_runs_the_law_in_mujoco(tmp_path, kind, robot):
    source = {"mjcf": str(PANDA_MJCF)} if robot == "mjcf" else {"urdf": str(PANDA_URDF), "tip": "panda_hand", "armature": 0.1}
    cfg = config(source, kind)
    tuned = rise_pso.tune(config=cfg, backend="cpu", seed=3)
    text = rise_pso.export(tuned, format="mjcf")
    path = tmp_path / "exported.xml"
    path.write_text(text)
    sim = rise_pso.Evaluator(config=cfg, backend="cpu").simulate(gains_of(tuned))
    joints = [j["name"] for j in tuned["robot"]["joints"]]
    q, clamped = mujoco_run(path, sim, 0.002, joints)
    e = rel(q, np.asarray(sim["q"]))
    print(f"{kind} exported into the {robot} Panda: MuJoCo RK4 q against rise-pso's {e:.2e}; "
          f"{clamped} of {len(q) - 1} steps with a joint's actuator force at its limit")
    assert e <= TOL, f"{kind}, {robot}: {e:.2e}"
    assert clamped > 0, "no force limit was active: the limits are not checked"
    q1, _ = mujoco_run(path, sim, 0.002, joints, one_step=True)
    assert rel(q1, np.asarray(sim["q"])) <= 1e-13, "one step from rise-pso's state"


def test_the_mjcf_keeps_the_rest_of_the_file(tmp_path):
    tuned = rise_pso.tune(config=config({"mjcf": str(PANDA_MJCF)}, "position", horizon=0.2), backend="cpu")
    text = rise_pso.export(tuned, format="mjcf")
    original = PANDA_MJCF.read_text()
    # Everything before <actuator> is the file's, byte for byte, after the export's comment.
    body = text.split("\n", 1)[1]
    cut = original.index("<actuator>")
    assert body[:cut] == original[:cut]
    assert body[body.index("</actuator>"):] == original[original.index("</actuator>"):]
    # Menagerie writes <general>: the export keeps that form (and each actuator's name and class).
    m = mujoco.MjModel.from_xml_path(str(_write(tmp_path, text)))
    g = tuned["gains"]
    for j in range(7):
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"actuator{j + 1}")
        assert a >= 0
        assert m.actuator_gainprm[a, 0] == g[f"kp_{j + 1}"]
        assert m.actuator_biasprm[a, 1] == -g[f"kp_{j + 1}"]
        assert m.actuator_biasprm[a, 2] == -g[f"kv_{j + 1}"]
        assert list(m.actuator_forcerange[a]) == [-LIMITS[j], LIMITS[j]]
    assert "<general" in text.split("<actuator>")[1]


def _write(tmp_path, text):
    p = tmp_path / "x.xml"
    p.write_text(text)
    return p


def test_ros2_control_file_against_its_parameter_definition():
    cfg = config({"urdf": str(PANDA_URDF), "tip": "panda_hand"}, "pd", hold="torque", horizon=0.3)
    tuned = rise_pso.tune(config=cfg, backend="cpu", seed=5)
    text = rise_pso.export(tuned, format="ros2-control")
    assert "ros2_controllers 6.9.0" in text.splitlines()[1]
    doc = yaml.safe_load(text)
    assert set(doc) == {"controller_manager", "joint_trajectory_controller"}
    cm = doc["controller_manager"]["ros__parameters"]
    assert set(cm) - {"joint_trajectory_controller"} <= CM_KEYS
    assert cm["update_rate"] == 500 and isinstance(cm["update_rate"], int)
    assert cm["joint_trajectory_controller"]["type"] == "joint_trajectory_controller/JointTrajectoryController"
    p = doc["joint_trajectory_controller"]["ros__parameters"]
    assert set(p) <= JTC_KEYS, set(p) - JTC_KEYS
    assert set(p["command_interfaces"]) <= JTC_COMMAND_INTERFACES and p["command_interfaces"] == ["effort"]
    assert set(p["state_interfaces"]) <= JTC_STATE_INTERFACES
    joints = [j["name"] for j in tuned["robot"]["joints"]]
    assert p["joints"] == joints and set(p["gains"]) == set(joints)
    for k, j in enumerate(joints):
        g = p["gains"][j]
        assert set(g) <= JTC_GAIN_KEYS, set(g) - JTC_GAIN_KEYS
        assert all(isinstance(v, float) for v in g.values()), g
        assert g["p"] == tuned["gains"][f"kp_{k + 1}"] and g["d"] == tuned["gains"][f"kd_{k + 1}"]
        assert g["i"] == 0.0 and g["ff_velocity_scale"] == 0.0
        assert (g["u_clamp_min"], g["u_clamp_max"]) == (-LIMITS[k], LIMITS[k])


def test_refusals(tmp_path):
    with pytest.raises(ValueError, match="not a tune result"):
        rise_pso.export({"gains": {}}, format="c")
    with pytest.raises(ValueError, match="unknown export format"):
        rise_pso.export({"gains": {}}, format="urdf")
    rise = rise_pso.tune(config=config({"urdf": str(PANDA_URDF), "tip": "panda_hand"}, "rise", hold="torque", horizon=0.2),
                         backend="cpu")
    for fmt, what in [("ros2-control", "export it as c"), ("mjcf", "export it as c")]:
        with pytest.raises(ValueError, match=what):
            rise_pso.export(rise, format=fmt)
    held = rise_pso.tune(config=config({"mjcf": str(PANDA_MJCF)}, "pd", horizon=0.2), backend="cpu")
    with pytest.raises(ValueError, match="held the setpoint"):
        rise_pso.export(held, format="c")
    # An MJCF whose actuator names a joint it does not have.
    bad = tmp_path / "bad.xml"
    bad.write_text(PANDA_MJCF.read_text().replace('joint="joint7"', 'joint="joint8"'))
    with pytest.raises(ValueError, match="joint8"):
        rise_pso.export(held, format="mjcf", mjcf=bad)


def test_a_studys_folder_exports_its_best_run(tmp_path):
    """A path to a study's folder exports its best finished run: the law of the lone tune of
    that run's seed (the first line, the provenance, names the input)."""
    cfg = config({"urdf": str(PANDA_URDF), "tip": "panda_hand"}, "pd", hold="torque", horizon=0.2)
    out = tmp_path / "study"
    s = rise_pso.study(config=cfg, runs=3, out=str(out), seed=21, backend="cpu")
    best = min(s["results"], key=lambda r: (r["best_cost"], r["run"]))
    lone = rise_pso.tune(config=cfg, seed=best["seed"], backend="cpu")
    for fmt in ["c", "ros2-control"]:
        from_study = rise_pso.export(out, format=fmt)
        assert from_study.splitlines()[1:] == rise_pso.export(lone, format=fmt).splitlines()[1:]
        assert f"run {best['run']} (seed {best['seed']})" in from_study.splitlines()[0]
    with pytest.raises(ValueError, match="study's summary"):
        rise_pso.export(out / "summary.json", format="c")


def test_cli_refuses_in_one_line_and_writes_nothing(tmp_path):
    exe = os.environ.get("RISE_PSO_BIN", "rise-pso")
    tuned = rise_pso.tune(config=config({"mjcf": str(PANDA_MJCF)}, "position", hold="torque", horizon=0.2),
                          backend="cpu")
    f = tmp_path / "tuned.json"
    f.write_text(json.dumps(tuned))
    cases = [
        ([str(tmp_path / "missing.json"), "--format", "c"], "cannot read"),
        ([str(_write(tmp_path, "{\"seed\": 1}")), "--format", "c"], "not a tune result"),
        ([str(f), "--format", "ros2-control", "--out", str(tmp_path / "a.yaml")], None),
        ([str(f), "--format", "ros2-control", "--out", str(tmp_path / "a.yaml")], "exists"),
    ]
    for args, err in cases:
        r = subprocess.run([exe, "export", *args], capture_output=True, text=True)
        if err is None:
            assert r.returncode == 0, r.stderr
            continue
        assert r.returncode != 0 and err in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.yaml", "tuned.json", "x.xml"]


def test_simulate_returns_what_the_controller_measured():
    """With sensor noise, simulate's q_meas is q at the last sample plus that sample's noise:
    the CLI's CSV columns, the same numbers."""
    cfg = {"scenario": {"horizon": 0.02, "noise": {"q": [1e-3] * 3, "qdot": [1e-2] * 3}},
           "controller": {"kind": "pd", "sample_period": 0.002}}
    r = rise_pso.Evaluator(config=cfg, backend="cpu").simulate([100.0, 10.0])
    q, qm = np.asarray(r["q"]), np.asarray(r["q_meas"])
    assert qm.shape == q.shape
    k = np.arange(len(q)) // 2 * 2   # the sample each row's law saw (2 steps per sample)
    noise = qm - q[k]
    assert 1e-5 < np.std(noise) < 1e-2, "the noise is there, of its size"
    assert np.all(noise[1::2] == noise[0:-1:2]), "held between samples"
    quiet = rise_pso.Evaluator(config={"scenario": {"horizon": 0.02}}, backend="cpu").simulate([10.0, 1.0, 5.0])
    assert "q_meas" not in quiet
