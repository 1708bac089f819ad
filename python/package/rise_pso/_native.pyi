"""Type stubs of rise_pso, the rise-pso engine (Rust) from Python.

Errors: a refused setting, input or file is a ValueError, a device or system failure a
RuntimeError, each with the CLI's one-line message; Ctrl-C during tune/study/paper raises
KeyboardInterrupt between iterations.
"""

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

ConfigLike = Union[str, "os.PathLike[str]", Mapping[str, Any], None]
PathLike = Union[str, "os.PathLike[str]"]
GainsLike = npt.ArrayLike

class Evaluator:
    """Evaluates gain sets of the RISE controller on the configured arm (or on every plant of an
    uncertainty set), on the CPU in f64 or on the GPU (wgpu) in f32/f64.

    config: a TOML file's path, or a dict with the TOML's sections and keys; keyword arguments
    override it as the CLI's flags do. urdf, mjcf, tip: a robot from its URDF or MJCF file (chain from the
    root link to `tip`) instead of the paper's arm, on the CPU in f64; per_joint: its gains one
    per joint (rows of 3N values for RISE: ks_1..ks_N, beta1_1..beta1_N, alpha2_1..alpha2_N).
    backend: "auto", "cpu" or "gpu".
    """

    def __init__(
        self,
        config: ConfigLike = None,
        *,
        urdf: Optional[PathLike] = None,
        mjcf: Optional[PathLike] = None,
        tip: Optional[str] = None,
        per_joint: bool = False,
        start: Optional[str] = None,
        alpha1: Optional[float] = None,
        controller: Optional[str] = None,
        horizon: Optional[float] = None,
        dt: Optional[float] = None,
    integrator: Optional[str] = None,
        uncertainty: Optional[PathLike] = None,
        aggregate: Optional[str] = None,
        backend: str = "auto",
        precision: str | None = None,
        adapter: Optional[str] = None,
        threads: Optional[int] = None,
        shipped: bool = False,
    ) -> None: ...
    @property
    def shipped_gains(self) -> Optional[npt.NDArray[np.float64]]:
        """With shipped=True: the MJCF actuators' kp_1..kp_N, kv_1..kv_N (the position servo)."""
    def evaluate(self, gains: GainsLike) -> npt.NDArray[np.float64]:
        """Fitness of each row of `gains` (P, 3) or (P, 4) (alpha1 4th): shape (P,), inf = diverged."""
    def evaluate_each(self, gains: GainsLike) -> npt.NDArray[np.float64]:
        """MRSE of each gain set on each plant: shape (P, M), inf = diverged."""
    def metrics(self, gains: GainsLike) -> Dict[str, npt.NDArray[np.float64]]:
        """mrse, rms_tau, peak_tau, tv_tau, max_e of each gain set on each plant: (P, M) each."""
    def simulate(self, gains: GainsLike, plant: Optional[int] = None) -> Dict[str, Any]:
        """One run, recorded: arrays t (S+1,), q, qdot, q_des and qdot_des (the desired position and velocity), e1,
        tau (S+1, N joints), with sensor noise q_meas and qdot_meas (what the controller measured at its last
        sample), and the floats
        mrse, rms_tau, peak_tau, tv_tau, max_e."""
    @property
    def backend(self) -> str:
        """"cpu" or "gpu"."""
    @property
    def device(self) -> str:
        """The GPU adapter, or the CPU with its thread count."""
    @property
    def precision(self) -> str:
        """"f64" or "f32"."""
    @property
    def plants(self) -> int:
        """M, the plants each gain set is evaluated on."""
    @property
    def settings(self) -> Dict[str, Any]:
        """Every setting in force, as the TOML's sections and keys."""

def devices() -> List[Dict[str, Any]]:
    """The GPU adapters wgpu finds, best first (as `rise-pso devices --format json`)."""

def tune(
    config: ConfigLike = None,
    *,
    urdf: Optional[PathLike] = None,
    mjcf: Optional[PathLike] = None,
    tip: Optional[str] = None,
    per_joint: bool = False,
    start: Optional[str] = None,
    alpha1: Optional[float] = None,
    controller: Optional[str] = None,
    horizon: Optional[float] = None,
    dt: Optional[float] = None,
    integrator: Optional[str] = None,
    uncertainty: Optional[PathLike] = None,
    aggregate: Optional[str] = None,
    particles: Optional[int] = None,
    iterations: Optional[int] = None,
    lower: Optional[Sequence[float]] = None,
    upper: Optional[Sequence[float]] = None,
    vmax: Optional[float] = None,
    seed: int = 7,
    topology: Optional[str] = None,
    neighbors: Optional[int] = None,
    inertia_end: Optional[float] = None,
    boundary: Optional[str] = None,
    stall_iterations: Optional[int] = None,
    stall_tolerance: Optional[float] = None,
    verify_best: bool = False,
    tune_alpha1: bool = False,
    alpha1_bounds: Tuple[float, float] = (0.1, 30.0),
    backend: str = "auto",
    precision: str | None = None,
    adapter: Optional[str] = None,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """One PSO: what `rise-pso tune --format json` prints, as a dict (gains, best_cost, history...)."""

def export(
    tuned: Dict[str, Any] | str | os.PathLike[str],
    format: str,
    mjcf: Optional[PathLike] = None,
    controller: Optional[str] = None,
) -> str:
    """A tune result's law (or, with `controller`, a compare result's best of that controller) as `rise-pso export` writes it: format `ros2-control` (a
    joint_trajectory_controller parameter file), `mjcf` (the robot's MJCF with the tuned
    actuators; `mjcf`: another file to write them into) or `c` (a C99 header of the sampled law).
    `tuned`: the result as a dict or JSON text, or a path to a tune or compare JSON or to a
    study's folder (its best finished run)."""

def study(
    config: ConfigLike = None,
    *,
    runs: int,
    runs_per_batch: int = 64,
    out: Optional[PathLike] = None,
    resume: bool = False,
    urdf: Optional[PathLike] = None,
    mjcf: Optional[PathLike] = None,
    tip: Optional[str] = None,
    per_joint: bool = False,
    shard: Optional[str] = None,
    sweep: Optional[Mapping[str, Sequence[Any]]] = None,
    start: Optional[str] = None,
    alpha1: Optional[float] = None,
    controller: Optional[str] = None,
    horizon: Optional[float] = None,
    dt: Optional[float] = None,
    integrator: Optional[str] = None,
    uncertainty: Optional[PathLike] = None,
    aggregate: Optional[str] = None,
    particles: Optional[int] = None,
    iterations: Optional[int] = None,
    lower: Optional[Sequence[float]] = None,
    upper: Optional[Sequence[float]] = None,
    vmax: Optional[float] = None,
    seed: int = 7,
    topology: Optional[str] = None,
    neighbors: Optional[int] = None,
    inertia_end: Optional[float] = None,
    boundary: Optional[str] = None,
    stall_iterations: Optional[int] = None,
    stall_tolerance: Optional[float] = None,
    verify_best: bool = False,
    tune_alpha1: bool = False,
    alpha1_bounds: Tuple[float, float] = (0.1, 30.0),
    backend: str = "auto",
    precision: str | None = None,
    adapter: Optional[str] = None,
    threads: Optional[int] = None,
) -> Any:
    """Runs seeds seed..seed+runs-1: what `rise-pso study --format json` prints (a summary dict,
    or with `sweep` a list of {point, summary})."""

def compare(
    config: ConfigLike = None,
    *,
    controllers: str = "rise,smc-sat,smc,pd",
    runs: Optional[int] = None,
    test: Optional[PathLike] = None,
    out: Optional[PathLike] = None,
    urdf: Optional[PathLike] = None,
    mjcf: Optional[PathLike] = None,
    tip: Optional[str] = None,
    per_joint: bool = False,
    start: Optional[str] = None,
    alpha1: Optional[float] = None,
    horizon: Optional[float] = None,
    dt: Optional[float] = None,
    integrator: Optional[str] = None,
    uncertainty: Optional[PathLike] = None,
    aggregate: Optional[str] = None,
    particles: Optional[int] = None,
    iterations: Optional[int] = None,
    vmax: Optional[float] = None,
    seed: Optional[int] = None,
    topology: Optional[str] = None,
    neighbors: Optional[int] = None,
    inertia_end: Optional[float] = None,
    boundary: Optional[str] = None,
    stall_iterations: Optional[int] = None,
    stall_tolerance: Optional[float] = None,
    verify_best: bool = False,
    tune_alpha1: bool = False,
    alpha1_bounds: Sequence[float] = (0.1, 30.0),
    backend: str = "auto",
    precision: str | None = None,
    adapter: Optional[str] = None,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """Every controller tuned alike and compared: `rise-pso compare --format json` as a dict
    (runs 10 and seed 7 unless given)."""

def paper(
    seed: int = 7,
    *,
    alpha1: Optional[float] = None,
    out: Optional[PathLike] = None,
    backend: str = "auto",
    precision: str | None = None,
    adapter: Optional[str] = None,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """The paper's Tables 2 and 3 and the sensitivity table: what `rise-pso paper --format json`
    prints, as a dict."""
