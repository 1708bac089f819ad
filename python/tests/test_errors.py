"""What the CLI refuses, the package refuses: ValueError (settings, inputs, files) or
RuntimeError (device, system) with the CLI's one-line message, and never a Rust panic."""

import numpy as np
import pytest

import rise_pso
from conftest import gpu_adapter


def refused(exc, f, *args, **kwargs):
    """f(*args, **kwargs) must raise `exc` with a one-line message; a PanicException (a Rust
    panic reaching Python, a BaseException) fails the test."""
    try:
        f(*args, **kwargs)
    except BaseException as e:  # noqa: B036 - PanicException derives from BaseException
        assert type(e).__name__ != "PanicException", f"panic: {e}"
        assert isinstance(e, exc), f"{type(e).__name__}: {e}"
        msg = str(e)
        assert msg and "\n" not in msg, repr(msg)
        return msg
    pytest.fail(f"{f.__name__}{args}{kwargs} was accepted")


@pytest.fixture(scope="module")
def ev():
    return rise_pso.Evaluator(backend="cpu", horizon=0.1)


BAD_GAINS = {
    "(1, 2)": [[1, 2]],
    "(1, 5)": [[1, 2, 3, 4, 5]],
    "(3,)": [1.0, 2.0, 3.0],
    "(2, 2)": np.ones((2, 2)),
    "(2, 5)": np.ones((2, 5)),
    "3-D": np.ones((2, 3, 1)),
    "3-D (1, 2, 3)": np.ones((1, 2, 3)),
    "empty (0, 3)": np.empty((0, 3)),
    "empty (0,)": np.empty((0,)),
    "empty list": [],
    "scalar": 3.0,
    "nan": [[np.nan, 1, 1]],
    "inf": [[1, np.inf, 1]],
    "-inf alpha1": [[1, 1, 1, -np.inf]],
    "strings": [["1", "x", "3"]],
    "numeric strings": np.array([["1", "2", "3"]]),
    "object": np.array([[1, 2, object()]], dtype=object),
    "object numbers": np.array([[1.0, 2.0, 3.0]], dtype=object),
    "complex": np.ones((2, 3), dtype=complex),
    "bool": np.ones((2, 3), dtype=bool),
    "None": None,
    "dict": {"ks": 1},
    "str": "1,2,3",
    "ragged": [[1, 2, 3], [1, 2]],
    "datetime": np.array([["2020-01-01"] * 3], dtype="datetime64[D]"),
}


@pytest.mark.parametrize("name", list(BAD_GAINS))
def test_bad_gains_are_value_errors(ev, name):
    g = BAD_GAINS[name]
    msg = refused(ValueError, ev.evaluate, g)
    assert msg.startswith("invalid input: "), msg
    refused(ValueError, ev.evaluate_each, g)


@pytest.mark.parametrize("g", [[1, 2], [1, 2, 3, 4, 5], [[1, 2, 3]], [np.nan, 1, 1], [], "x", None])
def test_bad_simulate_gains(ev, g):
    refused(ValueError, ev.simulate, g)


SETTINGS = [
    {"dt": 0},
    {"dt": -0.001},
    {"dt": 11},
    {"dt": float("nan")},
    {"dt": 0.003},
    {"horizon": 0},
    {"horizon": -5},
    {"horizon": float("inf")},
    {"alpha1": 0},
    {"alpha1": -1},
    {"alpha1": float("nan")},
    {"start": "sideways"},
    {"aggregate": "mean"},  # no uncertainty set
    {"aggregate": "median"},
    {"backend": "quantum"},
    {"precision": "f16"},
    {"threads": 0},
    {"threads": 1025},
    {"threads": 100000},
    {"threads": -1},
    {"threads": 2**70},
    {"uncertainty": "/no/such/uncertainty.toml"},
    {"config": "/no/such/config.toml"},
    {"config": {"robot": {"mass": [1.0, 2.0, 3.0]}}},
    {"config": {"robot": {"masses": [1.0, -2.0, 3.0]}}},
    {"config": {"robot": {"masses": [1.0, 2.0]}}},
    {"config": {"nonsense": {}}},
    {"config": {"controller": {"alpha1": None}}},
    {"config": {"controller": {"alpha1": "five"}}},
    {"config": {"controller": {"alpha1": object()}}},
    {"config": {"scenario": {"dt": float("nan")}}},
]


@pytest.mark.parametrize("kwargs", SETTINGS, ids=[str(s) for s in SETTINGS])
def test_bad_settings_are_value_errors(kwargs):
    msg = refused(ValueError, rise_pso.Evaluator, **{"backend": "cpu", **kwargs})
    if "config" in kwargs and isinstance(kwargs["config"], str):
        assert kwargs["config"] in msg  # the message names the path, as the CLI's does


def test_bad_config_files(tmp_path):
    for name, text, named in [
        ("bad.toml", "[robot]\nmasses = [1.0, 2.0\n", True),
        ("unknown.toml", "[robot]\nmass = [1.0, 2.0, 3.0]\n", True),
        ("neg.toml", "[robot]\nmasses = [1.0, -2.0, 3.0]\n", False),
    ]:
        p = tmp_path / name
        p.write_text(text)
        msg = refused(ValueError, rise_pso.Evaluator, p, backend="cpu")
        # A file that does not parse is named, as the CLI names it.
        assert (str(p) in msg) == named, msg
    refused(ValueError, rise_pso.Evaluator, tmp_path, backend="cpu")  # a directory
    refused(TypeError, rise_pso.Evaluator, 3, backend="cpu")


def test_bad_plants(tmp_path):
    ev = rise_pso.Evaluator(backend="cpu", horizon=0.1)
    refused(ValueError, ev.simulate, [1, 1, 1], plant=0)  # no uncertainty set
    from conftest import CONFIGS

    ev = rise_pso.Evaluator(backend="cpu", horizon=0.1, uncertainty=CONFIGS / "uncertainty-train.toml")
    refused(ValueError, ev.simulate, [1, 1, 1], plant=16)
    refused(ValueError, ev.simulate, [1, 1, 1], plant=-1)
    refused(ValueError, ev.simulate, [1, 1, 1], plant=True)


def test_gpu_refusals():
    gpu_adapter()
    # An adapter that is not there is a device error.
    refused(RuntimeError, rise_pso.Evaluator, backend="gpu", adapter="no such adapter")


def test_errors_keep_the_evaluator_usable(ev):
    refused(ValueError, ev.evaluate, [[np.nan, 1, 1]])
    assert ev.evaluate([[1, 1, 1]]).shape == (1,)


@pytest.mark.parametrize("cfg", [
    {"controller": {"torque_limit": [50.0, 0.0, 50.0]}},
    {"controller": {"sample_period": 0.0015}},
    {"scenario": {"noise": {"q": [1e-3, 1e-3, 1e-3]}}},
    {"cost": {"mrse": 0.0}},
    {"cost": {"tv_tau": -1.0}},
    {"controller": {"anti_windup": "conditional"}},
])
def test_bad_real_arm_settings_are_value_errors(cfg):
    refused(ValueError, rise_pso.Evaluator, cfg, backend="cpu")
