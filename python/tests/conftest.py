"""Shared helpers: the CLI binary the package is compared with, and the reference gain sets."""

import csv
import io
import json
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
DATA = REPO / "tests" / "data"
CONFIGS = REPO / "configs"


def cli_path() -> pathlib.Path:
    """The rise-pso binary: $RISE_PSO_BIN, else target/release/rise-pso (cargo build --release)."""
    p = pathlib.Path(os.environ.get("RISE_PSO_BIN", REPO / "target" / "release" / "rise-pso"))
    return p if p.is_absolute() else REPO / p


def cli(*args: str) -> str:
    """Runs the CLI, which must succeed, and returns its stdout."""
    exe = cli_path()
    if not exe.is_file():
        pytest.fail(f"{exe} is missing: run `cargo build --release` first (or set RISE_PSO_BIN)")
    r = subprocess.run([str(exe), "--quiet", *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, f"rise-pso {' '.join(map(str, args))}: {r.stderr}"
    return r.stdout


def cli_json(*args: str):
    return json.loads(cli(*args, "--format", "json"))


def cli_csv(*args: str) -> list:
    """The CLI's CSV output as a list of dicts of floats (Python's float() round-trips)."""
    rows = csv.DictReader(io.StringIO(cli(*args)))
    return [{k: float(v) for k, v in r.items()} for r in rows]


def reference(name: str):
    """A reference file's gain sets and its (start, alpha1) cases."""
    d = json.loads((DATA / name).read_text())
    cases = []
    for key in d["values"]:
        start, alpha = key.split("/")
        cases.append(("trajectory" if "trajectory" in start else "zero", float(alpha.split("=")[1])))
    return d["gains"], cases


def gpu_adapter():
    """The first adapter wgpu finds, or a skip (a failure with RISE_PSO_REQUIRE_GPU=1)."""
    import rise_pso

    found = rise_pso.devices()
    if not found:
        if os.environ.get("RISE_PSO_REQUIRE_GPU") == "1":
            pytest.fail("RISE_PSO_REQUIRE_GPU=1 but no GPU adapter was found")
        pytest.skip("no GPU adapter (install mesa-vulkan-drivers for lavapipe)")
    return found[0]


def write_gains(path: pathlib.Path, gains) -> pathlib.Path:
    with open(path, "w") as f:
        f.write("ks,beta1,alpha2\n")
        for g in gains:
            f.write(",".join(repr(float(x)) for x in g) + "\n")
    return path
