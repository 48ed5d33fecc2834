"""Image-based two-step sliding-mode control on tensor outputs (paper §III).

First step (position), until ``t = tau`` (time since the run's start): the outputs
``xi = (N112 + N121, N212 + N221)`` track cosine references to zero with law (7),
``u = D^-1 (xi_d' - kappa sw(s) - lambda s)``, ``s = xi - xi_d``, where ``D`` is the
decoupling matrix with the corrected sign of D21 (theory §4, erratum E2). When
``|det D|`` falls below ``switch_det / T_N`` (near the singularity at the target
position) the law commutes, for the rest of the step, to the bounded law (8),
``u = (k_v sw(s1), -k_omega sw(s2 (N222 - N211)))``.

Second step (orientation), for ``t >= tau``: law (9), ``omega = lambda_omega N122 /
N112``, keeping the translational command ``v = k_v sw(s1)`` of (8).

That is the paper's law (``sims/paper_ib_sign.toml``). The package's settling
(:class:`IBParams`: ``settle_layer``, ``step2_distance``, ``step2_median``,
``phi1_source``) replaces ``v = k_v sign(s1)`` of (8) and (9) by ``k_v sat(q /
settle_layer)``, with ``q`` the target's forward distance in step 2, and takes the
median of the last step-2 measurements (docs/theory.md §4).

All derived quantities come from the generated ``ib_terms`` function.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.control.ib_params import IBParams
from tt1d_ctrl.control.references import cosine_reference
from tt1d_ctrl.control.switching import Switching
from tt1d_ctrl.conventions import I112, I122, I211, I222
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.functions import Evaluator

__all__ = [
    "IBParams",
    "Phase",
    "SlidingModeController",
    "SlidingModeState",
]


_D_INDEX = {"A": 1, "B": 2, "paper": 3}


class Phase:
    """Phases of the two-step law (integers, for time-major logs)."""

    BOOTSTRAP = 0  #: tensor not yet determined (camera 2 at camera 1)
    REACHING = 1  #: law (7)
    BOUNDED = 2  #: law (8), after the commutation
    ORIENTATION = 3  #: law (9) with v of (8)
    ALIGN = (
        4  #: turning towards the target first (optional, tt1d_ctrl.control.alignment)
    )
    POLAR = 5  #: the polar law (tt1d_ctrl.control.polar, theory §13)


@dataclass(frozen=True, slots=True)
class SlidingModeState:
    """What the controller computed at one step (for logs and analysis).

    ``xi`` outputs, ``ref`` references, ``ref_rate`` their rates, ``s`` sliding
    surfaces (all (2,)); ``det`` determinant of the decoupling matrix used; ``phase``.
    """

    xi: NDArray[np.float64]
    ref: NDArray[np.float64]
    ref_rate: NDArray[np.float64]
    s: NDArray[np.float64]
    det: float
    phase: int


class SlidingModeController:
    """The two-step sliding-mode controller of the image-based scheme.

    Parameters
    ----------
    params : IBParams
        Gains, timing, decoupling choice and switching function.
    ell : float
        Camera offset (m) used in the decoupling matrix (0 in the paper).

    Notes
    -----
    Call :meth:`start` once with the first determined tensor at time ``t_c`` (it
    fixes the references' start ``xi(t_c)``; they reach zero at ``tau`` whatever
    ``t_c``, so the first step ends at ``tau`` as in the paper), then
    :meth:`__call__` every control period with the run's time.
    """

    def __init__(self, params: IBParams, ell: float = 0.0) -> None:
        self.params = params
        self._terms = Evaluator("ib_terms")
        self._terms.inputs[1][...] = params.phi1
        self._terms.inputs[2][...] = params.T_N
        self._terms.inputs[3][...] = ell
        self._ell = ell
        self._d_out = _D_INDEX[params.decoupling]
        self._det_min = params.switch_det / params.T_N
        self._switch = Switching(
            params.switching, np.asarray(params.kappa), params.boundary_layer
        )
        self._lam = np.asarray(params.lam)
        self._dt = 1.0 / params.rate
        self.t0: float | None = None
        self.xi0 = np.zeros(2)
        self.switch_time: float | None = None
        self.step2_time: float | None = None
        self._recent: list[tuple[float, float]] = []  # step 2: (forward, N122/N112)

    def start(self, t: float, N: NDArray[np.float64]) -> None:
        """Start the references at time ``t`` (s) from the outputs of ``N`` (8,).

        Also resets the commutation and second-step times and the switching
        function's state.

        Parameters
        ----------
        t : float
            Time (s) of the first determined tensor, on the run's clock.
        N : ndarray, shape (8,)
            Normalised tensor ``T / T121`` at ``t``; its outputs ``xi`` start the
            references.

        Raises
        ------
        DegenerateGeometryError
            If ``t >= tau``: no time is left for the first step.
        """
        if t >= self.params.tau:
            raise DegenerateGeometryError(
                f"the tensor was first determined at t = {t:.3g} s, after the end of "
                f"the first step (tau = {self.params.tau} s): no time left to regulate"
            )
        self._terms.inputs[0][...] = N
        (xi, *_) = self._terms.run()
        self.t0 = t
        self.xi0 = xi.copy()
        self.switch_time = None
        self.step2_time = None
        self._switch.z[...] = 0.0
        self._recent.clear()

    def __call__(
        self, t: float, N: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], SlidingModeState]:
        """Command ``(v, omega)`` (m/s, rad/s) at time ``t`` (s) from ``N`` (8,).

        Law (7) while ``|det D|`` stays above ``switch_det / T_N``, then law (8) for
        the rest of the first step; law (9) with ``v`` of (8) from ``t = tau``.

        Parameters
        ----------
        t : float
            Time (s) since the run's start.
        N : ndarray, shape (8,)
            Normalised tensor ``T / T121`` measured at ``t``.

        Returns
        -------
        u : ndarray, shape (2,)
            ``(v, omega)`` in m/s and rad/s.
        state : SlidingModeState
            Outputs, references, sliding surfaces, ``det D`` and the phase.

        Raises
        ------
        RuntimeError
            If :meth:`start` was not called.
        DegenerateGeometryError
            If law (9) is singular (``N112 = 0``).
        """
        if self.t0 is None:
            raise RuntimeError("SlidingModeController.start() must be called first")
        p = self.params
        self._terms.inputs[0][...] = N
        out = self._terms.run()
        xi = out[0]
        D = out[self._d_out]
        ref, ref_rate = cosine_reference(t - self.t0, self.xi0, p.tau - self.t0)
        s = xi - ref
        det = float(D[0, 0] * D[1, 1] - D[0, 1] * D[1, 0])
        u = np.empty(2)
        d22 = N[I222] - N[I211]
        if t >= p.tau:
            if self.step2_time is None:
                self.step2_time = t
            if abs(N[I112]) < 1e-9:
                raise DegenerateGeometryError(
                    "law (9) is singular: N112 = 0 (cos phi2 = 0 or ty1 = 0, theory E7)"
                )
            if p.step2_distance == "forward":  # ty2 / T121, from D_A whatever D is
                if self._d_out == _D_INDEX["A"]:
                    det_a = det
                else:
                    A = out[_D_INDEX["A"]]
                    det_a = float(A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0])
                forward = -det_a * p.T_N - self._ell / p.T_N
            else:
                forward = s[0]
            self._recent.append((forward, N[I122] / N[I112]))
            del self._recent[: -p.step2_median]
            u[0] = p.k_v * self._v_unit(_median([f for f, _ in self._recent]))
            u[1] = p.lambda_omega * _median([r for _, r in self._recent])
            phase = Phase.ORIENTATION
        elif self.switch_time is not None or abs(det) < self._det_min:
            if self.switch_time is None:
                self.switch_time = t
            u[0] = p.k_v * self._v_unit(s[0])
            u[1] = -p.k_omega * self._switch.unit(np.array([s[1] * d22]))[0]
            phase = Phase.BOUNDED
        else:
            rhs = ref_rate + self._switch.term(s, self._dt) - self._lam * s
            u[0] = (D[1, 1] * rhs[0] - D[0, 1] * rhs[1]) / det
            u[1] = (D[0, 0] * rhs[1] - D[1, 0] * rhs[0]) / det
            phase = Phase.REACHING
        return u, SlidingModeState(xi.copy(), ref, ref_rate, s, det, phase)

    def set_phi1(self, phi1: float) -> None:
        """Use ``phi1`` (rad) as camera 1's heading from now on (theory §4).

        Parameters
        ----------
        phi1 : float
            Heading of camera 1 in the target's frame (rad), e.g. from
            :class:`~tt1d_ctrl.control.camera1_heading.Camera1Heading`.
        """
        self._terms.inputs[1][...] = phi1

    def _v_unit(self, q: float) -> float:
        """``sat(q / settle_layer)``, or the switching function's sign at width 0."""
        layer = self.params.settle_layer
        if layer > 0.0:
            return min(1.0, max(-1.0, q / layer))
        return float(self._switch.unit(np.array([q]))[0])


def _median(values: list[float]) -> float:
    """Median of a few numbers (pure Python: faster than NumPy for three)."""
    ordered = sorted(values)
    mid = len(ordered) // 2
    return ordered[mid] if len(ordered) % 2 else 0.5 * (ordered[mid - 1] + ordered[mid])
