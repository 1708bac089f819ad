"""rise-pso: tune a serial robot arm's feedback controller (RISE, PD, sliding modes, MuJoCo's
position servo) by particle swarm optimization, for the paper's 3-DOF arm or any arm read from a
URDF or MJCF file. The engine is Rust (`rise_pso._native`); `rise_pso.mujoco` runs tuned gains
inside MuJoCo (PyPI `mujoco`, an optional dependency: `pip install rise-pso[mujoco]`).

Errors: a refused setting, input or file is a ValueError, a device or system failure a
RuntimeError, each with the CLI's one-line message; Ctrl-C during tune/study/paper raises
KeyboardInterrupt between iterations.
"""

from ._native import *  # noqa: F401,F403
from ._native import __version__  # noqa: F401
from . import mujoco  # noqa: F401  (imports the PyPI `mujoco` only when a rollout runs)
