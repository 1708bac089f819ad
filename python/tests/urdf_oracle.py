"""An independent oracle for robots read from URDF files, built on Pinocchio (pin 4.1).

Imported by test_urdf_pinocchio.py; not a test file itself. It computes with Pinocchio's
algorithms (CRBA, RNEA, ABA) what the rise-pso CLI computes with its own articulated-body
code, and re-implements the CLI's closed loop (src/sim/step.rs, src/sim/group/,
src/model/rise.rs, src/model/controller.rs) step for step in numpy, so that the two can be
compared to rounding:

- `load` reads a URDF into a Pinocchio model of the serial chain from the root link to a tip
  link: moving joints off that chain are locked at q = 0 (their links lumped into the parent),
  the base is fixed at the root link's origin, gravity is (0, 0, -g), an armature (rotor
  inertia) is added per joint, and a payload (a point mass) sits at the tip link's origin;
- `dynamics` gives M(q) + diag(armature), h(q, qdot) = C(q, qdot) qdot + g(q), and the
  forward dynamics with the URDF's viscous damping and Coulomb friction;
- `closed_loop` integrates the closed loop with classic RK4 and returns the CLI's metrics.

Joint angles are plain numbers per joint here; a continuous (unbounded) joint, which
Pinocchio represents by (cos q, sin q), is converted by `configuration`.
"""

from __future__ import annotations

import importlib.metadata
import math
import pathlib

import numpy as np
import pinocchio as pin


def example_robot_data_dir() -> pathlib.Path:
    """The `robots` folder of the installed example-robot-data wheel (it has no Python module:
    its files sit under cmeel.prefix/share)."""
    dist = importlib.metadata.distribution("example-robot-data")
    d = pathlib.Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))
    if not d.is_dir():
        raise FileNotFoundError(f"example-robot-data's robots folder is not at {d}")
    return d


# --------------------------------------------------------------------------------------------
# The model


def _chain_joints(model: pin.Model, tip: str | None) -> tuple[list[int], str]:
    """The moving joints (ids) from the root to `tip`, and the tip link's name. Without a tip
    the moving joints must form one chain; the tip is then the child link of the last one."""
    if tip is not None:
        if not model.existFrame(tip, pin.BODY):
            links = [f.name for f in model.frames if f.type == pin.BODY]
            raise ValueError(f"no link '{tip}' in the URDF (links: {links})")
        frame = model.frames[model.getFrameId(tip, pin.BODY)]
        chain = []
        j = frame.parentJoint
        while j != 0:
            chain.append(j)
            j = model.parents[j]
        return chain[::-1], tip
    n = model.njoints - 1
    for j in range(2, n + 1):
        if model.parents[j] != j - 1:
            raise ValueError(
                f"the moving joints do not form one chain ('{model.names[j]}' hangs off "
                f"'{model.names[model.parents[j]]}'): give a tip link"
            )
    if n == 0:
        raise ValueError("the URDF has no moving joint")
    # The body frame of the last joint's child link.
    for f in model.frames:
        if f.type == pin.BODY and f.parentJoint == n and f.parentFrame == model.getFrameId(
            model.names[n], pin.JOINT
        ):
            return list(range(1, n + 1)), f.name
    raise ValueError(f"no child link found for joint '{model.names[n]}'")


def configuration(model: pin.Model, q) -> np.ndarray:
    """Pinocchio's configuration vector of the joint angles (or displacements) `q`: q_j as is
    for a joint with one coordinate, (cos q_j, sin q_j) for a continuous joint."""
    out = np.empty(model.nq)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        v = q[jm.idx_v]
        if jm.nq == 1:
            out[jm.idx_q] = v
        elif jm.nq == 2 and jm.nv == 1:
            out[jm.idx_q] = math.cos(v)
            out[jm.idx_q + 1] = math.sin(v)
        else:
            raise ValueError(f"joint '{model.names[j]}' is not a one-degree-of-freedom joint")
    return out


def _configuration_map(model: pin.Model):
    """`configuration` of `model` as a function of q alone, with its index arrays found once."""
    simple_v, simple_q, cont_v, cont_q = [], [], [], []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nq == 1:
            simple_v.append(jm.idx_v)
            simple_q.append(jm.idx_q)
        elif jm.nq == 2 and jm.nv == 1:
            cont_v.append(jm.idx_v)
            cont_q.append(jm.idx_q)
        else:
            raise ValueError(f"joint '{model.names[j]}' is not a one-degree-of-freedom joint")
    if not cont_v and simple_v == simple_q == list(range(model.nv)):
        return lambda q: q
    simple_v, simple_q, cont_v, cont_q = map(np.array, (simple_v, simple_q, cont_v, cont_q))
    nq = model.nq

    def to_configuration(q):
        out = np.empty(nq)
        if len(simple_v):
            out[simple_q] = q[simple_v]
        if len(cont_v):
            out[cont_q] = np.cos(q[cont_v])
            out[cont_q + 1] = np.sin(q[cont_v])
        return out

    return to_configuration


def _as_vector(x, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"{name}: expected one number or {n}, got {a.shape}")
    return a.copy()


def load(urdf, tip=None, gravity=9.81, armature=0.0, payload=0.0, friction=True):
    """A Pinocchio model of `urdf`'s serial chain from its root link to `tip`, and the
    joints' viscous damping b and Coulomb friction f (the URDF's <dynamics damping friction>;
    zeros when `friction` is False). Returns (model, b, f).

    Moving joints off the chain (e.g. the Panda's fingers) are locked at q = 0 by
    pinocchio.buildReducedModel, which appends their links' inertia to the parent. The base
    is fixed at the root link's origin; model.gravity's linear part is (0, 0, -gravity);
    model.armature = `armature` (one number for every joint, or a list); `payload` [kg] is a
    point mass at the origin of the tip link's frame, added to the inertia of that frame's
    parent joint.
    """
    full = pin.buildModelFromUrdf(str(urdf))
    chain, tip_name = _chain_joints(full, tip)
    on_chain = set(chain)
    lock = [j for j in range(1, full.njoints) if j not in on_chain]
    if lock:
        model = pin.buildReducedModel(full, lock, configuration(full, np.zeros(full.nv)))
    else:
        model = full
    for j in range(1, model.njoints):
        if model.joints[j].nv != 1:
            raise ValueError(f"joint '{model.names[j]}' is not a one-degree-of-freedom joint")
    n = model.nv
    # Damping and friction by name from the full model (buildReducedModel keeps them too; the
    # tests check that both agree).
    b = np.zeros(n)
    f = np.zeros(n)
    if friction:
        for j in range(1, model.njoints):
            jf = full.getJointId(model.names[j])
            b[model.joints[j].idx_v] = full.damping[full.joints[jf].idx_v]
            f[model.joints[j].idx_v] = full.friction[full.joints[jf].idx_v]
    model.gravity = pin.Motion(np.array([0.0, 0.0, -float(gravity)]), np.zeros(3))
    model.armature = _as_vector(armature, n, "armature")
    if payload != 0.0:
        frame = model.frames[model.getFrameId(tip_name, pin.BODY)]
        point = pin.Inertia(float(payload), np.zeros(3), np.zeros((3, 3)))
        j = frame.parentJoint
        model.inertias[j] = model.inertias[j] + frame.placement.act(point)
    return model, b, f


def joint_names(model: pin.Model) -> list[str]:
    """The moving joints' names, root first (the order of q)."""
    return [model.names[j] for j in range(1, model.njoints)]


def joint_limits(model: pin.Model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, effort) per joint from the URDF's <limit>; ±inf for a continuous joint's
    position."""
    n = model.nv
    lo = np.full(n, -np.inf)
    hi = np.full(n, np.inf)
    effort = np.empty(n)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nq == 1:
            lo[jm.idx_v] = model.lowerPositionLimit[jm.idx_q]
            hi[jm.idx_v] = model.upperPositionLimit[jm.idx_q]
        effort[jm.idx_v] = model.effortLimit[jm.idx_v]
    return lo, hi, effort


# --------------------------------------------------------------------------------------------
# What pin 4.1 does with model.armature: found once, on a sample manipulator.

_ARMATURE_PROBE: dict | None = None


def armature_handling() -> dict:
    """Whether pinocchio.crba adds model.armature to the diagonal of M, and whether
    pinocchio.aba, rnea and nle use it (probed once on pinocchio's sample manipulator)."""
    global _ARMATURE_PROBE
    if _ARMATURE_PROBE is None:
        m = pin.buildSampleModelManipulator()
        m.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
        rng = np.random.default_rng(0)
        q = pin.randomConfiguration(m, -np.ones(m.nq), np.ones(m.nq))
        v = rng.uniform(-1, 1, m.nv)
        tau = rng.uniform(-1, 1, m.nv)
        a = 0.1 + 0.05 * np.arange(m.nv)
        m.armature = np.zeros(m.nv)
        d = m.createData()
        m0 = np.triu(pin.crba(m, d, q).copy())
        h0 = pin.nle(m, d, q, v).copy()
        m0 = m0 + np.triu(m0, 1).T
        m.armature = a
        d = m.createData()
        m1 = np.triu(pin.crba(m, d, q).copy())
        m1 = m1 + np.triu(m1, 1).T
        h1 = pin.nle(m, d, q, v).copy()
        qdd = pin.aba(m, d, q, v, tau).copy()
        want = np.linalg.solve(m0 + np.diag(a), tau - h0)
        r = pin.rnea(m, d, q, v, qdd).copy()
        scale = np.linalg.norm(m0)
        _ARMATURE_PROBE = {
            "crba_adds_armature": bool(np.linalg.norm(m1 - m0 - np.diag(a)) <= 1e-12 * scale),
            "crba_ignores_armature": bool(np.linalg.norm(m1 - m0) <= 1e-12 * scale),
            "aba_uses_armature": bool(np.linalg.norm(qdd - want) <= 1e-10 * np.linalg.norm(want)),
            "rnea_uses_armature": bool(np.linalg.norm(r - tau) <= 1e-10 * max(np.linalg.norm(tau), 1)),
            "nle_ignores_armature": bool(np.linalg.norm(h1 - h0) <= 1e-14 * max(np.linalg.norm(h0), 1)),
        }
        if not (_ARMATURE_PROBE["crba_adds_armature"] or _ARMATURE_PROBE["crba_ignores_armature"]):
            raise RuntimeError("pinocchio.crba does something unexpected with model.armature")
    return _ARMATURE_PROBE


# --------------------------------------------------------------------------------------------
# Dynamics


def sgn(x):
    """sgn with sgn(0) = 0 and sgn(NaN) = 0 (src/model/real/mod.rs)."""
    x = np.asarray(x, dtype=float)
    return np.where(x > 0.0, 1.0, np.where(x < 0.0, -1.0, 0.0))


def mass_matrix(model: pin.Model, data: pin.Data, qp: np.ndarray) -> np.ndarray:
    """M(q) + diag(armature) from CRBA (its upper triangle, symmetrized), whether or not
    pinocchio.crba adds the armature itself."""
    m = np.triu(pin.crba(model, data, qp).copy())
    m = m + np.triu(m, 1).T
    if not armature_handling()["crba_adds_armature"]:
        m = m + np.diag(model.armature)
    return m


def dynamics(model: pin.Model, q, qdot, tau, b, f, data: pin.Data | None = None) -> dict:
    """At joint angles q, velocities qdot and applied torques tau:
    - mass_matrix: the matrix multiplying qddot, M(q) + diag(armature);
    - bias: h(q, qdot) = C(q, qdot) qdot + g(q) (pinocchio.nle: no damping, friction or
      armature);
    - qddot: pinocchio.aba at tau - b qdot - f sgn(qdot) (sgn(0) = 0).
    """
    data = data or model.createData()
    q = np.asarray(q, dtype=float)
    qdot = np.asarray(qdot, dtype=float)
    tau = np.asarray(tau, dtype=float)
    qp = configuration(model, q)
    mm = mass_matrix(model, data, qp)
    h = pin.nle(model, data, qp, qdot).copy()
    rhs = tau - b * qdot - f * sgn(qdot)
    if armature_handling()["aba_uses_armature"]:
        qdd = pin.aba(model, data, qp, qdot, rhs).copy()
    else:
        qdd = np.linalg.solve(mm, rhs - h)
    return {"mass_matrix": mm, "bias": h, "qddot": qdd}


# --------------------------------------------------------------------------------------------
# The closed loop (continuous control), as src/sim/group/body.rs's run_body integrates it

KINDS = ("rise", "pd", "smc", "smc-sat", "position")


def _sines(spec, n, offset=True):
    amp = _as_vector(spec["amplitude"], n, "amplitude")
    freq = _as_vector(spec["frequency"], n, "frequency")
    phase = _as_vector(spec["phase"], n, "phase")
    off = _as_vector(spec.get("offset", 0.0), n, "offset") if offset else np.zeros(n)
    return amp, freq, phase, off


def reference(task: dict, n: int):
    """t -> (q_d, qd_dot, tau_d) of the task (src/sim/mod.rs reference_at): q_d,j = offset_j +
    amplitude_j sin(frequency_j t + phase_j), or a spline through desired["samples"];
    tau_d,j = amplitude_j sin(frequency_j t + phase_j) (zero without a disturbance)."""
    dist = task.get("disturbance")
    if dist is not None:
        damp, dfreq, dphase, _ = _sines(dist, n, offset=False)
    samples = task["desired"].get("samples")
    if samples is not None:
        # Sampled angles (desired = {"samples": (t, q of shape (S, n))}): scipy's C2
        # not-a-knot cubic spline through them, as a CSV file `t,q1..qN` is read.
        from scipy.interpolate import CubicSpline

        ts, qs = samples
        spline = CubicSpline(np.asarray(ts, dtype=float), np.asarray(qs, dtype=float), bc_type="not-a-knot")
        velocity = spline.derivative()
    else:
        amp, freq, phase, off = _sines(task["desired"], n)

    def at(t: float):
        if samples is not None:
            qd, qd_dot = spline(t), velocity(t)
        else:
            arg = freq * t + phase
            qd = amp * np.sin(arg) + off
            qd_dot = amp * freq * np.cos(arg)
        tau_d = damp * np.sin(dfreq * t + dphase) if dist is not None else np.zeros(n)
        return qd, qd_dot, tau_d

    return at


def _clamp_abs(x, limit):
    y = np.where(x > limit, limit, x)
    return np.where(x < -limit, -limit, y)


def closed_loop(model: pin.Model, b, f, task: dict) -> dict:
    """The metrics (mrse, rms_tau, peak_tau, tv_tau, max_e) of one continuous-control closed
    loop on `model`, every one +inf for a diverged run.

    task: horizon T, dt, alpha1 (the a of alpha1 = a I, RISE only; default 5), gains (RISE:
    ks, beta1, alpha2 [, alpha1]; PD: kp, kd; SMC: lambda, k, eta; SMC-sat: lambda, k, eta,
    phi; with per_joint true, N values of each, gain by gain), kind (rise, pd, smc, smc-sat, position), torque_limit (None or one L per joint: the arm
    receives clamp(tau, -L, L)), anti_windup (conditional: nu_dot_j = 0 while |tau_j| > L_j
    and tau_j nu_dot_j > 0), desired {amplitude, frequency, phase, offset}, disturbance
    {amplitude, frequency, phase} or None, start (zero or trajectory), initial_offset
    {q, qdot} (optional), divergence_bound (default 1e6), setpoint_steps (optional: a
    setpoint held over that many steps, the law evaluated at every stage on q_d and qdot_d of
    the last sample while tau_d follows the stage's time: `hold = "setpoint"`).

    The plant: (M(q) + diag(a)) qdd + h(q, qdot) + b qdot + f sgn(qdot) + tau_d(t) = tau, qdd
    from pinocchio.aba. The law is evaluated at every RK4 stage; the metrics sample t_i = i dt,
    i = 1..N (N = T/dt), with the torque of step i the one the arm received over it: the
    stages' (limited) torques weighted as RK4 weighs the stages, (tau1 + 2 tau2 + 2 tau3 + tau4)/6.
    """
    n = model.nv
    data = model.createData()
    b = np.asarray(b, dtype=float)
    f = np.asarray(f, dtype=float)
    horizon = float(task["horizon"])
    dt = float(task["dt"])
    steps = int(round(horizon / dt))
    kind = task.get("kind", "rise")
    if kind not in KINDS:
        raise ValueError(f"unknown kind {kind}")
    g = [float(x) for x in task["gains"]]
    if task.get("per_joint"):
        # One value of each gain per joint, gain by gain: ks_1..ks_N, beta1_1..beta1_N, ...
        # (PD: kp_1..kp_N, kd_1..kd_N); every formula below is then per joint (numpy arrays).
        if len(g) % n != 0:
            raise ValueError(f"per-joint gains: {len(g)} values for {n} joints")
        g = [np.array(g[i * n:(i + 1) * n]) for i in range(len(g) // n)]
    # The gain set's four slots (ks, beta1, alpha2, alpha1) as src/model/controller.rs fills
    # them: a missing third is 0, a missing fourth takes the controller's alpha1 (RISE) or 1.0
    # (the stateless laws' phi slot).
    ks = g[0]
    beta1 = g[1]
    alpha2 = g[2] if len(g) > 2 else 0.0
    slot4 = g[3] if len(g) > 3 else None
    bound = float(task.get("divergence_bound", 1e6))
    limit = task.get("torque_limit")
    limit = None if limit is None or len(limit) == 0 else _as_vector(limit, n, "torque_limit")
    anti_windup = bool(task.get("anti_windup", False))
    if anti_windup and limit is None:
        raise ValueError("anti_windup needs a torque limit")
    ref = reference(task, n)

    use_aba = armature_handling()["aba_uses_armature"]
    to_configuration = _configuration_map(model)

    def qddot(q, qdot, tau):
        qp = to_configuration(q)
        # np.sign is sgn but at NaN, where the run is diverged either way.
        rhs = tau - b * qdot - f * np.sign(qdot)
        if use_aba:
            return pin.aba(model, data, qp, qdot, rhs).copy()
        return np.linalg.solve(mass_matrix(model, data, qp), rhs - pin.nle(model, data, qp, qdot))

    # The initial state.
    start = task.get("start", "zero")
    qd0, qd_dot0, _ = ref(0.0)
    if start == "zero":
        q0, qdot0 = np.zeros(n), np.zeros(n)
    elif start == "trajectory":
        q0, qdot0 = qd0.copy(), qd_dot0.copy()
    else:
        raise ValueError(f"unknown start {start}")
    off = task.get("initial_offset") or {}
    q0 = q0 + _as_vector(off.get("q", 0.0), n, "initial_offset.q")
    qdot0 = qdot0 + _as_vector(off.get("qdot", 0.0), n, "initial_offset.qdot")

    if kind == "rise":
        alpha1 = slot4 if slot4 is not None else float(task.get("alpha1", 5.0))
        ks1 = ks + 1.0
        e2_0 = (qd_dot0 - qdot0) + alpha1 * (qd0 - q0)

        def command(r, q, qdot, nu):
            qd, qd_dot, _ = r
            e1 = qd - q
            e2 = (qd_dot - qdot) + alpha1 * e1
            tau = ks1 * (e2 - e2_0) + nu
            rate = ks1 * alpha2 * e2 + beta1 * np.sign(e2)
            return tau, rate
    else:
        a, bb, c = ks, beta1, alpha2
        inv_phi = 1.0 / (slot4 if slot4 is not None else 1.0)
        zero = np.zeros(n)

        def command(r, q, qdot, nu):
            qd, qd_dot, _ = r
            e1 = qd - q
            e1_dot = qd_dot - qdot
            if kind == "pd":
                tau = a * e1 + bb * e1_dot
            elif kind == "position":
                # MuJoCo's <position kp kv>: the damping acts on qdot itself.
                tau = a * e1 - bb * qdot
            else:
                s = e1_dot + a * e1
                if kind == "smc":
                    tau = bb * s + c * np.sign(s)
                else:
                    tau = bb * s + c * _clamp_abs(s * inv_phi, 1.0)
            return tau, zero

    def applied(r, x):
        q, qdot, nu = x
        tau, rate = command(r, q, qdot, nu)
        if limit is not None:
            if anti_windup:
                hold = (np.abs(tau) > limit) & (tau * rate > 0.0)
                rate = np.where(hold, 0.0, rate)
            tau = _clamp_abs(tau, limit)
        return tau, rate

    def rhs(r, x):
        q, qdot, nu = x
        tau, rate = applied(r, x)
        qdd = qddot(q, qdot, tau - r[2])
        return (qdot, qdd, rate), tau

    x = (q0, qdot0, np.zeros(n))
    r0 = ref(0.0)
    h = dt
    half = 0.5 * h
    sixth = h / 6.0
    total = 0.0
    tau_sq = 0.0
    peak = 0.0
    tv = 0.0
    max_e = 0.0
    tau_prev = None
    setpoint_steps = task.get("setpoint_steps")
    setpoint = r0
    for i in range(steps):
        t0 = i * h
        t1 = (i + 1) * h
        rh = ref(t0 + 0.5 * h)
        r1 = ref(t1)
        s0, sh, s1 = r0, rh, r1
        if setpoint_steps:
            s0, sh, s1 = ((setpoint[0], setpoint[1], r[2]) for r in (r0, rh, r1))
        k1, tau1 = rhs(s0, x)
        k2, tau2 = rhs(sh, tuple(xs + half * ks_ for xs, ks_ in zip(x, k1)))
        k3, tau3 = rhs(sh, tuple(xs + half * ks_ for xs, ks_ in zip(x, k2)))
        k4, tau4 = rhs(s1, tuple(xs + h * ks_ for xs, ks_ in zip(x, k3)))
        if setpoint_steps and (i + 1) % setpoint_steps == 0:
            setpoint = r1
        x = tuple(
            xs + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            for xs, a1, a2, a3, a4 in zip(x, k1, k2, k3, k4)
        )
        e = r1[0] - x[0]
        norm = math.sqrt(float(np.dot(e, e)))
        tau = (tau1 + 2.0 * tau2 + 2.0 * tau3 + tau4) / 6.0
        tau_sq += float(np.dot(tau, tau))
        m = float(np.max(np.abs(tau)))
        if m > peak:
            peak = m
        if i > 0:
            tv += float(np.sum(np.abs(tau - tau_prev)))
        tau_prev = tau
        if norm > max_e:
            max_e = norm
        # Diverged once a state component leaves the bound or is not finite (NaN fails <=).
        if not all(bool(np.all(np.abs(c) <= bound)) for c in x):
            return diverged()
        total += norm
        r0 = r1
    v = total / steps
    if not math.isfinite(v):
        return diverged()
    return {
        "mrse": v,
        "rms_tau": math.sqrt(tau_sq / steps),
        "peak_tau": peak,
        "tv_tau": tv * (1.0 / horizon),
        "max_e": max_e,
    }


METRICS = ("mrse", "rms_tau", "peak_tau", "tv_tau", "max_e")


def diverged() -> dict:
    """Every metric +inf: a run that left the divergence bound."""
    return {k: math.inf for k in METRICS}
