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

from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.control.references import cosine_reference
from tt1d_ctrl.control.switching import Switching
from tt1d_ctrl.conventions import I112, I122, I211, I222
from tt1d_ctrl.errors import DegenerateGeometryError
from tt1d_ctrl.functions import Evaluator
from tt1d_ctrl.params import DEG, check_fields, key

__all__ = [
    "SLIDING_ONLY",
    "IBParams",
    "Phase",
    "SlidingModeController",
    "SlidingModeState",
    "unused_settings",
]


@dataclass(frozen=True, slots=True)
class IBParams:
    """Image-based two-step sliding-mode scheme (paper §III, theory §4, §12).

    ``rate`` controller rate (Hz); ``tau`` duration of the first step (s); ``kappa``,
    ``lam`` gains of law (7); ``T_N`` positive stand-in for the metric normaliser (m);
    ``phi1_source``: "recovered" (camera 1's heading from the tensor by pose recovery,
    :mod:`tt1d_ctrl.control.camera1_heading`, the default) or "given" (``phi1``, rad;
    the paper sets 0);
    ``decoupling``: "A" (constant normaliser), "B" (current T121), "paper" (eq. (6) as
    printed, wrong D21); ``switch_det``: commute to law (8) when |det D| < switch_det /
    T_N; ``k_v`` (m/s), ``k_omega`` (rad/s) gains of (8); ``lambda_omega`` (1/s) of
    (9); ``switching``: "sign" (the paper), "saturation" (boundary layer of width
    ``boundary_layer``) or "super_twisting"; ``bootstrap_v`` (m/s) forward speed while
    the tensor is not yet determined (camera 2 at camera 1); ``align`` (an extension
    of the paper, :mod:`tt1d_ctrl.control.alignment`): turn in place towards the target,
    at ``align_gain`` (1/s) on its bearing, before law (7) starts.

    Settling (the package's defaults; ``settle_layer = 0``, ``step2_distance =
    "xi1"``, ``step2_median = 1`` and ``phi1_source = "given"`` with ``phi1 = 0`` are
    the paper's law): ``v`` of laws (8) and (9) is ``k_v sat(q / settle_layer)``, a
    boundary layer instead of ``sign(q)``, so that at the 10 Hz actuation limit the
    robot does not limit-cycle by ``k_v Ts`` about the target; in step 2 ``q`` is the
    target's forward distance ``ty2 / T121 = -det D_A T_N - ell / T_N``
    (``step2_distance = "forward"``: with the true ``phi1``, ``det D_A T_N^2 = -(ell +
    ty2)`` for metric elements, theory §4; ``D_A`` whatever ``decoupling``), which
    the motion along the heading removes whatever the lateral offset, instead of
    ``s1`` (``"xi1"``),
    whose zero moves with the lateral offset; and the step-2 measurements are the
    median of the last ``step2_median`` steps, which removes a single wrong estimate
    near the target (theory E12).

    ``law``: "polar" (the package's default, :mod:`tt1d_ctrl.control.polar`, theory
    §13) or "sliding_mode" (the paper's two-step law above). The polar law's gains:
    ``polar_k_v`` (m/s), ``polar_rho_s`` (distance, in units of camera 1's, below
    which the speed scales with it), ``polar_k_alpha`` (1/s), ``polar_h`` (weight of
    the line of sight), ``polar_L`` (m, positive stand-in for camera 1's distance to
    the target); it settles the last centimetres below ``polar_end`` (or an
    undetermined tensor below ``polar_end_undetermined``) with ``k_v sat(q /
    polar_layer)``, ``lambda_omega`` and ``step2_median``; it closes the loop after
    ``polar_min_tensors`` (5 to 40) determined tensors of the straight bootstrap, and
    gives up if that has not happened by ``tau``.
    """

    rate: float = field(default=10.0, metadata=key("control_rate_hz", "Hz", gt=0))
    tau: float = field(default=9.4, metadata=key("tau_s", "s", gt=0))
    kappa: tuple[float, float] = field(
        default=(0.1, 0.1), metadata=key("kappa", None, length=2, ge=0)
    )
    lam: tuple[float, float] = field(
        default=(2.0, 2.0), metadata=key("lambda", "1/s", length=2, gt=0)
    )
    T_N: float = field(default=1.0, metadata=key("T_N_m", "m", gt=0))
    phi1: float = field(default=0.0, metadata=key("phi1_deg", "deg", scale=DEG))
    phi1_source: str = field(
        default="recovered",
        metadata=key("phi1_source", None, choices=("recovered", "given")),
    )
    decoupling: str = field(
        default="A", metadata=key("decoupling", None, choices=("A", "B", "paper"))
    )
    switch_det: float = field(default=0.02, metadata=key("switch_det", None, ge=0))
    k_v: float = field(default=0.1, metadata=key("k_v_mps", "m/s", gt=0))
    k_omega: float = field(default=0.3, metadata=key("k_omega_radps", "rad/s", gt=0))
    lambda_omega: float = field(default=2.0, metadata=key("lambda_omega", "1/s", gt=0))
    switching: str = field(
        default="sign",
        metadata=key(
            "switching", None, choices=("sign", "saturation", "super_twisting")
        ),
    )
    boundary_layer: float = field(
        default=0.05, metadata=key("boundary_layer", None, gt=0)
    )
    bootstrap_v: float = field(default=0.1, metadata=key("bootstrap_v_mps", "m/s"))
    align: bool = field(default=False, metadata=key("align_first", None, boolean=True))
    align_gain: float = field(default=4.0, metadata=key("align_gain", "1/s", gt=0))
    settle_layer: float = field(default=0.05, metadata=key("settle_layer", None, ge=0))
    step2_distance: str = field(
        default="forward",
        metadata=key("step2_distance", None, choices=("forward", "xi1")),
    )
    step2_median: int = field(
        default=3, metadata=key("step2_median", None, integer=True, ge=1)
    )
    law: str = field(
        default="polar", metadata=key("law", None, choices=("polar", "sliding_mode"))
    )
    polar_k_v: float = field(default=0.25, metadata=key("polar_k_v_mps", "m/s", gt=0))
    polar_rho_s: float = field(default=0.3, metadata=key("polar_rho_s", None, gt=0))
    polar_k_alpha: float = field(
        default=2.5, metadata=key("polar_k_alpha", "1/s", gt=0)
    )
    polar_h: float = field(default=8.0, metadata=key("polar_h", None, gt=0))
    polar_L: float = field(default=1.5, metadata=key("polar_L_m", "m", gt=0))
    polar_end: float = field(default=0.05, metadata=key("polar_end", None, gt=0))
    polar_end_undetermined: float = field(
        default=0.1, metadata=key("polar_end_undetermined", None, gt=0)
    )
    polar_layer: float = field(default=0.02, metadata=key("polar_layer", None, gt=0))
    polar_min_tensors: int = field(
        default=10,
        metadata=key("polar_min_tensors", None, integer=True, ge=5, lt=41),
    )

    def __post_init__(self) -> None:
        check_fields(self, "ib.")
        if self.step2_median % 2 == 0:
            raise ValueError(
                f"ib.step2_median = {self.step2_median}: expected an odd number (the "
                "median of an odd number of steps is one of them)"
            )


#: The fields of :class:`IBParams` that only the sliding-mode law reads.
SLIDING_ONLY = (
    "kappa", "lam", "T_N", "phi1", "phi1_source", "decoupling", "switch_det",
    "k_omega", "switching", "boundary_layer", "align", "align_gain", "settle_layer",
    "step2_distance",
)  # fmt: skip


def unused_settings(p: IBParams) -> list[str]:
    """The ``ib.`` keys set away from their defaults that ``p.law`` does not read.

    Parameters
    ----------
    p : IBParams
        The image-based law's table.

    Returns
    -------
    list of str
        Their scenario keys (``"ib.switching"``): the sliding mode's under the polar
        law, the ``polar_*`` ones under the sliding mode.
    """
    default = IBParams()
    out = []
    for f in fields(IBParams):
        other = (
            f.name.startswith("polar_")
            if p.law == "sliding_mode"
            else (f.name in SLIDING_ONLY)
        )
        if other and getattr(p, f.name) != getattr(default, f.name):
            out.append(f"ib.{f.metadata['key']}")
    return out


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
