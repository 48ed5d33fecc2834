"""The record of a run: time-major arrays of poses, commands, measurements, beliefs.

:class:`SimulationResult` is what :func:`tt1d_ctrl.sim.simulation.simulate` returns
and what the steppers log into, allocated once per run (no per-step allocation).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.assembly.components import law_of
from tt1d_ctrl.sim.scenario import Scenario

__all__ = ["SimulationResult", "allocate"]


@dataclass(slots=True)
class SimulationResult:
    """Time-major record of a run (``n`` control steps, ``n + 1`` poses).

    Attributes
    ----------
    t : (n + 1,) s.  x : (n + 1, 3) true camera pose (m, m, rad).
    u : (n, 2) command executed by the robot (m/s, rad/s).
    N : (n, 8) measured normalised tensor (zeros where not ``determined``).
    determined : (n,) bool.  outputs, refs : (n, 2) controlled outputs and references
    (IB: xi; PB: estimated position, m).  s : (n, 2) IB sliding surfaces or PB
    tracking errors.  det : (n,) det of the IB decoupling matrix.  phase : (n,) int.
    law : (n, c) the law's own columns (its spec's ``columns``; NaN where it computed
    none).
    x_hat : (n + 1, 3) and sigma : (n + 1, 3) PB estimate and its standard deviations
    (None for IB).  nees, nis : (n,) PB filter consistency (nan before updates).
    tracking : dict, figures of the rendered camera's image chain (empty for the
    ideal sensor).  summary : dict, the run's figures (see :func:`summarize`).
    """

    scenario: Scenario
    t: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    N: NDArray[np.float64]
    determined: NDArray[np.bool_]
    outputs: NDArray[np.float64]
    refs: NDArray[np.float64]
    s: NDArray[np.float64]
    det: NDArray[np.float64]
    phase: NDArray[np.int_]
    law: NDArray[np.float64]
    x_hat: NDArray[np.float64] | None = None
    sigma: NDArray[np.float64] | None = None
    nis: NDArray[np.float64] | None = None
    nees: NDArray[np.float64] | None = None
    events: dict[str, float | None] = field(default_factory=dict)
    tracking: dict = field(default_factory=dict)
    stopped: str | None = None
    summary: dict = field(default_factory=dict)

    def truncate(self, steps: int) -> None:
        """Keep the first ``steps`` control steps (after a stop).

        In place: arrays of ``n + 1`` samples (``t``, ``x``, ...) keep ``steps + 1``
        rows, arrays of ``n`` steps keep ``steps`` rows.

        Parameters
        ----------
        steps : int
            Number of control steps to keep, ``0 <= steps <= n``.
        """
        n = self.u.shape[0]
        for f in fields(self):
            a = getattr(self, f.name)
            if isinstance(a, np.ndarray):
                setattr(
                    self, f.name, a[: steps + 1] if a.shape[0] == n + 1 else a[:steps]
                )


def allocate(sc: Scenario, n: int) -> SimulationResult:
    """A zeroed record of ``n`` control steps for the scenario's scheme.

    Parameters
    ----------
    sc : Scenario
        The run's scenario (kept in the record; its scheme sets the PB arrays).
    n : int
        Number of control steps.

    Returns
    -------
    SimulationResult
        Arrays of ``n`` steps and ``n + 1`` samples; the PB ones (``x_hat``,
        ``sigma``, ``nis``, ``nees``) only for ``scheme = "pb"``.
    """
    pb = sc.scheme == "pb"
    return SimulationResult(
        scenario=sc,
        t=np.zeros(n + 1),
        x=np.zeros((n + 1, 3)),
        u=np.zeros((n, 2)),
        N=np.zeros((n, 8)),
        determined=np.zeros(n, dtype=bool),
        outputs=np.zeros((n, 2)),
        refs=np.zeros((n, 2)),
        s=np.zeros((n, 2)),
        det=np.zeros(n),
        phase=np.zeros(n, dtype=int),
        law=np.full((n, len(law_of(sc).columns)), np.nan),
        x_hat=np.zeros((n + 1, 3)) if pb else None,
        sigma=np.zeros((n + 1, 3)) if pb else None,
        nis=np.full(n, np.nan) if pb else None,
        nees=np.full(n, np.nan) if pb else None,
    )
