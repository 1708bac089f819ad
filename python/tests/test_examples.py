"""The examples run, at their small size."""

import os
import pathlib
import subprocess
import sys

import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.py")))
def test_example_runs(tmp_path, name):
    env = {**os.environ, "RISE_PSO_EXAMPLE_SMALL": "1", "MPLBACKEND": "Agg"}
    r = subprocess.run(
        [sys.executable, str(EXAMPLES / name), "--small", "--backend", "cpu"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip(), "the example printed nothing"
    if name == "study_plot.py":
        png = tmp_path / "study-median.png"
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_there_are_three_examples():
    assert {p.name for p in EXAMPLES.glob("*.py")} >= {"pyswarms_tune.py", "scipy_de.py", "study_plot.py"}
