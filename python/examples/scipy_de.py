"""Tune the RISE gains with scipy's differential evolution, rise-pso evaluating each generation.

With vectorized=True scipy passes the whole population as shape (3, S); Evaluator.evaluate
takes (S, 3), hence the transpose. (Polishing calls the objective on one point at a time, so it
is off here; L-BFGS-B gains little on a box-bounded, kinked MRSE anyway.)

    python scipy_de.py            # popsize 15 x 3 dims, 30 generations, T = 10 s
    python scipy_de.py --small    # seconds (also RISE_PSO_EXAMPLE_SMALL=1)
"""

import argparse
import os

import numpy as np
from scipy.optimize import differential_evolution

import rise_pso


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--small", action="store_true", default=os.environ.get("RISE_PSO_EXAMPLE_SMALL") == "1")
    p.add_argument("--backend", default="auto")
    a = p.parse_args()
    popsize, maxiter, horizon = (3, 3, 0.5) if a.small else (15, 30, 10.0)

    ev = rise_pso.Evaluator(horizon=horizon, backend=a.backend)
    r = differential_evolution(
        lambda x: ev.evaluate(x.T),
        bounds=[(0.0, 30.0)] * 3,
        vectorized=True,
        updating="deferred",
        popsize=popsize,
        maxiter=maxiter,
        polish=False,
        seed=7,
    )
    print(f"scipy DE on {ev.backend} ({ev.device}): ks, beta1, alpha2 = {np.round(r.x, 4).tolist()}, MRSE = {r.fun:.6g} after {r.nit} generations")
    assert np.isfinite(r.fun)


if __name__ == "__main__":
    main()
