"""Local observability of the EKF model along a run, and where it must drop.

The EKF of the position-based scheme estimates ``x = (x2, y2, phi2)`` from
``h = (T122, T211, T111) / T121`` under the discrete model (2). Its local
observability matrix ``O = [H; H F; H F^2]`` (9 x 3) comes from the generated
``observability`` function (normalised and metric ``H``); along a run it is
cross-checked against python-control's ``obsv(F, H)`` built from central finite
differences of the generated model and measurement *values* (not of their
generated Jacobians), an independent check of the symbolic differentiation.

theory §6: ``det H_n = -ty1 y1 cos phi1 / T121^4`` and ``det H = -y1 cos phi1 cos phi2``
(metric), and ``F = I + n e3^T``. So for a stationary robot the rank drops to 2 at
``y1 = 0``, ``cos phi1 = 0`` or ``ty1 = 0`` (normalised), and at ``cos phi2 = 0``
(metric only); while moving, the ``F`` terms can restore rank 3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.conventions import I121
from tt1d_ctrl.functions import Evaluator, evaluate
from tt1d_ctrl.geometry.tensor import target_depth
from tt1d_ctrl.sim.run_record import RunRecord, Verdict

__all__ = [
    "SingularCase",
    "observability_along",
    "observability_rank",
    "singular_cases",
    "singular_cases_verdict",
    "trajectory_verdict",
]

Array = NDArray[np.float64]

#: Singular values below this fraction of the largest count as zero.
RANK_RTOL = 1e-9
#: Largest relative difference of the generated O from finite differences (central
#: differences with a 1e-6 step are exact to about 1e-9 here; 1e-6 leaves margin).
FD_RTOL = 1e-6
#: Largest condition number of the normalised O along a run: beyond it the weakest
#: direction is effectively unobserved (with measurement noise 1e-3 in normalised
#: units, a unit of information there costs 1e3 of the strongest). Paper run: 4.1.
COND_MAX = 1e3


def observability_rank(matrix: ArrayLike) -> tuple[int, float, float]:
    """Rank, smallest singular value and condition number of ``matrix``.

    The rank counts singular values above ``RANK_RTOL`` times the largest; the
    condition number is ``inf`` when the smallest is 0.

    Parameters
    ----------
    matrix : array_like, shape (m, n)
        The matrix, e.g. the (9, 3) observability matrix ``[H; HF; HF^2]``
        (converted to float).

    Returns
    -------
    rank : int
        Numerical rank (0 for the zero matrix).
    sigma_min : float
        Smallest singular value, in the units of ``matrix``.
    cond : float
        Largest over smallest singular value (dimensionless), ``inf`` if singular.
    """
    sv = np.linalg.svd(np.asarray(matrix, dtype=float), compute_uv=False)
    if sv[0] == 0:
        return 0, 0.0, math.inf
    rank = int(np.sum(sv > RANK_RTOL * sv[0]))
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    return rank, float(sv[-1]), cond


def _finite_difference_obsv(
    model: Evaluator,
    meas: Evaluator,
    x: Array,
    u: Array,
    c1: Array,
    Ts: float,
    ell: float,
) -> Array:
    """``obsv(F, H)`` with ``F`` and ``H`` from central differences of the values."""
    h = 1e-6
    F = np.zeros((3, 3))
    H = np.zeros((3, 3))
    for i in range(3):
        dx = np.zeros(3)
        dx[i] = h
        # (an Evaluator returns views of its output buffers: copy the first call)
        f_plus = model(x + dx, u, Ts, ell)[0].copy()
        F[:, i] = (f_plus - model(x - dx, u, Ts, ell)[0]) / (2 * h)
        h_plus = meas(x + dx, c1)[0].copy()
        H[:, i] = (h_plus - meas(x - dx, c1)[0]) / (2 * h)
    return np.asarray(ct.obsv(F, H))


def observability_along(rec: RunRecord) -> dict[str, Array]:
    """Rank and conditioning of ``[H; HF; HF^2]`` at every step of a run.

    Evaluated at the true pose and the executed command, with the true camera 1,
    ``Ts`` the control period and the offset the filter's model assumes
    (``robot.ell_model``).

    Parameters
    ----------
    rec : RunRecord
        The run: true poses ``x`` (n + 1, 3) (m, m, rad), commands ``u`` (n, 2)
        (m/s, rad/s), camera 1 pose, control period (s) and ``robot.ell`` (m).

    Returns
    -------
    dict
        ``t`` (n,) s; ``rank``, ``sigma_min``, ``cond`` (n,) of the normalised
        ``O``; ``rank_metric``, ``sigma_min_metric``, ``cond_metric`` (n,) of the
        metric one; ``T121`` (n,) metric normaliser (m); ``obsv_max_diff``, the
        largest difference, relative to ``|O|``, between the generated ``O`` and
        ``control.obsv(F, H)`` of finite-difference Jacobians.
    """
    x = rec.get("x")
    u = rec.get("u")
    c1 = rec.camera1
    Ts, ell = rec.period, rec.scenario.robot.ell_model
    obs = Evaluator("observability")
    model = Evaluator("discrete_model")
    meas = Evaluator("measurement")
    tensor = Evaluator("tensor_from_poses")
    out = {k: np.zeros(rec.n) for k in ("rank", "sigma_min", "cond")}
    out |= {f"{k}_metric": np.zeros(rec.n) for k in ("rank", "sigma_min", "cond")}
    out["T121"] = np.zeros(rec.n)
    diff = 0.0
    for k in range(rec.n):
        o_norm, o_metric = obs(x[k], u[k], c1, Ts, ell)
        o_fd = _finite_difference_obsv(model, meas, x[k], u[k], c1, Ts, ell)
        scale = max(float(np.abs(o_norm).max()), 1e-300)
        diff = max(diff, float(np.abs(o_fd - o_norm).max()) / scale)
        for suffix, M in (("", o_norm), ("_metric", o_metric)):
            r, smin, cond = observability_rank(M)
            out[f"rank{suffix}"][k] = r
            out[f"sigma_min{suffix}"][k] = smin
            out[f"cond{suffix}"][k] = cond
        out["T121"][k] = tensor(c1, x[k])[0][I121]
    out["t"] = rec.get("t")[: rec.n]
    out["obsv_max_diff"] = np.array(diff)
    return out


def trajectory_verdict(rec: RunRecord, obs: dict[str, Array]) -> Verdict:
    """``obs.trajectory``: full rank along the run, with where it is weakest.

    Parameters
    ----------
    rec : RunRecord
        The run the observability was evaluated along.
    obs : dict of str to ndarray
        The output of :func:`observability_along` for ``rec``.

    Returns
    -------
    Verdict
        Passed when the normalised matrix has rank 3 and a condition number at most
        :data:`COND_MAX` at every step, and the generated
        matrix equals ``control.obsv(F, H)`` of finite-difference Jacobians to
        :data:`FD_RTOL` (relative); numbers include the weakest step's time (s) and
        pose (m, m, deg), ``T121`` and ``ty1`` (m). It fails where camera 1 lies on
        a singular set of theory §6 (``y1 = 0``, ``cos phi1 = 0``, ``ty1 = 0``).
    """
    k = int(np.argmin(obs["sigma_min"]))
    x = rec.get("x")[k]
    c1 = rec.camera1
    ty1 = target_depth(c1)
    ok = (
        bool(np.all(obs["rank"] == 3))
        and float(np.max(obs["cond"])) <= COND_MAX
        and float(obs["obsv_max_diff"]) < FD_RTOL
    )
    return Verdict(
        "obs.trajectory",
        "Local observability [H; HF; HF²] along the trajectory",
        ok,
        "the normalised observability matrix has rank 3 (singular values above "
        f"{RANK_RTOL:g} of the largest) and a condition number at most "
        f"{COND_MAX:g} at every step, and the generated matrix "
        "equals control.obsv(F, H) of finite-difference Jacobians to "
        f"{FD_RTOL:g} (relative)",
        {
            "min_rank": int(obs["rank"].min()),
            "min_rank_metric": int(obs["rank_metric"].min()),
            "min_sigma_min": float(obs["sigma_min"][k]),
            "at_time_s": float(obs["t"][k]),
            "at_pose": [float(x[0]), float(x[1]), math.degrees(float(x[2]))],
            "max_cond": float(np.max(obs["cond"])),
            "max_cond_metric": float(np.max(obs["cond_metric"])),
            "T121_at_min_m": float(obs["T121"][k]),
            "ty1_m": ty1,
            "y1_m": float(c1[1]),
            "cos_phi1": math.cos(float(c1[2])),
            "obsv_max_diff": float(obs["obsv_max_diff"]),
        },
        f"Evaluated along the true path with Ts = {rec.period:g} s, ℓ = "
        f"{rec.scenario.robot.ell_model:g} m (the filter's). "
        "det H_n = -ty1·y1·cos φ1 / T121⁴ depends on the robot only through T121: "
        "with camera 1 off the singular sets (ty1, y1, cos φ1 ≠ 0) the rank cannot "
        "drop along the path; the conditioning changes with T121 and with the motion "
        "terms of F.",
    )


@dataclass(frozen=True, slots=True)
class SingularCase:
    """A configuration of theory §6 with the rank it must have.

    ``c1`` camera 1 and ``x`` camera 2 poses (m, m, rad), ``u`` command (m/s,
    rad/s); ``expected`` and ``expected_metric`` ranks (None: normalisation undefined,
    ``T121 = 0``); ``why`` the reason.
    """

    name: str
    c1: tuple[float, float, float]
    x: tuple[float, float, float]
    u: tuple[float, float]
    expected: int | None
    expected_metric: int
    why: str


_X2 = (-0.30, -0.90, math.radians(-20.0))  # theory §10 A, camera 2

#: theory §6's rank conditions, as concrete configurations (Ts = 0.5 s, ell = 0.1 m).
SINGULAR_CASES = (
    SingularCase(
        "generic, stationary",
        (-0.55, -1.35, math.radians(-35)),
        _X2,
        (0.0, 0.0),
        3,
        3,
        "theory §10 A: det H ≠ 0",
    ),
    SingularCase(
        "y1 = 0, stationary",
        (-1.0, 0.0, 0.3),
        _X2,
        (0.0, 0.0),
        2,
        2,
        "det H_n ∝ y1 and det H ∝ y1",
    ),
    SingularCase(
        "cos φ1 = 0, stationary",
        (0.5, -2.0, math.pi / 2),
        _X2,
        (0.0, 0.0),
        2,
        2,
        "det H_n and det H ∝ cos φ1",
    ),
    SingularCase(
        "ty1 = 0, stationary",
        (-2.0, -2.0 * math.tan(0.3), 0.3),
        _X2,
        (0.0, 0.0),
        2,
        3,
        "det H_n ∝ ty1 (normalised only)",
    ),
    SingularCase(
        "cos φ2 = 0, stationary",
        (0.5, -2.0, 0.3),
        (-0.3, -0.9, math.pi / 2),
        (0.0, 0.0),
        3,
        2,
        "det H ∝ cos φ2 (metric only)",
    ),
    SingularCase(
        "cos φ2 = 0, moving v = 0.2 m/s",
        (0.5, -2.0, 0.0),
        (-0.3, -0.9, math.pi / 2),
        (0.2, 0.0),
        None,
        3,
        "the F terms restore rank 3 (T121 = 0 here: normalised undefined)",
    ),
)


def singular_cases(Ts: float = 0.5, ell: float = 0.1) -> list[dict[str, Any]]:
    """Evaluate :data:`SINGULAR_CASES`: computed against expected ranks.

    Parameters
    ----------
    Ts : float, optional
        Sampling period of the discrete model, in seconds (default 0.5).
    ell : float, optional
        Distance of the camera ahead of the robot's axle, in metres (default 0.1).

    Returns
    -------
    list of dict
        One dict per case: ``name``, ``why``, expected and computed ranks and
        smallest singular values (normalised and metric; None where ``T121 = 0``),
        ``T121_m`` (m) and ``ok``.
    """
    rows = []
    for case in SINGULAR_CASES:
        o_norm, o_metric = evaluate("observability", case.x, case.u, case.c1, Ts, ell)
        T121 = float(evaluate("tensor_from_poses", case.c1, case.x)[0][I121])
        rm, sm, _ = observability_rank(o_metric)
        if abs(T121) > 1e-12 and np.all(np.isfinite(o_norm)):
            rn, sn, _ = observability_rank(o_norm)
        else:
            rn, sn = None, None
        ok = rm == case.expected_metric and rn == case.expected
        rows.append(
            {
                "name": case.name,
                "why": case.why,
                "expected_rank": case.expected,
                "rank": rn,
                "sigma_min": sn,
                "expected_rank_metric": case.expected_metric,
                "rank_metric": rm,
                "sigma_min_metric": sm,
                "T121_m": T121,
                "ok": ok,
            }
        )
    return rows


def singular_cases_verdict(
    rows: list[dict[str, Any]], Ts: float = 0.5, ell: float = 0.1
) -> Verdict:
    """``obs.singular_cases``: the rank drops exactly where theory §6 says (a fact).

    The ranks follow from ``det H`` and ``F`` (theory §6) whatever the run: a
    derived fact, evaluated with the run's period and model offset. A mismatch
    would mean a wrong derivation or generated function.

    Parameters
    ----------
    rows : list of dict
        The output of :func:`singular_cases` for ``Ts`` and ``ell``.
    Ts : float
        The sampling period the rows were evaluated with (s).
    ell : float
        The camera offset the rows were evaluated with (m).

    Returns
    -------
    Verdict
        Of kind ``"fact"``; it holds when every case has its expected ranks; the
        numbers list the mismatching cases by name.
    """
    bad = [r["name"] for r in rows if not r["ok"]]
    return Verdict(
        "obs.singular_cases",
        "Observability drops where theory §6 says it must",
        not bad,
        "each configuration of theory §6 has the expected rank of the normalised and "
        "metric observability matrices (generated Jacobians), with the run's Ts "
        "and the filter's ℓ",
        {"cases": len(rows), "mismatches": bad, "Ts_s": Ts, "ell_m": ell},
        "Stationary: rank 2 at y1 = 0, cos φ1 = 0, ty1 = 0 (normalised) and "
        "cos φ2 = 0 (metric only); moving, F restores rank 3. The paper's "
        "'full rank due to the cosines' (E10) holds only away from these sets.",
        kind="fact",
    )
