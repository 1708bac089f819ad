"""Evaluator, simulate and devices against the CLI binary on the same inputs."""

import json
import math
import threading
import time

import numpy as np
import pytest

import rise_pso
from conftest import CONFIGS, DATA, cli, cli_csv, gpu_adapter, reference, write_gains

REFERENCE_FILES = ["mrse_reference.json", "mrse_numpy.json"]


def cli_mrse(tmp_path, gains, *args):
    f = write_gains(tmp_path / "gains.csv", gains)
    return [r["mrse"] for r in cli_csv("evaluate", "--gains-file", f, *args)]


@pytest.mark.parametrize("name", REFERENCE_FILES)
def test_cpu_equals_cli_bit_for_bit(tmp_path, name):
    gains, cases = reference(name)
    for start, alpha1 in cases:
        ev = rise_pso.Evaluator(start=start, alpha1=alpha1, backend="cpu")
        got = ev.evaluate(np.array(gains))
        want = cli_mrse(tmp_path, gains, "--backend", "cpu", "--start", start, "--alpha1", alpha1)
        assert got.dtype == np.float64 and got.shape == (len(gains),)
        assert got.tolist() == want, (start, alpha1)


def test_reference_values_and_divergence():
    gains, _ = reference("mrse_reference.json")
    d = json.loads((DATA / "mrse_reference.json").read_text())
    got = rise_pso.Evaluator(backend="cpu").evaluate(gains)
    want = d["values"]["zero/alpha1=5.0"]
    for g, w in zip(got, want):
        if w is None:
            assert g == math.inf
        else:
            assert abs(g - w) <= 1e-7 * w


def test_dtypes_orders_and_alpha1_column(tmp_path):
    gains, _ = reference("mrse_numpy.json")
    ev = rise_pso.Evaluator(backend="cpu", horizon=2.0)
    base = ev.evaluate(np.asarray(gains, dtype=np.float64))
    assert ev.evaluate(np.asfortranarray(gains)).tolist() == base.tolist()
    assert ev.evaluate(np.asarray(gains)[::-1]).tolist() == base[::-1].tolist()
    assert ev.evaluate(gains).tolist() == base.tolist()  # a list of lists
    f32 = np.asarray(gains, dtype=np.float32)
    assert ev.evaluate(f32).tolist() == ev.evaluate(f32.astype(np.float64)).tolist()
    ints = np.array([[25, 17, 29], [1, 2, 3]], dtype=np.int32)
    assert ev.evaluate(ints).tolist() == ev.evaluate(ints.astype(float)).tolist()
    # alpha1 as a 4th column is the Evaluator's alpha1 for that row, as in the CLI.
    four = np.array([[25.32, 16.7, 29.3, 2.0], [10.0, 5.0, 20.0, 5.0]])
    got = ev.evaluate(four)
    assert got[0] == rise_pso.Evaluator(backend="cpu", horizon=2.0, alpha1=2.0).evaluate(four[:1, :3])[0]
    assert got[1] == ev.evaluate([[10.0, 5.0, 20.0]])[0]
    want = [
        r["mrse"]
        for r in cli_csv(
            "evaluate", "--backend", "cpu", "--horizon", "2",
            "--gains", "25.32,16.7,29.3,2", "--gains", "10,5,20,5",
        )
    ]
    assert got.tolist() == want


def test_evaluate_each_and_aggregate_equal_cli(tmp_path):
    gains = [[25.32, 16.7, 29.3], [10.0, 5.0, 20.0], [0.1, 0.1, 29.9], [30, 30, 30]]
    unc = CONFIGS / "uncertainty-train.toml"
    ev = rise_pso.Evaluator(backend="cpu", horizon=1.0, uncertainty=unc)
    assert ev.plants == 16
    each = ev.evaluate_each(gains)
    assert each.shape == (4, 16)
    f = write_gains(tmp_path / "g.csv", gains)
    rows = cli_csv("evaluate", "--backend", "cpu", "--horizon", "1", "--uncertainty", unc,
                   "--gains-file", f, "--per-plant")
    assert each.ravel().tolist() == [r["mrse"] for r in rows]
    agg = cli_csv("evaluate", "--backend", "cpu", "--horizon", "1", "--uncertainty", unc,
                  "--gains-file", f)
    assert ev.evaluate(gains).tolist() == [r["worst_mrse"] for r in agg]
    mean = rise_pso.Evaluator(backend="cpu", horizon=1.0, uncertainty=unc, aggregate="mean")
    agg = cli_csv("evaluate", "--backend", "cpu", "--horizon", "1", "--uncertainty", unc,
                  "--aggregate", "mean", "--gains-file", f)
    assert mean.evaluate(gains).tolist() == [r["mean_mrse"] for r in agg]
    # Nominal: one column.
    assert rise_pso.Evaluator(backend="cpu", horizon=0.5).evaluate_each(gains).shape == (4, 1)


def test_config_file_dict_and_overrides(tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text('[scenario]\nhorizon = 1.5\nstart = "trajectory"\n[controller]\nalpha1 = 2.0\n')
    gains = [[25.32, 16.7, 29.3], [5, 25, 3]]
    want = cli_mrse(tmp_path, gains, "--backend", "cpu", "--config", toml)
    assert rise_pso.Evaluator(toml, backend="cpu").evaluate(gains).tolist() == want
    assert rise_pso.Evaluator(str(toml), backend="cpu").evaluate(gains).tolist() == want
    d = {"scenario": {"horizon": 1.5, "start": "trajectory"}, "controller": {"alpha1": 2}}
    ev = rise_pso.Evaluator(d, backend="cpu")
    assert ev.evaluate(gains).tolist() == want
    assert ev.settings["scenario"]["horizon"] == 1.5
    assert ev.settings["controller"]["alpha1"] == 2.0
    # Keyword arguments override the config, as flags do.
    want = cli_mrse(tmp_path, gains, "--backend", "cpu", "--config", toml, "--alpha1", "5", "--dt", "0.002")
    assert rise_pso.Evaluator(d, alpha1=5.0, dt=0.002, backend="cpu").evaluate(gains).tolist() == want
    # The default config is the CLI's.
    default = json.loads(json.dumps(rise_pso.Evaluator(backend="cpu").settings))
    printed = cli("config", "--print-default")
    (tmp_path / "d.toml").write_text(printed)
    assert rise_pso.Evaluator(tmp_path / "d.toml", backend="cpu").settings == default


def test_cpu_f32_equals_cli_and_stays_near_f64(tmp_path):
    # The CPU's f32 path (the shader's arithmetic): the CLI's bits, within f32 of the f64 default.
    gains = [[10.0, 12.0, 14.0], [25.32, 16.7, 29.3], [3.0, 1.0, 0.5]]
    ev = rise_pso.Evaluator(backend="cpu", precision="f32")
    assert (ev.backend, ev.precision) == ("cpu", "f32")
    got = ev.evaluate(np.array(gains))
    assert got.tolist() == cli_mrse(tmp_path, gains, "--backend", "cpu", "--precision", "f32")
    ref = rise_pso.Evaluator(backend="cpu").evaluate(np.array(gains))
    assert np.all(np.abs(got - ref) <= 1e-3 * ref) and not np.array_equal(got, ref)


def test_properties_and_devices():
    ev = rise_pso.Evaluator(backend="cpu", threads=1)
    assert (ev.backend, ev.precision, ev.plants) == ("cpu", "f64", 1)
    assert "1 threads" in ev.device
    assert "cpu" in repr(ev)
    want = json.loads(cli("devices", "--format", "json"))
    assert rise_pso.devices() == want
    assert isinstance(rise_pso.__version__, str)


def test_simulate_equals_cli_simulate():
    ev = rise_pso.Evaluator(backend="cpu", horizon=1.0)
    tr = ev.simulate([25.32, 16.7, 29.3])
    rows = cli_csv("simulate", "--gains", "25.32,16.7,29.3", "--horizon", "1")
    assert tr["t"].shape == (1001,)
    for k in ("q", "q_des", "e1", "tau"):
        assert tr[k].shape == (1001, 3)
    assert tr["t"].tolist() == [r["t"] for r in rows]
    for key in ("q", "q_des", "e1", "tau"):
        for j in range(3):
            assert tr[key][:, j].tolist() == [r[f"{key}_{j + 1}"] for r in rows], key
    assert tr["mrse"] == ev.evaluate([[25.32, 16.7, 29.3]])[0]
    # A plant of an uncertainty set, as --plant K.
    unc = CONFIGS / "uncertainty-train.toml"
    ev = rise_pso.Evaluator(backend="cpu", horizon=0.5, uncertainty=unc)
    tr = ev.simulate(np.array([25.32, 16.7, 29.3], dtype=np.float32), plant=3)
    g = float(np.float32(25.32)), float(np.float32(16.7)), float(np.float32(29.3))
    rows = cli_csv("simulate", "--gains", ",".join(map(repr, g)), "--horizon", "0.5",
                   "--uncertainty", unc, "--plant", "3")
    assert tr["q"][:, 0].tolist() == [r["q_1"] for r in rows]
    assert tr["mrse"] == ev.evaluate_each([g])[0, 3]


def test_gpu_within_f32_tolerance_of_cpu(tmp_path):
    gpu_adapter()
    gains, cases = reference("mrse_numpy.json")
    for start, alpha1 in cases:
        cpu = rise_pso.Evaluator(start=start, alpha1=alpha1, backend="cpu").evaluate(gains)
        ev = rise_pso.Evaluator(start=start, alpha1=alpha1, backend="gpu")
        assert (ev.backend, ev.precision) == ("gpu", "f32")
        got = ev.evaluate(gains)
        # The same as the CLI's GPU backend on the same adapter.
        want = cli_mrse(tmp_path, gains, "--backend", "gpu", "--start", start, "--alpha1", alpha1)
        assert got.tolist() == want
        # Where the reference tracks (MRSE < 1): f32 within the GPU tests' tolerance
        # (tests/gpu.rs: worst 5e-3, or 3x what f32-rounded inputs alone cause, ~1.6e-2).
        tracked = cpu < 1.0
        assert tracked.sum() >= 20
        rel = np.abs(got[tracked] - cpu[tracked]) / cpu[tracked]
        assert rel.max() <= 5e-2 and np.median(rel) <= 2e-4, (start, alpha1, rel.max())


def test_gil_is_released_while_evaluating():
    ev = rise_pso.Evaluator(backend="cpu", threads=1)
    rng = np.random.default_rng(1)
    gains = rng.uniform(0, 30, size=(400, 3))
    t0 = time.perf_counter()
    ev.evaluate(gains)
    alone = time.perf_counter() - t0
    box = {}
    t = threading.Thread(target=lambda: box.setdefault("r", ev.evaluate(gains)))
    ticks = 0
    t.start()
    while t.is_alive():
        ticks += 1
        time.sleep(0.001)
    t.join()
    assert box["r"].shape == (400,)
    # With the GIL held the loop above would not run at all while the engine works.
    assert ticks >= 0.3 * alone / 0.002, (ticks, alone)


def test_metrics_equal_cli_evaluate_metrics_on_a_real_arm():
    cfg = CONFIGS / "real-arm-1ms.toml"
    gains = [[25.32, 16.7, 29.3], [10.0, 3.0, 5.0], [30.0, 30.0, 30.0]]
    ev = rise_pso.Evaluator(cfg, backend="cpu", horizon=2.0)
    m = ev.metrics(gains)
    assert sorted(m) == ["max_e", "mrse", "peak_tau", "rms_tau", "tv_tau"]
    rows = cli_csv("evaluate", "--config", cfg, "--horizon", "2", "--backend", "cpu", "--metrics",
                   *[a for g in gains for a in ("--gains", ",".join(map(str, g)))])
    for k in m:
        assert m[k].shape == (3, 1)
        assert m[k][:, 0].tolist() == [r[k] for r in rows], k
    # The fitness is the MRSE here, and the torque never exceeds the 50 N m limit.
    assert ev.evaluate(gains).tolist() == m["mrse"][:, 0].tolist()
    assert (m["peak_tau"] <= 50.0).all()
    tr = ev.simulate(gains[0])
    assert abs(tr["tau"]).max() == m["peak_tau"][0, 0]
    assert tr["tv_tau"] == m["tv_tau"][0, 0]


def test_a_cost_with_chattering_weighs_the_metrics():
    cfg = {"controller": {"sample_period": 0.001}, "cost": {"mrse": 1.0, "tv_tau": 1e-4}}
    ev = rise_pso.Evaluator(cfg, backend="cpu", horizon=1.0)
    gains = [[25.32, 16.7, 29.3], [10.0, 3.0, 5.0]]
    m = ev.metrics(gains)
    assert ev.evaluate(gains).tolist() == (m["mrse"] + 1e-4 * m["tv_tau"])[:, 0].tolist()


def test_other_controllers_take_their_own_gains():
    gains = [[150.0, 30.0], [400.0, 20.0]]
    ev = rise_pso.Evaluator(controller="pd", backend="cpu", horizon=1.0)
    rows = cli_csv("evaluate", "--controller", "pd", "--horizon", "1", "--backend", "cpu",
                   "--gains", "150,30", "--gains", "400,20")
    assert ev.evaluate(gains).tolist() == [r["mrse"] for r in rows]
    assert ev.settings["controller"]["kind"] == "pd"
    with pytest.raises(ValueError, match=r"\(P, 2\) \(kp, kd\)"):
        ev.evaluate([[1.0, 2.0, 3.0]])
    best = rise_pso.tune(controller="smc-sat", particles=8, iterations=4, horizon=1.0, backend="cpu")
    assert sorted(best["gains"]) == ["eta", "k", "lambda", "phi"]
