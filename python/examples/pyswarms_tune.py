"""Tune the RISE gains with pyswarms' global-best PSO, rise-pso evaluating each swarm.

pyswarms hands the objective the whole swarm, shape (n_particles, 3): exactly what
Evaluator.evaluate takes, so the evaluator is the objective as it is.

    python pyswarms_tune.py            # the paper's sizes: 20 particles, 50 iterations, T = 10 s
    python pyswarms_tune.py --small    # seconds (also RISE_PSO_EXAMPLE_SMALL=1)
"""

import argparse
import os

import numpy as np
import pyswarms as ps

import rise_pso


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--small", action="store_true", default=os.environ.get("RISE_PSO_EXAMPLE_SMALL") == "1")
    p.add_argument("--backend", default="auto")
    a = p.parse_args()
    particles, iters, horizon = (8, 3, 0.5) if a.small else (20, 50, 10.0)

    ev = rise_pso.Evaluator(horizon=horizon, backend=a.backend)
    # The paper's box [0, 30]^3 and its constriction coefficients (Table 2).
    bounds = (np.zeros(3), np.full(3, 30.0))
    opt = ps.single.GlobalBestPSO(
        n_particles=particles,
        dimensions=3,
        options={"c1": 1.4962, "c2": 1.4962, "w": 0.7298},
        bounds=bounds,
    )
    cost, gains = opt.optimize(ev.evaluate, iters=iters, verbose=False)
    print(f"pyswarms on {ev.backend} ({ev.device}): ks, beta1, alpha2 = {np.round(gains, 4).tolist()}, MRSE = {cost:.6g}")
    assert np.isfinite(cost) and np.all((gains >= 0) & (gains <= 30))


if __name__ == "__main__":
    main()
