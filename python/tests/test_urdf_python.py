"""URDF robots from Python: `Evaluator(urdf=..., tip=...)` and `tune(urdf=...)`.

What is compared with what:

- Evaluator.metrics / evaluate of the Panda (tip panda_hand, armature 0.1) and the UR5 against
  urdf_oracle.closed_loop (the closed loop re-written in numpy around pinocchio.aba), to 1e-9,
  and bit for bit against `rise-pso evaluate --metrics` of the same configuration.
- The same robot given three ways (a TOML file with robot.urdf; urdf= and tip= over a dict; a
  dict with robot.urdf) gives the same bits.
- Evaluator.simulate against `rise-pso simulate` (every column, bit for bit) and its metrics
  against Evaluator.metrics.
- tune(urdf=...) against `rise-pso tune --urdf ... --format json` (the same dict).
- compare(urdf=...) and an uncertainty set against the CLI's (the same dict, the same bits).
- What a URDF robot cannot do yet from Python (the GPU, f32) is a one-line ValueError, and so
  is a bad sweep.
"""

import math
import pathlib

import numpy as np
import pytest

import rise_pso
import urdf_oracle as uo
from conftest import cli, cli_csv, cli_json
from test_urdf_pinocchio import LOOP_TOL, PANDA, UR5, loop_config, metric_rel, mid_range_desired

GAINS = np.array([[20.0, 5.0, 10.0], [30.0, 10.0, 30.0], [1.0, 1.0, 1.0]])


def task_of(model, tip):
    n = model.nv
    return {
        "kind": "rise",
        "horizon": 0.5,
        "dt": 1e-3,
        "alpha1": 5.0,
        "start": "zero",
        "desired": mid_range_desired(model, 0.3, [0.0, -1.0, 1.0, -1.0, 0.0, 0.0] if n == 6 else None),
        "disturbance": {"amplitude": [0.5] * n, "frequency": [2.0] * n, "phase": [0.3 * j for j in range(n)]},
        "torque_limit_key": "urdf",
        "torque_limit": uo.joint_limits(model)[2].tolist(),
        "robot_keys": {"tip": tip, "armature": 0.1} if tip else {"armature": 0.1},
    }


ROBOTS = {"panda": (PANDA, "panda_hand"), "ur5": (UR5, None)}


@pytest.fixture(scope="module", params=list(ROBOTS))
def robot(request, tmp_path_factory):
    urdf, tip = ROBOTS[request.param]
    model, b, f = uo.load(urdf, tip=tip, armature=0.1)
    task = task_of(model, tip)
    cfg = loop_config(tmp_path_factory.mktemp(request.param) / "robot.toml", urdf, task, task["robot_keys"])
    return {"name": request.param, "urdf": urdf, "tip": tip, "model": (model, b, f), "task": task, "cfg": cfg}


def test_metrics_equal_pinocchio_and_cli(robot):
    ev = rise_pso.Evaluator(robot["cfg"], backend="cpu", threads=1)
    n = robot["model"][0].nv
    assert ev.backend == "cpu" and ev.precision == "f64" and ev.plants == 1
    m = ev.metrics(GAINS)
    fit = ev.evaluate(GAINS)
    args = []
    for g in GAINS:
        args += ["--gains", ",".join(repr(float(x)) for x in g)]
    rows = cli_csv("evaluate", "--backend", "cpu", "--metrics", "--config", robot["cfg"], *args)
    for i, g in enumerate(GAINS):
        want = uo.closed_loop(*robot["model"], dict(robot["task"], gains=list(g)))
        for k in uo.METRICS:
            got = float(m[k][i, 0])
            e = metric_rel(got, want[k])
            assert e <= LOOP_TOL, f"{robot['name']} {g}: {k} = {got!r}, oracle {want[k]!r} (rel {e:.2e})"
            assert got == rows[i][k] or (math.isinf(got) and math.isinf(rows[i][k]))
        assert fit[i] == m["mrse"][i, 0]
    # (1, 1, 1) is too weak to track: the check has a case that is far from the others.
    assert len({float(x) for x in fit}) == 3
    settings = ev.settings
    assert [j["name"] for j in settings["robot"]["joints"]] == list(robot["model"][0].names)[1:]
    assert len(settings["robot"]["joints"]) == n


def test_the_same_robot_three_ways(robot):
    """A file with robot.urdf, urdf= over a dict, and a dict with robot.urdf: the same bits."""
    import tomllib

    with open(robot["cfg"], "rb") as fh:
        tables = tomllib.load(fh)
    by_file = rise_pso.Evaluator(robot["cfg"], backend="cpu").evaluate(GAINS)
    absolute = dict(tables, robot=dict(tables["robot"], urdf=str(robot["urdf"])))
    by_dict = rise_pso.Evaluator(absolute, backend="cpu").evaluate(GAINS)
    no_robot = {k: v for k, v in tables.items() if k != "robot"}
    keys = {k: v for k, v in tables["robot"].items() if k not in ("urdf", "tip")}
    by_flag = rise_pso.Evaluator(
        dict(no_robot, robot=keys), urdf=robot["urdf"], tip=robot["tip"], backend="cpu"
    ).evaluate(GAINS)
    assert by_file.tolist() == by_dict.tolist() == by_flag.tolist()


def test_simulate_equals_cli(robot, tmp_path):
    ev = rise_pso.Evaluator(robot["cfg"], backend="cpu")
    n = robot["model"][0].nv
    g = GAINS[0]
    s = ev.simulate(g)
    steps = round(robot["task"]["horizon"] / robot["task"]["dt"])
    for k in ("q", "q_des", "e1", "tau"):
        assert s[k].shape == (steps + 1, n), k
    assert s["t"].shape == (steps + 1,)
    m = ev.metrics(g[None, :])
    for k in uo.METRICS:
        assert s[k] == m[k][0, 0], k
    rows = cli_csv("simulate", "--config", robot["cfg"], "--gains", ",".join(repr(float(x)) for x in g))
    assert len(rows) == steps + 1
    for name in ("q", "q_des", "e1", "tau"):
        want = np.array([[r[f"{name}_{j + 1}"] for j in range(n)] for r in rows])
        assert np.array_equal(s[name], want), name
    with pytest.raises(ValueError, match="plant needs an uncertainty set"):
        ev.simulate(g, plant=0)


def test_tune_equals_cli(robot):
    kw = dict(particles=6, iterations=3, seed=11, backend="cpu", threads=1)
    got = rise_pso.tune(robot["cfg"], **kw)
    want = cli_json(
        "tune", "--config", robot["cfg"], "--particles", "6", "--iterations", "3", "--seed", "11",
        "--backend", "cpu", "--threads", "1",
    )
    assert got == want
    assert got["robot"]["tip"] == (robot["tip"] or got["robot"]["tip"])
    assert len(got["history"]) == 3 and math.isfinite(got["best_cost"])


def test_tune_urdf_keyword(tmp_path):
    """urdf= and tip= alone, with the robot's defaults (the paper's horizon, its default task)."""
    got = rise_pso.tune(urdf=PANDA, tip="panda_hand", horizon=0.2, particles=4, iterations=2,
                        backend="cpu", threads=1)
    want = cli_json("tune", "--urdf", PANDA, "--tip", "panda_hand", "--horizon", "0.2", "--particles", "4",
                    "--iterations", "2", "--backend", "cpu", "--threads", "1")
    assert got == want
    assert len(got["robot"]["joints"]) == 7


@pytest.mark.parametrize("call,message", [
    (lambda: rise_pso.study(urdf=PANDA, tip="panda_hand", runs=2, sweep={"dt": [0.003]}), "whole number of steps"),
    (lambda: rise_pso.Evaluator(tip="panda_hand"), "needs a URDF or MJCF robot"),
    (lambda: rise_pso.Evaluator({"controller": {"kind": "pd"}}, tip="x"), "tip needs a URDF or MJCF robot"),
    (lambda: rise_pso.Evaluator(urdf=PANDA, tip="nowhere"), "nowhere"),
    (lambda: rise_pso.Evaluator(urdf="/nonexistent.urdf"), "nonexistent"),
    (lambda: rise_pso.Evaluator(urdf=PANDA, tip="panda_hand").evaluate([[1.0, 2.0]]), "shape"),
])
def test_refusals_are_one_line(call, message):
    with pytest.raises(ValueError, match=message) as e:
        call()
    assert "\n" not in str(e.value)


def per_joint(rows, n):
    """Shared gain sets (P, k) as per-joint rows (P, k N): each gain repeated for every joint."""
    return np.repeat(np.asarray(rows, dtype=float), n, axis=1)


def test_per_joint_gains_equal_pinocchio(robot):
    """Distinct gains on every joint (RISE and PD), against the oracle's per-joint law."""
    n = robot["model"][0].nv
    rng = np.random.default_rng(5 + n)
    rise = np.hstack([rng.uniform(5, 30, (2, n)), rng.uniform(1, 10, (2, n)), rng.uniform(5, 30, (2, n))])
    cases = [("rise", rise), ("pd", np.hstack([rng.uniform(100, 400, (1, n)), rng.uniform(10, 40, (1, n))]))]
    for kind, gains in cases:
        ev = rise_pso.Evaluator(robot["cfg"], per_joint=True, controller=kind, backend="cpu")
        m = ev.metrics(gains)
        for i, g in enumerate(gains):
            task = dict(robot["task"], kind=kind, gains=list(g), per_joint=True)
            want = uo.closed_loop(*robot["model"], task)
            for k in uo.METRICS:
                got = float(m[k][i, 0])
                e = metric_rel(got, want[k])
                assert e <= LOOP_TOL, f"{robot['name']} {kind} row {i}: {k} = {got!r}, oracle {want[k]!r} (rel {e:.2e})"
            assert math.isfinite(m["mrse"][i, 0])
        # The same rows through the CLI: the same bits.
        args = []
        for g in gains:
            args += ["--gains", ",".join(repr(float(x)) for x in g)]
        rows = cli_csv("evaluate", "--backend", "cpu", "--metrics", "--per-joint", "--controller", kind,
                       "--config", robot["cfg"], *args)
        for i in range(len(gains)):
            assert [rows[i][k] for k in uo.METRICS] == [float(m[k][i, 0]) for k in uo.METRICS]


def test_per_joint_copies_of_shared_gains_are_the_shared_bits(robot):
    n = robot["model"][0].nv
    shared = rise_pso.Evaluator(robot["cfg"], backend="cpu")
    joints = rise_pso.Evaluator(robot["cfg"], per_joint=True, backend="cpu")
    assert shared.evaluate(GAINS).tolist() == joints.evaluate(per_joint(GAINS, n)).tolist()
    s1, s2 = shared.simulate(GAINS[0]), joints.simulate(per_joint(GAINS[:1], n)[0])
    for k in ("q", "tau"):
        assert np.array_equal(s1[k], s2[k])
    with pytest.raises(ValueError, match=rf"\(P, {3 * n}\) or \(P, {4 * n}\)") as e:
        joints.evaluate(GAINS)
    assert "ks_1" in str(e.value) and "\n" not in str(e.value)


def test_per_joint_tune_equals_cli(robot):
    kw = dict(particles=6, iterations=2, seed=3, backend="cpu", threads=1)
    got = rise_pso.tune(robot["cfg"], per_joint=True, **kw)
    want = cli_json("tune", "--config", robot["cfg"], "--per-joint", "--particles", "6", "--iterations", "2",
                    "--seed", "3", "--backend", "cpu", "--threads", "1")
    assert got == want
    n = robot["model"][0].nv
    assert len(got["gains"]) == 3 * n and f"alpha2_{n}" in got["gains"]


def test_desired_from_a_csv_file_equals_the_scipy_spline_oracle(robot, tmp_path):
    """[scenario.desired] file = "t,q1..qN" samples: the closed loop against the oracle around
    pinocchio.aba with scipy's not-a-knot CubicSpline through the same samples."""
    from test_urdf_pinocchio import loop_config

    model = robot["model"][0]
    n = model.nv
    sines = robot["task"]["desired"]
    ts = np.arange(0.0, robot["task"]["horizon"] + 0.05, 0.01)
    qs = np.array([[o + a * math.sin(f * t + p) for a, f, p, o in
                    zip(sines["amplitude"], sines["frequency"], sines["phase"], sines["offset"])] for t in ts])
    qs += 0.05 * np.sin(7.0 * ts)[:, None]  # not a sinusoid the other form could give
    csv = tmp_path / "traj.csv"
    lines = ["t," + ",".join(f"q{j + 1}" for j in range(n))]
    lines += [",".join(repr(float(x)) for x in [t, *q]) for t, q in zip(ts, qs)]
    csv.write_text("\n".join(lines) + "\n")
    cfg = loop_config(tmp_path / "samples.toml", robot["urdf"], dict(robot["task"], desired={"file": "traj.csv"}),
                      robot["task"]["robot_keys"])
    ev = rise_pso.Evaluator(cfg, backend="cpu")
    m = ev.metrics(GAINS[:2])
    for i, g in enumerate(GAINS[:2]):
        want = uo.closed_loop(*robot["model"], dict(robot["task"], gains=list(g), desired={"samples": (ts, qs)}))
        for k in uo.METRICS:
            e = metric_rel(float(m[k][i, 0]), want[k])
            assert e <= LOOP_TOL, f"{robot['name']} {g}: {k} = {m[k][i, 0]!r}, oracle {want[k]!r} (rel {e:.2e})"
    # The file's samples are what q_d passes through.
    s = ev.simulate(GAINS[0])
    assert np.allclose(s["q_des"][::10][: len(ts)], qs[: len(s["q_des"][::10])], rtol=0, atol=1e-12)
    # Samples that end before the horizon are refused in one line.
    short = tmp_path / "short.csv"
    short.write_text("\n".join(lines[:20]) + "\n")
    bad = loop_config(tmp_path / "short.toml", robot["urdf"], dict(robot["task"], desired={"file": "short.csv"}),
                      robot["task"]["robot_keys"])
    with pytest.raises(ValueError, match="not the whole horizon") as e:
        rise_pso.Evaluator(bad, backend="cpu")
    assert "\n" not in str(e.value)


def test_uncertainty_set_from_python_equals_cli(robot, tmp_path):
    """Evaluator(uncertainty=...) of a URDF robot: evaluate_each (P, M), metrics (P, M) and
    evaluate (the aggregate) equal `rise-pso evaluate --uncertainty` bit for bit, and
    simulate(plant=k) ends on that plant's metrics; the plants are held against Pinocchio in
    test_urdf_pinocchio.py."""
    n = robot["model"][0].nv
    u = tmp_path / "u.toml"
    u.write_text(
        'aggregate = "mean+1std"\ninclude_nominal = true\n'
        f"[[plant]]\nmass = {[0.2] * n}\npayload = 0.5\nq0_offset = {[0.02] * n}\n"
        "[sample]\ncount = 3\nseed = 4\ninertia = 0.3\npayload = [0.0, 1.0]\n"
    )
    ev = rise_pso.Evaluator(robot["cfg"], uncertainty=str(u), backend="cpu", threads=1)
    assert ev.plants == 5
    each = ev.evaluate_each(GAINS)
    assert each.shape == (3, 5)
    rows = cli_csv("evaluate", "--backend", "cpu", "--config", robot["cfg"], "--uncertainty", u, "--per-plant",
                   *sum((["--gains", ",".join(map(repr, g))] for g in GAINS.tolist()), []))
    assert [r["mrse"] for r in rows] == each.ravel().tolist()
    agg = cli_csv("evaluate", "--backend", "cpu", "--config", robot["cfg"], "--uncertainty", u,
                  *sum((["--gains", ",".join(map(repr, g))] for g in GAINS.tolist()), []))
    assert [r["mean+1std_mrse"] for r in agg] == ev.evaluate(GAINS).tolist()
    m = ev.metrics(GAINS)
    assert m["mrse"].tolist() == each.tolist()
    s = ev.simulate(GAINS[0], plant=1)
    assert s["mrse"] == each[0, 1]
    with pytest.raises(ValueError, match="plants 0..4"):
        ev.simulate(GAINS[0], plant=5)


def test_compare_urdf_equals_cli(robot, tmp_path):
    """compare(urdf=..., test=...) of a URDF robot, given as a file and as a dict: the CLI's
    `compare --format json`, held-out plants included."""
    test = tmp_path / "test.toml"
    test.write_text("[sample]\ncount = 2\nseed = 3\nmass = 0.2\npayload = [0.0, 0.5]\n")
    small = dict(runs=2, particles=4, iterations=2, horizon=0.2, backend="cpu", controllers="rise,pd")
    got = rise_pso.compare(robot["cfg"], test=str(test), **small)
    want = cli_json("compare", "--config", robot["cfg"], "--test", test, "--runs", "2", "--particles", "4",
                    "--iterations", "2", "--horizon", "0.2", "--backend", "cpu", "--controllers", "rise,pd")
    assert got["kinds"] == want["kinds"]
    assert got["robot"] == want["robot"]
    assert len(got["kinds"][0]["runs"][0]["test"]) == 2
    # The same robot as a dict naming its URDF.
    import tomllib
    d = tomllib.loads(pathlib.Path(robot["cfg"]).read_text())
    d["robot"]["urdf"] = str((pathlib.Path(robot["cfg"]).parent / d["robot"]["urdf"]).resolve())
    again = rise_pso.compare(d, test=str(test), **small)
    assert again["kinds"] == want["kinds"]


def test_urdf_on_every_backend():
    """The Panda on the GPU kernel (f64: the CPU reference's costs) and the CPU's f32 path."""
    from conftest import gpu_adapter

    gpu_adapter()
    gains = [[10.0, 1.0, 5.0], [20.0, 5.0, 10.0], [2.0, 0.5, 3.0]]
    cfg = {"robot": {"armature": 0.1}}
    kw = dict(urdf=PANDA, tip="panda_hand", horizon=0.3)
    ref = rise_pso.Evaluator(cfg, backend="cpu", **kw).evaluate(gains)
    g64 = rise_pso.Evaluator(cfg, backend="gpu", precision="f64", **kw)
    assert g64.backend == "gpu" and g64.precision == "f64"
    np.testing.assert_allclose(g64.evaluate(gains), ref, rtol=1e-12)
    c32 = rise_pso.Evaluator(cfg, backend="cpu", precision="f32", **kw)
    assert c32.backend == "cpu" and c32.precision == "f32"
    np.testing.assert_allclose(c32.evaluate(gains), ref, rtol=1e-3)
