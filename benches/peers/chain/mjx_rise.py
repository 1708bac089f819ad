"""rise-pso's closed loop on a URDF robot in MuJoCo MJX (JAX, float64, CPU), vmapped over gain
sets: a peer of `rise-pso bench` for benches/peers/chain/run.sh.

The robot: MuJoCo compiles the URDF (a copy with the chain from the root link to --tip kept,
every moving joint off it made a fixed joint at q = 0, as pinocchio.buildReducedModel locks it,
and no visual or collision geometry, so no mesh is read and nothing can collide); armature per
joint (dof_armature), gravity (0, 0, -g), every constraint off (contacts, joint limits, dry
friction as a constraint, equalities), the URDF's <dynamics damping> as MuJoCo's joint damping
(a passive force, evaluated at every call), its Coulomb <dynamics friction> f applied as
-f sgn(qdot) through qfrc_applied (MuJoCo's frictionloss is a constraint, not sgn), torque
limits from <limit effort>.

The law (src/model/rise.rs, python/tests/urdf_oracle.py): e1 = q_d - q, e2 = e1_dot + alpha1 e1,
tau = (ks+1)(e2 - e2(0)) + nu, nu_dot = (ks+1) alpha2 e2 + beta1 sgn(e2), clamp(tau, -L, L);
the default desired trajectory of rise-pso (src/model/chain_task.rs JointSinusoids::default_for); MRSE
= mean_i ||q_d(t_i) - q(t_i)||, t_i = i dt, i = 1..N.

Two integrators (--variant):
- stage (default): classic RK4 written here around mjx.forward, the law evaluated at every
  stage (references at t, t + h/2, t + h), exactly rise-pso's loop; MuJoCo gives qacc.
- held: MuJoCo's own RK4 (opt.integrator = RK4, mjx.step), which holds the applied force (the
  law's torque and the Coulomb term) constant over the step, the law evaluated once per step at
  its start and nu advanced by forward Euler: not rise-pso's loop (its MRSE differs at O(dt)).

A diverged run (|q|, |qdot| or |nu| > 1e6, or not finite) has MRSE +inf; unlike rise-pso's,
its loop is not cut short (a vmapped scan runs every lane to the end).

Prints one JSON object: per batch size, the wall seconds of the fastest of --repeat timed calls
(after a compiling call), particle-steps/s, and the MRSE of the first gain sets.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import xml.etree.ElementTree as ET


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--urdf", required=True)
    p.add_argument("--tip", default=None, help="the chain's last link (default: the moving joints must form one chain)")
    p.add_argument("--armature", type=float, default=0.0)
    p.add_argument("--gravity", type=float, default=9.81)
    p.add_argument("--no-friction", action="store_true", help="leave the URDF's damping and friction out")
    p.add_argument("--dt", type=float, default=1e-3)
    p.add_argument("--steps", type=int, default=None, help="RK4 steps (default horizon/dt)")
    p.add_argument("--horizon", type=float, default=2.0)
    p.add_argument("--alpha1", type=float, default=5.0)
    p.add_argument("--start", choices=["zero", "trajectory"], default="zero")
    p.add_argument("--divergence-bound", type=float, default=1e6)
    p.add_argument("--torque-limit", default="urdf", help="urdf, none, or L1,..,LN")
    p.add_argument("--gains", action="append", default=[], help="KS,BETA1,ALPHA2 (repeatable): the first gain sets")
    p.add_argument("--gains-file", default=None, help="CSV ks,beta1,alpha2 (after --gains)")
    p.add_argument("--seed", type=int, default=1, help="seed of the random gain sets filling each batch")
    p.add_argument("--box", default="0,30", help="LO,HI of the random gain sets")
    p.add_argument("--batch", default="64,256,1024", help="batch sizes (gain sets per vmapped call)")
    p.add_argument("--variant", choices=["stage", "held", "both"], default="stage")
    p.add_argument("--repeat", type=int, default=3, help="timed calls per batch size; the fastest is reported")
    p.add_argument("--print-mrse", type=int, default=4)
    p.add_argument("--threads", type=int, default=1,
                   help="XLA CPU threads (1: Eigen's intra-op pool off; run under taskset -c 0 for one core)")
    p.add_argument("--fusion-emitters", action="store_true",
                   help="keep XLA's CPU fusion emitters on (slow for MJX's kinematics here: see main)")
    return p.parse_args(argv)


# --------------------------------------------------------------------------------------------
# The URDF: the chain, its limits, a copy for MuJoCo


def chain_of(root: ET.Element, tip: str | None):
    """The URDF's joint elements (top-level <joint>s only: not <transmission>'s), the moving
    joints from the root link to `tip` in order, and the tip link's name."""
    joints = [j for j in root.findall("joint")]
    by_child = {j.find("child").get("link"): j for j in joints}
    moving = [j for j in joints if j.get("type") != "fixed"]
    if tip is None:
        # The moving joints must form one chain: each one's parent link reached from the
        # previous one's child link through fixed joints only.
        children = {}
        for j in joints:
            children.setdefault(j.find("parent").get("link"), []).append(j)
        ends = [j for j in moving if not _moving_below(j.find("child").get("link"), children)]
        if len(ends) != 1:
            raise SystemExit("the moving joints do not form one chain: give --tip")
        tip = ends[0].find("child").get("link")
    links = {l.get("name") for l in root.findall("link")}
    if tip not in links:
        raise SystemExit(f"no link '{tip}' in the URDF")
    chain = []
    link = tip
    while link in by_child:
        j = by_child[link]
        if j.get("type") != "fixed":
            chain.append(j)
        link = j.find("parent").get("link")
    chain.reverse()
    if not chain:
        raise SystemExit("no moving joint on the chain")
    return joints, chain, tip


def _moving_below(link, children):
    for j in children.get(link, []):
        if j.get("type") != "fixed" or _moving_below(j.find("child").get("link"), children):
            return True
    return False


def joint_info(j: ET.Element):
    """(kind, lo, hi, effort, damping, friction) of a URDF joint."""
    kind = j.get("type")
    lim = j.find("limit")
    dyn = j.find("dynamics")
    lo = hi = None
    effort = 0.0
    if lim is not None:
        effort = float(lim.get("effort", 0.0))
        if kind in ("revolute", "prismatic"):
            lo = float(lim.get("lower", 0.0))
            hi = float(lim.get("upper", 0.0))
    b = float(dyn.get("damping", 0.0)) if dyn is not None else 0.0
    f = float(dyn.get("friction", 0.0)) if dyn is not None else 0.0
    return kind, lo, hi, effort, b, f


def default_desired(infos):
    """rise-pso's default q_d,j = c_j + A_j sin(t) (src/model/chain_task.rs JointSinusoids::default_for)."""
    amp, off = [], []
    for kind, lo, hi, *_ in infos:
        cap = 0.05 if kind == "prismatic" else 0.5
        if lo is not None and lo < 0.0 < hi:
            amp.append(min(cap, 0.4 * min(hi, -lo)))
            off.append(0.0)
        elif lo is not None and lo < hi:
            amp.append(min(cap, 0.2 * (hi - lo)))
            off.append(0.5 * (lo + hi))
        else:
            amp.append(cap)
            off.append(0.0)
    n = len(infos)
    return {"amplitude": amp, "frequency": [1.0] * n, "phase": [0.0] * n, "offset": off}


def mujoco_urdf(root: ET.Element, joints, chain) -> str:
    """The URDF text MuJoCo compiles: off-chain moving joints fixed (at q = 0: a joint's
    transform at q = 0 is its origin alone), no visual or collision geometry."""
    on_chain = {j.get("name") for j in chain}
    for j in joints:
        if j.get("type") != "fixed" and j.get("name") not in on_chain:
            j.set("type", "fixed")
            for tag in ("mimic", "limit", "axis", "dynamics", "safety_controller", "calibration"):
                for e in j.findall(tag):
                    j.remove(e)
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    for tag in ("transmission", "gazebo"):
        for e in root.findall(tag):
            root.remove(e)
    # MuJoCo's URDF extension: merge fixed links into their parent (as Pinocchio lumps them);
    # keep the inertias as written.
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(mj, "compiler", {"fusestatic": "true", "discardvisual": "true", "balanceinertia": "false"})
    return ET.tostring(root, encoding="unicode")


# --------------------------------------------------------------------------------------------


def main(argv=None):
    a = parse_args(argv)
    flags = os.environ.get("XLA_FLAGS", "")
    if not a.fusion_emitters:
        # XLA's CPU fusion emitters (the default in jaxlib 0.10) make MJX's kinematics cost
        # grow about tenfold per body of the chain here: 0.6 ms for the 3-link arm, 4 ms for the
        # UR5, 60 ms for the Panda per vmapped call of 4 lanes; with them off, 0.6 ms for the
        # Panda. Measured on this machine (jax 0.10.2, mujoco-mjx 4.1.0).
        flags += " --xla_cpu_use_fusion_emitters=false"
    if a.threads == 1:
        flags += " --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    os.environ["XLA_FLAGS"] = flags.strip()
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    import contextlib

    import numpy as np
    import jax
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    # mujoco.mjx prints "Failed to import warp" on stdout without the optional warp backend.
    with contextlib.redirect_stdout(sys.stderr):
        import mujoco
        from mujoco import mjx

    root = ET.parse(a.urdf).getroot()
    joints, chain, tip = chain_of(root, a.tip)
    infos = [joint_info(j) for j in chain]
    names = [j.get("name") for j in chain]
    n = len(chain)
    desired = default_desired(infos)
    effort = np.array([i[3] for i in infos])
    if a.torque_limit == "urdf":
        limit = np.where(effort > 0.0, effort, np.inf)
    elif a.torque_limit == "none":
        limit = np.full(n, np.inf)
    else:
        limit = np.array([float(x) for x in a.torque_limit.split(",")])
        limit = np.full(n, limit[0]) if limit.size == 1 else limit
    damping = np.zeros(n) if a.no_friction else np.array([i[4] for i in infos])
    coulomb = np.zeros(n) if a.no_friction else np.array([i[5] for i in infos])
    steps = a.steps if a.steps is not None else int(round(a.horizon / a.dt))

    mjm = mujoco.MjModel.from_xml_string(mujoco_urdf(root, joints, chain))
    mj_names = [mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_JOINT, k) for k in range(mjm.njnt)]
    if mj_names != names or mjm.nv != n or mjm.nq != n:
        raise SystemExit(f"MuJoCo's joints {mj_names} (nq {mjm.nq}, nv {mjm.nv}) are not the chain's {names}")
    mjm.dof_armature[:] = a.armature
    mjm.dof_damping[:] = damping
    mjm.dof_frictionloss[:] = 0.0
    mjm.opt.gravity[:] = (0.0, 0.0, -a.gravity)
    mjm.opt.timestep = a.dt
    mjm.opt.disableflags |= (mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
                             | mujoco.mjtDisableBit.mjDSBL_LIMIT | mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
                             | mujoco.mjtDisableBit.mjDSBL_EQUALITY)
    variants = ["stage", "held"] if a.variant == "both" else [a.variant]

    # The references, shared by every lane: at t_i (i = 0..N) and t_i + h/2 (i = 0..N-1).
    amp, freq, phase, off = (np.array(desired[k]) for k in ("amplitude", "frequency", "phase", "offset"))
    h = a.dt
    t_full = np.arange(steps + 1) * h
    t_half = np.arange(steps) * h + 0.5 * h

    def ref(t):
        arg = freq[None, :] * t[:, None] + phase[None, :]
        return amp * np.sin(arg) + off, amp * freq * np.cos(arg)

    qd_full, qdd_full = ref(t_full)
    qd_half, qdd_half = ref(t_half)
    xs = tuple(jnp.asarray(x) for x in (qd_full[:-1], qdd_full[:-1], qd_half, qdd_half, qd_full[1:], qdd_full[1:]))
    alpha1 = a.alpha1
    bound = a.divergence_bound
    lim = jnp.asarray(limit)
    fc = jnp.asarray(coulomb)
    if a.start == "zero":
        q0 = np.zeros(n)
        v0 = np.zeros(n)
    else:
        q0, v0 = qd_full[0].copy(), qdd_full[0].copy()
    e2_0 = jnp.asarray((qdd_full[0] - v0) + alpha1 * (qd_full[0] - q0))

    def law(gains, qd, qd_dot, q, v, nu):
        ks1, beta1, alpha2 = gains[0] + 1.0, gains[1], gains[2]
        e1 = qd - q
        e2 = (qd_dot - v) + alpha1 * e1
        tau = ks1 * (e2 - e2_0) + nu
        rate = ks1 * alpha2 * e2 + beta1 * jnp.sign(e2)
        return jnp.clip(tau, -lim, lim), rate

    def make_run(variant):
        # The integrator: MuJoCo's RK4 for "held" (mjx.step); for "stage" only mjx.forward is
        # called, whose qacc does not depend on it (Euler set so that nothing implicit enters).
        mjm.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4 if variant == "held" else mujoco.mjtIntegrator.mjINT_EULER
        mx = mjx.put_model(mjm)
        d0 = mjx.make_data(mx)

        def qacc(q, v, force):
            d = d0.replace(qpos=q, qvel=v, qfrc_applied=force)
            return mjx.forward(mx, d).qacc

        def rhs(gains, qd, qd_dot, q, v, nu):
            tau, rate = law(gains, qd, qd_dot, q, v, nu)
            return v, qacc(q, v, tau - fc * jnp.sign(v)), rate

        def step_stage(gains, carry, x):
            q, v, nu, total, ok = carry
            qd0, qdd0, qdh, qddh, qd1, qdd1 = x
            k1 = rhs(gains, qd0, qdd0, q, v, nu)
            k2 = rhs(gains, qdh, qddh, q + 0.5 * h * k1[0], v + 0.5 * h * k1[1], nu + 0.5 * h * k1[2])
            k3 = rhs(gains, qdh, qddh, q + 0.5 * h * k2[0], v + 0.5 * h * k2[1], nu + 0.5 * h * k2[2])
            k4 = rhs(gains, qd1, qdd1, q + h * k3[0], v + h * k3[1], nu + h * k3[2])
            s = h / 6.0
            q = q + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            v = v + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            nu = nu + s * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            return finish(q, v, nu, total, ok, qd1)

        def step_held(gains, carry, x):
            q, v, nu, total, ok = carry
            qd0, qdd0, _, _, qd1, _ = x
            tau, rate = law(gains, qd0, qdd0, q, v, nu)
            d = d0.replace(qpos=q, qvel=v, qfrc_applied=tau - fc * jnp.sign(v))
            d = mjx.step(mx, d)
            nu = nu + h * rate
            return finish(d.qpos, d.qvel, nu, total, ok, qd1)

        def finish(q, v, nu, total, ok, qd1):
            e = qd1 - q
            ok = ok & jnp.all(jnp.abs(q) <= bound) & jnp.all(jnp.abs(v) <= bound) & jnp.all(jnp.abs(nu) <= bound)
            total = total + jnp.sqrt(jnp.dot(e, e))
            return (q, v, nu, total, ok), None

        step = step_stage if variant == "stage" else step_held

        def one(gains):
            carry = (jnp.asarray(q0), jnp.asarray(v0), jnp.zeros(n), jnp.zeros(()), jnp.array(True))
            (q, v, nu, total, ok), _ = jax.lax.scan(lambda c, x: step(gains, c, x), carry, xs)
            mrse = total / steps
            return jnp.where(ok & jnp.isfinite(mrse), mrse, jnp.inf)

        return jax.jit(jax.vmap(one))

    lo, hi = (float(x) for x in a.box.split(","))
    first = [[float(x) for x in g.split(",")] for g in a.gains]
    if a.gains_file:
        with open(a.gains_file) as fh:
            for line in fh:
                line = line.strip()
                if line and not line.startswith("ks") and not line.startswith("#"):
                    first.append([float(x) for x in line.split(",")[:3]])
    batches = [int(b) for b in a.batch.split(",") if b]
    rng = np.random.default_rng(a.seed)
    pool = rng.uniform(lo, hi, size=(max(batches + [len(first)]), 3))
    pool[: len(first)] = np.array(first).reshape(-1, 3) if first else pool[:0]

    out = {
        "peer": "mjx",
        "robot": root.get("name"),
        "urdf": a.urdf,
        "tip": tip,
        "joints": n,
        "joint_names": names,
        "armature": a.armature,
        "dt": h,
        "steps": steps,
        "threads": a.threads,
        "mujoco": mujoco.__version__,
        "jax": jax.__version__,
        "x64": bool(jax.config.jax_enable_x64),
        "device": str(jax.devices()[0]),
        "desired": desired,
        "torque_limit": [x if math.isfinite(x) else None for x in limit.tolist()],
        "damping": damping.tolist(),
        "friction": coulomb.tolist(),
        "note": ("variant 'stage': RK4 written around mjx.forward, the law evaluated at every stage, "
                 "as rise-pso; variant 'held': MuJoCo's RK4 (mjx.step) holds the applied torque over "
                 "the step (law once per step, nu by forward Euler)"),
        "runs": [],
    }
    for variant in variants:
        run = make_run(variant)
        for b in batches:
            g = jnp.asarray(pool[:b])
            t0 = time.perf_counter()
            mrse = np.asarray(jax.block_until_ready(run(g)))
            compile_s = time.perf_counter() - t0
            best = math.inf
            for _ in range(a.repeat):
                t0 = time.perf_counter()
                mrse = np.asarray(jax.block_until_ready(run(g)))
                best = min(best, time.perf_counter() - t0)
            out["runs"].append({
                "variant": variant,
                "P": b,
                "first_call_seconds": compile_s,
                "seconds": best,
                "particle_steps_per_second": b * steps / best,
                "diverged": int(np.sum(~np.isfinite(mrse))),
                "first": [{"gains": pool[i].tolist(), "mrse": float(mrse[i]) if np.isfinite(mrse[i]) else None}
                          for i in range(min(a.print_mrse, b))],
            })
            print(f"mjx_rise: {variant} P={b}: {b * steps / best:.4g} particle-steps/s", file=sys.stderr)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
