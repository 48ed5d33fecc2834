"""The image-based scheme's table ``[ib]``: its rate, first step and the built-in laws.

The scheme's own keys (``law``, ``control_rate_hz``, ``tau_s``, ``bootstrap_v_mps``)
and those of the package's two image-based laws, which share some of them; each
law's spec says which it reads (:attr:`tt1d_ctrl.contracts.Spec.reads`). A law of
an installed package reads its own table instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from tt1d_ctrl.params import DEG, check_fields, key
from tt1d_ctrl.registry import DEFAULT

__all__ = ["SCHEME_KEYS", "IBParams"]

#: The fields every image-based law's run reads: the rate, the first step's
#: duration and the straight bootstrap before the tensor is determined.
SCHEME_KEYS = ("law", "rate", "tau", "bootstrap_v")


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

    ``law``: the image-based law (:mod:`tt1d_ctrl.registry`): the package's default,
    the polar law (:mod:`tt1d_ctrl.control.polar`, theory §13), or the paper's
    two-step sliding mode above, or a law of an installed package. The polar law's
    gains:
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
        default=DEFAULT["ib.law"], metadata=key("law", None, component=("laws", "ib"))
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
