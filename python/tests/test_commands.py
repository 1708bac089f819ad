"""tune, study and paper return what the CLI prints with --format json, parsed."""

import json
import math
import os
import signal
import threading
import time

import pytest

import rise_pso
from conftest import CONFIGS, DATA, cli_json, gpu_adapter
from test_errors import refused

SMALL = dict(particles=8, iterations=5, horizon=1.0)
SMALL_FLAGS = ["--particles", "8", "--iterations", "5", "--horizon", "1"]


def test_tune_equals_cli():
    got = rise_pso.tune(seed=7, backend="cpu", **SMALL)
    want = cli_json("tune", "--seed", "7", "--backend", "cpu", *SMALL_FLAGS)
    assert got == want
    assert len(got["history"]) == 5 and got["best_cost"] == got["history"][-1]
    assert got["seed"] == 7 and got["backend"] == "cpu"


def test_one_shape_for_every_robot():
    """The paper's arm and a URDF robot (its twin, tests/data/urdf/paper_arm.urdf) give the same
    keys: gains by name in the law's order, a robot, metrics on the nominal plant."""
    urdf = str(DATA / "urdf" / "paper_arm.urdf")
    small = dict(particles=4, iterations=2, horizon=0.2, backend="cpu")
    paper, chain = rise_pso.tune(**small), rise_pso.tune(urdf=urdf, **small)
    assert paper.keys() == chain.keys()
    assert list(paper["gains"]) == list(chain["gains"]) == ["ks", "beta1", "alpha2"]
    assert paper["robot"].keys() == chain["robot"].keys()
    assert (paper["robot"]["model"], chain["robot"]["model"]) == ("closed-form", "urdf")
    assert paper["metrics"].keys() == chain["metrics"].keys()
    robust = dict(small, uncertainty=str(CONFIGS / "uncertainty-train.toml"))
    assert "metrics_per_plant" in rise_pso.tune(**robust)
    a = rise_pso.Evaluator(backend="cpu", horizon=0.01).simulate([10.0, 1.0, 5.0])
    b = rise_pso.Evaluator(urdf=urdf, backend="cpu", horizon=0.01).simulate([10.0, 1.0, 5.0])
    assert a.keys() == b.keys()
    assert a["q_des"].shape == b["q_des"].shape == (11, 3)


@pytest.mark.parametrize(
    "kwargs,flags",
    [
        (dict(seed=3, start="trajectory", alpha1=2.0), ["--seed", "3", "--start", "trajectory", "--alpha1", "2"]),
        (dict(lower=[1, 1, 1], upper=[20, 20, 20], vmax=2.0), ["--lower", "1,1,1", "--upper", "20,20,20", "--vmax", "2"]),
        (dict(topology="ring", neighbors=2, boundary="reflect", inertia_end=0.4),
         ["--topology", "ring", "--neighbors", "2", "--boundary", "reflect", "--inertia-end", "0.4"]),
        (dict(stall_iterations=2, stall_tolerance=0.5), ["--stall-iterations", "2", "--stall-tolerance", "0.5"]),
        (dict(tune_alpha1=True, alpha1_bounds=(1, 4)), ["--tune-alpha1", "--alpha1-bounds", "1,4"]),
        (dict(uncertainty=CONFIGS / "uncertainty-train.toml", aggregate="mean+1std"),
         ["--uncertainty", str(CONFIGS / "uncertainty-train.toml"), "--aggregate", "mean+1std"]),
        (dict(threads=1), ["--threads", "1"]),
    ],
    ids=["scenario", "box", "ring", "stall", "alpha1", "uncertainty", "threads"],
)
def test_tune_settings_equal_cli_flags(kwargs, flags):
    got = rise_pso.tune(backend="cpu", **SMALL, **kwargs)
    want = cli_json("tune", "--backend", "cpu", *SMALL_FLAGS, *flags)
    assert got == want


def test_tune_config_dict_equals_config_file(tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text('[scenario]\nhorizon = 0.5\n[pso]\nparticles = 6\niterations = 4\nvmax = 2.5\n')
    want = cli_json("tune", "--backend", "cpu", "--config", str(toml), "--iterations", "3")
    d = {"scenario": {"horizon": 0.5}, "pso": {"particles": 6, "iterations": 4, "vmax": 2.5}}
    assert rise_pso.tune(d, backend="cpu", iterations=3) == want
    assert rise_pso.tune(toml, backend="cpu", iterations=3) == want


def test_tune_on_the_gpu_equals_cli():
    gpu_adapter()
    got = rise_pso.tune(backend="gpu", verify_best=True, **SMALL)
    want = cli_json("tune", "--backend", "gpu", "--verify-best", *SMALL_FLAGS)
    assert got == want
    assert got["precision"] == "f32" and "best_cost_f64" in got


def test_paper_equals_cli_at_the_papers_sizes():
    got = rise_pso.paper(seed=7, backend="cpu")
    want = cli_json("paper", "--seed", "7", "--backend", "cpu")
    assert got == want
    assert [r["start"] for r in got["rows"]] == ["zero", "trajectory"]
    assert all(len(r["history"]) == 50 for r in got["rows"])
    assert len(got["sensitivity"]) == 8


def test_paper_out_writes_the_cli_files(tmp_path):
    got = rise_pso.paper(seed=2, alpha1=2.0, backend="cpu", out=tmp_path / "p", threads=1)
    assert json.loads((tmp_path / "p" / "paper.json").read_text()) == got
    for f in ["table3.csv", "history.csv", "table.txt", "fig3-history.png"]:
        assert (tmp_path / "p" / f).is_file(), f


STUDY = dict(runs=5, particles=6, iterations=4, horizon=0.5, seed=11, runs_per_batch=2)
STUDY_FLAGS = ["--runs", "5", "--particles", "6", "--iterations", "4", "--horizon", "0.5",
               "--seed", "11", "--runs-per-batch", "2"]


def test_study_equals_cli(tmp_path):
    got = rise_pso.study(backend="cpu", **STUDY)
    want = cli_json("study", "--backend", "cpu", *STUDY_FLAGS)
    assert got == want
    assert got["runs"] == 5 and len(got["results"]) == 5
    # With out: the same summary, and the CLI's files.
    out = tmp_path / "s"
    assert rise_pso.study(backend="cpu", out=out, **STUDY) == want
    assert json.loads((out / "summary.json").read_text()) == want
    assert len((out / "runs.jsonl").read_text().splitlines()) == 5
    # A second study into the same folder is refused unless resumed.
    refused(ValueError, rise_pso.study, backend="cpu", out=out, **STUDY)
    assert rise_pso.study(backend="cpu", out=out, resume=True, **STUDY) == want


def test_study_sweep_and_shard_equal_cli():
    got = rise_pso.study(backend="cpu", sweep={"alpha1": [1, 5], "start": ["zero", "trajectory"]}, **STUDY)
    want = cli_json("study", "--backend", "cpu", *STUDY_FLAGS, "--sweep", "alpha1=1,5",
                    "--sweep", "start=zero,trajectory")
    assert got == want and len(got) == 4
    assert rise_pso.study(backend="cpu", sweep=["alpha1=1,5"], **STUDY) == cli_json(
        "study", "--backend", "cpu", *STUDY_FLAGS, "--sweep", "alpha1=1,5")
    got = rise_pso.study(backend="cpu", shard="1/2", **STUDY)
    assert got == cli_json("study", "--backend", "cpu", *STUDY_FLAGS, "--shard", "1/2")
    assert [r["run"] for r in got["results"]] == [1, 3]


def test_gil_is_released_during_tune():
    box = {}
    t = threading.Thread(target=lambda: box.setdefault("r", rise_pso.tune(
        backend="cpu", particles=20, iterations=10, horizon=2.0, threads=1)))
    ticks = 0
    t0 = time.perf_counter()
    t.start()
    while t.is_alive():
        ticks += 1
        time.sleep(0.001)
    t.join()
    elapsed = time.perf_counter() - t0
    assert len(box["r"]["history"]) == 10
    assert ticks >= 0.3 * elapsed / 0.002, (ticks, elapsed)


def interrupt_after(seconds):
    """Sends SIGINT to this (the main) thread after `seconds`, from another thread."""
    main = threading.main_thread().ident

    def fire():
        time.sleep(seconds)
        signal.pthread_kill(main, signal.SIGINT)

    t = threading.Thread(target=fire, daemon=True)
    t.start()
    return t


@pytest.mark.skipif(not hasattr(signal, "pthread_kill"), reason="needs signal.pthread_kill")
@pytest.mark.parametrize("what", ["study", "tune"])
def test_keyboard_interrupt_stops_a_long_run(what):
    # Minutes of work unless stopped: 2,000 runs, or one PSO of 100,000 iterations.
    long = {
        "study": lambda: rise_pso.study(backend="cpu", runs=2000, runs_per_batch=8, horizon=2.0),
        "tune": lambda: rise_pso.tune(backend="cpu", iterations=100_000, horizon=2.0),
    }[what]
    interrupt_after(1.0)
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        long()
    assert time.perf_counter() - t0 < 30
    # Python and the package go on working.
    assert rise_pso.tune(backend="cpu", particles=4, iterations=2, horizon=0.1)["history"]


BAD_TUNE = [
    dict(particles=0),
    dict(particles=99999999999),
    dict(particles=-3),
    dict(iterations=0),
    dict(seed=-1),
    dict(seed=2**100),
    dict(lower=[1, 2, 3], upper=[0, 0, 0]),
    dict(lower=[1, 2]),
    dict(upper=[1, 2, 3, 4]),
    dict(lower=[math.nan, 0, 0]),
    dict(vmax=0),
    dict(vmax=-1),
    dict(topology="ring", neighbors=0),
    dict(topology="star"),
    dict(boundary="wrap"),
    dict(stall_iterations=0),
    dict(inertia_end=math.nan),
    dict(tune_alpha1=True, alpha1_bounds=(4, 1)),
    dict(tune_alpha1=True, alpha1_bounds=(1,)),
    dict(tune_alpha1=True, alpha1_bounds=(math.nan, 2)),
    dict(dt=0.003),
    dict(alpha1=0),
    dict(backend="quantum"),
    dict(threads=0),
    dict(config="/no/such/config.toml"),
]


@pytest.mark.parametrize("kwargs", BAD_TUNE, ids=[str(k) for k in BAD_TUNE])
def test_bad_tune_settings_are_value_errors(kwargs):
    refused(ValueError, rise_pso.tune, **{"backend": "cpu", "iterations": 2, **kwargs})


@pytest.mark.parametrize(
    "kwargs",
    [dict(runs=0), dict(runs=5, runs_per_batch=0), dict(runs=5, shard="3/2"), dict(runs=5, shard="x"),
     dict(runs=5, sweep={"gravity": [1, 2]}), dict(runs=5, sweep={"alpha1": []}), dict(runs=5, sweep=["alpha1"]),
     dict(runs=5, sweep={"particles": [1.5]}), dict(runs=5, resume=True),
     dict(runs=2**64, seed=1), dict(runs=-1), dict(runs=5, particles=0)],
)
def test_bad_study_settings_are_value_errors(kwargs):
    refused(ValueError, rise_pso.study, **{"backend": "cpu", "iterations": 2, "horizon": 0.1, **kwargs})


def test_bad_paper_settings_are_value_errors(tmp_path):
    refused(ValueError, rise_pso.paper, alpha1=0, backend="cpu")
    refused(ValueError, rise_pso.paper, seed=-1, backend="cpu")
    f = tmp_path / "plain"
    f.write_text("x")
    refused(ValueError, rise_pso.paper, backend="cpu", out=f / "sub")


def test_study_needs_runs():
    with pytest.raises(TypeError):
        rise_pso.study(backend="cpu")  # runs is required, as --runs is


if os.environ.get("RISE_PSO_REQUIRE_GPU") == "1":

    def test_gpu_is_required_and_found():
        assert rise_pso.devices()


def test_compare_equals_cli(tmp_path):
    kw = dict(controllers="rise,pd", runs=2, seed=3, **SMALL)
    got = rise_pso.compare(backend="cpu", **kw)
    want = cli_json("compare", "--backend", "cpu", "--controllers", "rise,pd", "--runs", "2",
                    "--seed", "3", *SMALL_FLAGS)
    assert got == want
    # A dict config reaches every kind, as --config does.
    cfg = {"controller": {"sample_period": 0.002}}
    assert rise_pso.compare(cfg, backend="cpu", **kw) != got
    out = tmp_path / "c"
    rise_pso.compare(backend="cpu", out=out, **kw)
    assert json.loads((out / "compare.json").read_text()) == want
    refused(ValueError, rise_pso.compare, controllers="rise,lqr", backend="cpu")
