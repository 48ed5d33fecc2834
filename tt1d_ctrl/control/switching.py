"""Switching functions of the sliding-mode laws: the paper's sign and two smoother ones.

* ``"sign"``: ``sign(s)``, the discontinuous law of the paper; chatters when the
  commands are sampled (10 Hz).
* ``"saturation"``: boundary layer, ``sat(s / width)``: linear inside ``|s| < width``.
* ``"super_twisting"``: the second-order sliding mode of Levant,
  ``-alpha sqrt|s| sign(s) + z`` with ``z' = -beta sign(s)``: continuous command,
  finite-time convergence of ``s`` and ``s'``. The gains follow the usual rule from
  a bound ``L`` of the perturbation (here the law's ``kappa``): ``alpha = 1.5
  sqrt(L)``, ``beta = 1.1 L``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["Switching"]

KINDS = ("sign", "saturation", "super_twisting")


class Switching:
    """Robust term ``-kappa * sw(s)`` of a sliding-mode law, with its state.

    Parameters
    ----------
    kind : {"sign", "saturation", "super_twisting"}
        The switching function.
    kappa : ndarray, shape (m,)
        Gains (units of ``s`` per second).
    width : float
        Boundary-layer width for ``"saturation"`` (units of ``s``).
    """

    def __init__(self, kind: str, kappa: NDArray[np.float64], width: float) -> None:
        if kind not in KINDS:
            raise ValueError(
                f"switching = {kind!r}: expected one of {', '.join(KINDS)}"
            )
        self.kind = kind
        self.kappa = np.asarray(kappa, dtype=float)
        self.width = float(width)
        self.z = np.zeros_like(self.kappa)

    def unit(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        """The memoryless switching function: ``sign(s)`` or ``sat(s / width)``.

        Parameters
        ----------
        s : ndarray, shape (m,)
            Sliding surfaces.

        Returns
        -------
        ndarray, shape (m,)
            ``sign(s)`` for ``"sign"``; ``sat(s / width)``, in [-1, 1], for
            ``"saturation"`` and ``"super_twisting"``. No state is changed.
        """
        if self.kind == "sign":
            return np.sign(s)
        return np.clip(s / self.width, -1.0, 1.0)

    def term(self, s: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """Robust term to add to ``s'`` (a decrease of ``|s|``), advancing ``dt`` s.

        Parameters
        ----------
        s : ndarray, shape (m,)
            Sliding surfaces.
        dt : float
            Time step (s) over which the super-twisting integrator ``z`` advances
            (explicit Euler); unused by the memoryless kinds.

        Returns
        -------
        ndarray, shape (m,)
            ``-kappa * unit(s)``, or for ``"super_twisting"``
            ``-alpha sqrt|s| sign(s) + z`` with ``z`` before this step (units of
            ``s`` per second).
        """
        if self.kind != "super_twisting":
            return -self.kappa * self.unit(s)
        alpha, beta = 1.5 * np.sqrt(self.kappa), 1.1 * self.kappa
        out = -alpha * np.sqrt(np.abs(s)) * np.sign(s) + self.z
        self.z = self.z - beta * np.sign(s) * dt
        return out
