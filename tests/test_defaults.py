"""The package's defaults are the best measured configuration.

A scenario that sets only the scheme, the start, the bearing noise and the
tolerances gets the defaults of every component's parameters. From 12 random starts
in front of the target (x in [-1, 1] m, y in [-2, -1] m, phi in [-30, 30] deg, 0.2
deg noise), judged by the envelope over the last second within 3 cm / 2 deg.
"""

from __future__ import annotations

import numpy as np
import pytest

from tt1d_ctrl.sim.scenario_io import parse_scenario
from tt1d_ctrl.sim.simulation import simulate

DURATION = {"ib": 14.0, "pb": 40.0}


def _starts(n: int = 12) -> list[tuple[float, float, float]]:
    rng = np.random.default_rng(12)
    return [
        (rng.uniform(-1, 1), rng.uniform(-2, -1), rng.uniform(-30, 30))
        for _ in range(n)
    ]


def _minimal(scheme: str, x0: tuple[float, float, float], seed: int):
    robot = {"x0": list(x0)} | ({"ell_m": 0.1} if scheme == "pb" else {})
    return parse_scenario(
        {
            "scheme": scheme,
            "duration_s": DURATION[scheme],
            "seed": seed,
            "robot": robot,
            "sensor": {"noise_deg": 0.2},
            "tolerances": {"position_m": 0.03, "orientation_deg": 2.0},
        }
    )


#: Measured with the defaults: PB 12 of 12 (the defaults before the verification
#: issue: 3); IB 12 of 12 with the polar law (theory §13; worst 0.88 cm, 0.06 deg).
#: The sliding-mode law with its settling brought 9 (2 stop where the equiangular
#: spiral of law (7) crosses T121 = 0, 1 ends 4.9 cm away), the printed law 4.
REQUIRED = {"pb": 12, "ib": 12}


@pytest.mark.parametrize("scheme", ["pb", "ib"])
def test_defaults_from_random_starts(scheme):
    results = []
    for seed, x0 in enumerate(_starts()):
        res = simulate(_minimal(scheme, x0, seed))
        results.append((x0, res.summary["converged"], res.stopped))
    converged = sum(ok for _, ok, _ in results)
    assert converged >= REQUIRED[scheme], results
