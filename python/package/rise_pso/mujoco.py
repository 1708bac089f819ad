"""Tuned gains run inside MuJoCo: what the user's simulator shows, beside rise-pso's prediction.

`rollout(tuned)` takes what `tune` returns (or its JSON file), loads the robot's file in MuJoCo
(PyPI `mujoco`), and runs the tuned controller on the same task with MuJoCo's own integrator and
timestep:

- the `position` law as MuJoCo's own position actuators: the tuned kp and kv written into the
  file's actuators on the chain's joints (gainprm, biasprm), ctrl = q_d(t_k) before each step;
- every other law (RISE, PD, SMC, SMC-sat) as a controller sampled once per MuJoCo step: its
  torque, from the measured q and qdot, clamped to the limits, applied through qfrc_applied and
  held over the step (the file's actuators on those joints are zeroed), with the law's own
  state (RISE's integral) updated once per sample, as rise-pso's sampled loop does.

The prediction is rise-pso's own run of the same gains on the same task, with its sample period
and step set to MuJoCo's timestep and its integrator to MuJoCo's (`implicit` is run as
`implicitfast`, and said in `notes`); the position law holds the setpoint over the step
(`hold = "setpoint"`), the others their torque. Without constraints (joint limits, contacts,
frictionloss) the two trajectories agree to rounding; `notes` says what MuJoCo has that the
prediction does not.
"""

import copy
import json
import math
import os
from typing import Any, Dict, List, Optional, Union

import numpy as np

__all__ = ["rollout"]

_INTEGRATORS = {"Euler": "euler", "RK4": "rk4", "implicitfast": "implicitfast", "implicit": "implicitfast"}
_GAINS = {
    "rise": ["ks", "beta1", "alpha2", "alpha1"],
    "pd": ["kp", "kd"],
    "smc": ["lambda", "k", "eta"],
    "smc-sat": ["lambda", "k", "eta", "phi"],
    "position": ["kp", "kv"],
}


def _load_tuned(tuned: Union[Dict[str, Any], str, "os.PathLike[str]"]) -> Dict[str, Any]:
    if isinstance(tuned, dict):
        return tuned
    try:
        with open(os.fspath(tuned)) as f:
            d = json.load(f)
    except (OSError, ValueError) as e:
        raise ValueError(f"rollout: cannot read a tune result from {tuned}: {e}") from None
    if not isinstance(d, dict):
        raise ValueError(f"rollout: {tuned} is not a tune result (a JSON object)")
    return d


def _gains(tuned: Dict[str, Any], kind: str, n: int, alpha1: float) -> Dict[str, np.ndarray]:
    """The law's gains per joint, by name (a shared gain repeated on every joint)."""
    given = tuned["gains"]
    out = {}
    for name in _GAINS[kind]:
        if name in given:
            out[name] = np.full(n, float(given[name]))
        elif f"{name}_1" in given:
            out[name] = np.array([float(given[f"{name}_{j + 1}"]) for j in range(n)])
        elif name == "alpha1":
            out[name] = np.full(n, float(alpha1))
        elif name == "phi":
            raise ValueError("rollout: smc-sat gains without phi")
        else:
            raise ValueError(f"rollout: the tune result has no gain {name!r} for a {kind} law")
    return out


class _Law:
    """The sampled law of rise-pso's loop (sim/step.rs: `sample`), in numpy."""

    def __init__(self, kind, g, limit, anti_windup, ts, q0m, qdot0m, r0):
        self.kind, self.g, self.limit, self.anti_windup, self.ts = kind, g, limit, anti_windup, ts
        self.nu = np.zeros(len(limit))
        if kind == "rise":
            qd, qd_dot = r0
            self.e2_0 = (qd_dot - qdot0m) + g["alpha1"] * (qd - q0m)

    def __call__(self, q, qdot, qd, qd_dot):
        g = self.g
        e1, e1_dot = qd - q, qd_dot - qdot
        rate = np.zeros_like(q)
        if self.kind == "rise":
            e2 = e1_dot + g["alpha1"] * e1
            ks1 = g["ks"] + 1.0
            tau = ks1 * (e2 - self.e2_0) + self.nu
            rate = ks1 * g["alpha2"] * e2 + g["beta1"] * np.sign(e2)
        elif self.kind == "pd":
            tau = g["kp"] * e1 + g["kd"] * e1_dot
        elif self.kind == "position":
            tau = g["kp"] * e1 - g["kv"] * qdot
        else:
            s = e1_dot + g["lambda"] * e1
            if self.kind == "smc":
                tau = g["k"] * s + g["eta"] * np.sign(s)
            else:
                tau = g["k"] * s + g["eta"] * np.clip(s * (1.0 / g["phi"]), -1.0, 1.0)
        if self.anti_windup:
            rate = np.where((np.abs(tau) > self.limit) & (tau * rate > 0.0), 0.0, rate)
        tau = np.clip(tau, -self.limit, self.limit)
        if self.kind == "rise":
            self.nu = self.nu + self.ts * rate
        return tau


def _model(tuned, model):
    import mujoco

    if isinstance(model, mujoco.MjModel):
        return copy.deepcopy(model), "the MjModel given"
    robot = tuned.get("robot") or {}
    path = model if model is not None else (robot.get("mjcf") or robot.get("urdf"))
    if path is None:
        raise ValueError(
            "rollout: the tune result's robot is the paper's arm, which has no model file MuJoCo can load; "
            "tune a robot from a URDF or MJCF file, or pass model="
        )
    try:
        return mujoco.MjModel.from_xml_path(os.fspath(path)), os.fspath(path)
    except Exception as e:  # MuJoCo's own errors are ValueError or its FatalError
        raise ValueError(f"rollout: MuJoCo cannot load {path}: {str(e).splitlines()[0]}") from None


def _metrics(t, e1, tau, horizon) -> Dict[str, Any]:
    """rise-pso's metrics (model/cost.rs) of a trajectory: samples 1..S of ||e1||, and the
    torque received over steps 0..S-1; per joint the same of each column."""
    norm = np.linalg.norm(e1[1:], axis=1)
    torque = tau[:-1]
    d = np.abs(np.diff(torque, axis=0))
    per_joint = {
        "mrse": np.mean(np.abs(e1[1:]), axis=0).tolist(),
        "max_e": np.max(np.abs(e1[1:]), axis=0).tolist(),
        "rms_tau": np.sqrt(np.mean(torque ** 2, axis=0)).tolist(),
        "peak_tau": np.max(np.abs(torque), axis=0).tolist(),
        "tv_tau": (np.sum(d, axis=0) / horizon).tolist(),
    }
    return {
        "mrse": float(np.mean(norm)),
        "rms_tau": float(np.sqrt(np.sum(torque ** 2) / len(torque))),
        "peak_tau": float(np.max(np.abs(torque))),
        "tv_tau": float(np.sum(d) / horizon),
        "max_e": float(np.max(norm)),
        "per_joint": per_joint,
    }


def rollout(
    tuned: Union[Dict[str, Any], str, "os.PathLike[str]"],
    model: Any = None,
    horizon: Optional[float] = None,
) -> Dict[str, Any]:
    """Runs the tuned controller of `tuned` (what `tune` returns, or its JSON file) inside MuJoCo
    on the task it was tuned for, and returns MuJoCo's metrics beside rise-pso's prediction.

    model: None (the robot file the tune read), a path to an MJCF or URDF file, or a
    `mujoco.MjModel` (its `opt` as set: integrator, timestep, disabled constraints).
    horizon: T [s] (None: the tune's); a whole number of MuJoCo timesteps.

    Returns a dict: "mujoco" and "rise_pso" (mrse, rms_tau, peak_tau, tv_tau, max_e, and
    "per_joint" lists), "integrator" (MuJoCo's, and the one rise-pso ran), "timestep", "joints",
    "t", "q_des", "q_mujoco", "q_rise_pso", "tau_mujoco", "tau_rise_pso" (arrays of S+1 rows),
    "max_q_difference" (max |q_mujoco - q_rise_pso|) and "notes".
    """
    import mujoco

    import rise_pso

    tuned = _load_tuned(tuned)
    for key in ("settings", "gains", "robot", "controller"):
        if key not in tuned:
            raise ValueError(f"rollout: not a tune result (no {key!r})")
    m, source = _model(tuned, model)
    settings = json.loads(json.dumps(tuned["settings"]))
    scenario = settings.setdefault("scenario", {})
    controller = settings.setdefault("controller", {})
    kind = tuned["controller"]
    notes: List[str] = []
    if scenario.get("noise") is not None:
        raise ValueError("rollout: the tune's scenario has sensor noise; a rollout runs the noise-free task")
    if settings.pop("uncertainty", None) is not None:
        notes.append("the nominal plant only: the tune's uncertainty set is not rolled out")
    written = mujoco.mjtIntegrator(m.opt.integrator).name.replace("mjINT_", "")
    mj_name = {"EULER": "Euler", "RK4": "RK4", "IMPLICIT": "implicit", "IMPLICITFAST": "implicitfast"}[written]
    integrator = _INTEGRATORS[mj_name]
    if mj_name == "implicit":
        notes.append("MuJoCo's implicit is predicted with implicitfast (no Coriolis derivatives)")
    h = float(m.opt.timestep)
    T = float(horizon if horizon is not None else scenario.get("horizon", 10.0))
    steps = round(T / h)
    if steps < 1 or abs(steps * h - T) > 1e-9 * T:
        raise ValueError(f"rollout: the horizon {T} is not a whole number of MuJoCo timesteps {h}")
    scenario.update(horizon=T, dt=h, integrator=integrator)
    controller["sample_period"] = h
    controller["hold"] = "setpoint" if kind == "position" else "torque"
    names = [j["name"] for j in tuned["robot"]["joints"]]
    n = len(names)
    ev = rise_pso.Evaluator(config=settings, backend="cpu")
    values = np.array([float(v) for v in tuned["gains"].values()])
    rec = ev.simulate(values)
    limit = np.array([j.get("torque_limit") or math.inf for j in tuned["robot"]["joints"]], dtype=float)
    if controller.get("torque_limit") == []:
        limit[:] = math.inf
    g = _gains(tuned, kind, n, float(controller.get("alpha1", tuned.get("alpha1", 5.0))))

    dof, qadr = [], []
    for name in names:
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ValueError(f"rollout: MuJoCo's model of {source} has no joint {name!r}")
        dof.append(int(m.jnt_dofadr[jid]))
        qadr.append(int(m.jnt_qposadr[jid]))
    acts = [None] * n
    for i in range(m.nu):
        if m.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT:
            jid = int(m.actuator_trnid[i, 0])
            for k, name in enumerate(names):
                if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, jid) == name and acts[k] is None:
                    acts[k] = i
    gear = np.array([float(m.actuator_gear[a, 0]) if a is not None else 1.0 for a in acts])
    if kind == "position":
        if any(a is None for a in acts):
            raise ValueError(f"rollout: a position law needs an actuator on every joint of {source}")
        # In the actuator's length g q: force = kp/g² (ctrl - g q) - kv/g² (g qdot), and the
        # joint receives g force = kp (ctrl/g - q) - kv qdot; ctrl = g q_d.
        for k, a in enumerate(acts):
            m.actuator_dyntype[a] = mujoco.mjtDyn.mjDYN_NONE
            m.actuator_gaintype[a] = mujoco.mjtGain.mjGAIN_FIXED
            m.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_AFFINE
            m.actuator_gainprm[a, :] = 0.0
            m.actuator_biasprm[a, :] = 0.0
            m.actuator_gainprm[a, 0] = g["kp"][k] / gear[k] ** 2
            m.actuator_biasprm[a, 1] = -g["kp"][k] / gear[k] ** 2
            m.actuator_biasprm[a, 2] = -g["kv"][k] / gear[k] ** 2
    else:
        # A motor torque through qfrc_applied: the file's actuators on the chain apply nothing.
        for a in acts:
            if a is not None:
                m.actuator_gainprm[a, :] = 0.0
                m.actuator_biasprm[a, :] = 0.0
    d = mujoco.MjData(m)
    d.qpos[qadr] = rec["q"][0]
    d.qvel[dof] = rec["qdot"][0]
    mujoco.mj_forward(m, d)
    q_des, qdot_des = rec["q_des"], rec["qdot_des"]
    law = None
    if kind != "position":
        law = _Law(kind, g, limit, bool(controller.get("anti_windup", False)), h,
                   d.qpos[qadr].copy(), d.qvel[dof].copy(), (q_des[0], qdot_des[0]))
    q_mj = np.empty((steps + 1, n))
    tau_mj = np.zeros((steps + 1, n))
    q_mj[0] = d.qpos[qadr]
    for k in range(steps):
        q, qdot = d.qpos[qadr].copy(), d.qvel[dof].copy()
        if kind == "position":
            for j, a in enumerate(acts):
                d.ctrl[a] = gear[j] * q_des[k][j]
            tau = np.clip(g["kp"] * (q_des[k] - q) - g["kv"] * qdot, -limit, limit)
        else:
            tau = law(q, qdot, q_des[k], qdot_des[k])
            d.qfrc_applied[dof] = tau
        tau_mj[k] = tau
        mujoco.mj_step(m, d)
        q_mj[k + 1] = d.qpos[qadr]
        if not np.all(np.isfinite(d.qpos)):
            raise ValueError(f"rollout: MuJoCo's state is not finite at t = {(k + 1) * h} s (the gains diverge in MuJoCo)")
    t = rec["t"]
    e_mj = q_des - q_mj
    if np.any(m.jnt_limited[[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, x) for x in names]]) and not (
        m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_LIMIT
    ):
        notes.append("MuJoCo enforces the joints' limits as constraints; rise-pso has none")
    if np.any(m.dof_frictionloss[dof] > 0):
        notes.append("MuJoCo's frictionloss is a constraint; rise-pso's prediction has f sgn(qdot)")
    if kind == "position" and integrator == "rk4":
        notes.append("under RK4 rise-pso records the stages' mean torque, MuJoCo's column is the torque at each step's start")
    return {
        "mujoco": _metrics(t, e_mj, tau_mj, T),
        "rise_pso": {**{k: float(rec[k]) for k in ("mrse", "rms_tau", "peak_tau", "tv_tau", "max_e")},
                     "per_joint": _metrics(t, rec["e1"], rec["tau"], T)["per_joint"]},
        "integrator": {"mujoco": mj_name, "rise_pso": integrator},
        "timestep": h,
        "joints": names,
        "t": t,
        "q_des": q_des,
        "q_mujoco": q_mj,
        "q_rise_pso": rec["q"],
        "tau_mujoco": tau_mj,
        "tau_rise_pso": rec["tau"],
        "max_q_difference": float(np.max(np.abs(q_mj - rec["q"]))),
        "notes": notes,
    }
