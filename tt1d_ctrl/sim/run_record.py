"""A finished run as the analysis sees it, and the verdicts drawn from it.

:class:`RunRecord` holds the time-major arrays of a run (those of
:class:`~tt1d_ctrl.sim.simulation.SimulationResult`, or of a run folder's
``arrays.npz``), its scenario and its summary, so that the analysis works the same on a
fresh simulation and on a folder written by ``tt1d simulate``. The analysis may use
ground truth (the true poses, the exact tensor); the controllers and the filter never
did.

:class:`Verdict` is one pass/fail statement with the numbers behind it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import I121
from tt1d_ctrl.functions import Evaluator
from tt1d_ctrl.sim.scenario import Scenario
from tt1d_ctrl.sim.scenario_io import scenario_from_dict

__all__ = ["RunRecord", "Verdict", "json_safe"]

Array = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Verdict:
    """One checked property of a run.

    Attributes
    ----------
    key : str
        Stable identifier (``"ib.reaching"``), used in ``analysis.json`` and tests.
    title : str
        What is checked, in words.
    passed : bool
        Whether the criterion holds.
    criterion : str
        The criterion, with its thresholds.
    numbers : dict
        The figures behind the verdict (units in the key names).
    detail : str
        One or two sentences that interpret the numbers.
    kind : {"check", "fact", "demo"}
        ``"check"``: a property of this run that can fail for the reason it exists
        (each has a test where it does). ``"fact"``: a property that holds for a
        mathematical reason (it is evaluated with the run's parameters, and a
        failure would mean a wrong derivation or generated function); reports show
        it as FACT, not PASS. ``"demo"``: a counter-example of a paper's erratum run
        from this run's scenario (the printed law against its correction), SHOWN or
        NOT SHOWN: not a property of the run, so it does not enter the run's PASS
        or FAIL (a start may be one where the erratum is harmless, or where the
        corrected law does not converge either).
    """

    key: str
    title: str
    passed: bool
    criterion: str
    numbers: dict[str, Any] = field(default_factory=dict)
    detail: str = ""
    kind: str = "check"

    @property
    def label(self) -> str:
        """``"PASS"``, ``"FAIL"``, ``"FACT"``, ``"SHOWN"`` or ``"NOT SHOWN"``.

        FACT for a fact that holds; SHOWN or NOT SHOWN for a counter-example.
        """
        if self.kind == "demo":
            return "SHOWN" if self.passed else "NOT SHOWN"
        if not self.passed:
            return "FAIL"
        return "FACT" if self.kind == "fact" else "PASS"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (numbers rounded to 6 significant digits).

        Returns
        -------
        dict
            The fields by name and the ``label`` (PASS, FAIL, FACT, SHOWN or NOT
            SHOWN), passed through :func:`json_safe`.
        """
        return json_safe(dataclasses.asdict(self) | {"label": self.label})


def json_safe(value: Any) -> Any:
    """``value`` with NumPy scalars and arrays turned into plain, rounded JSON types.

    Floats keep 6 significant digits; NaN and infinities become ``None``.

    Parameters
    ----------
    value : Any
        A number, array, mapping, list or tuple (nested), or any other value (returned
        as it is).

    Returns
    -------
    Any
        The same structure with dicts (string keys), lists, bool, int, float and None.
    """
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        v = float(value)
        return float(f"{v:.6g}") if np.isfinite(v) else None
    return value


@dataclass(frozen=True, slots=True)
class RunRecord:
    """Arrays, scenario and summary of one finished closed-loop run.

    Attributes
    ----------
    scenario : Scenario
        The effective scenario (SI units, radians).
    summary : dict
        The run's ``summary.json``.
    arrays : mapping of str to ndarray
        Time-major arrays named as in
        :class:`~tt1d_ctrl.sim.simulation.SimulationResult` (``t`` (n+1,), ``x``
        (n+1, 3), ``u`` (n, 2), ``N`` (n, 8), ...), plus ``landmarks`` (m, 3) in
        metres.
    name : str
        A short label (the scenario file's stem), used in titles and file names.
    """

    scenario: Scenario
    summary: dict[str, Any]
    arrays: Mapping[str, NDArray[Any]]
    name: str = "run"

    @classmethod
    def from_result(cls, res: Any, name: str = "run") -> RunRecord:
        """Record of a :class:`~tt1d_ctrl.sim.simulation.SimulationResult`.

        Parameters
        ----------
        res : SimulationResult
            The finished run; its array fields become :attr:`arrays`, with the
            scene's ``landmarks`` (m, 3) (m) added.
        name : str
            Short label of the run.

        Returns
        -------
        RunRecord
        """
        arrays = {
            f.name: getattr(res, f.name)
            for f in dataclasses.fields(res)
            if isinstance(getattr(res, f.name), np.ndarray)
        }
        arrays["landmarks"] = res.scenario.scene.landmarks()
        return cls(res.scenario, dict(res.summary), arrays, name)

    @classmethod
    def from_folder(cls, folder: str | Path, name: str | None = None) -> RunRecord:
        """Record of a run folder written by ``tt1d simulate`` (``write_run``).

        Parameters
        ----------
        folder : str or Path
            The run folder, with ``summary.json``, ``scenario.json`` and
            ``arrays.npz``.
        name : str, optional
            Short label of the run; the folder's name by default.

        Returns
        -------
        RunRecord

        Raises
        ------
        ValueError
            If a file is missing or ``scenario.json`` does not describe a scenario.
        """
        from tt1d_ctrl.sim.outputs import load_run

        summary, scenario, arrays = load_run(Path(folder))
        try:
            sc = scenario_from_dict(scenario)
        except ValueError as exc:
            raise ValueError(f"{Path(folder) / 'scenario.json'}: {exc}") from None
        return cls(sc, summary, arrays, name or Path(folder).resolve().name)

    # -- shorthands ---------------------------------------------------------------
    @property
    def scheme(self) -> str:
        """``"ib"`` or ``"pb"``."""
        return self.scenario.scheme

    @property
    def period(self) -> float:
        """Control period (s): ``1 / ib.rate`` or ``pb.Ts``."""
        return self.scenario.period

    @property
    def n(self) -> int:
        """Number of control steps."""
        return int(self.arrays["u"].shape[0])

    def get(self, name: str) -> NDArray[Any]:
        """Array ``name`` (``KeyError`` naming the run if it was not logged).

        Parameters
        ----------
        name : str
            Array name, as in :attr:`arrays` (``"x"``, ``"u"``, ``"phase"``, ...).

        Returns
        -------
        ndarray
            The logged array, time-major.

        Raises
        ------
        KeyError
            If the run has no array ``name``.
        """
        try:
            return self.arrays[name]
        except KeyError:
            raise KeyError(f"run {self.name!r} has no array {name!r}") from None

    @property
    def camera1(self) -> Array:
        """True pose of camera 1 (m, m, rad): the start view or ``camera1_pose``."""
        return self.scenario.camera1()

    def true_tensor(self) -> Array:
        """Exact normalised tensor ``T / T121`` of the true poses, shape (n, 8).

        Ground truth for the analysis (generated ``tensor_from_poses``); rows where
        ``T121`` vanishes are NaN.

        Returns
        -------
        ndarray, shape (n, 8)
            Row ``k`` from :attr:`camera1` and the true pose ``x[k]``, divided by
            its ``T121`` (dimensionless).
        """
        ev = Evaluator("tensor_from_poses")
        x = self.get("x")
        out = np.full((self.n, 8), np.nan)
        for k in range(self.n):
            (T,) = ev(self.camera1, x[k])
            if abs(T[I121]) > 1e-12:
                out[k] = T / T[I121]
        return out

    def closed_loop_start(self) -> int:
        """Index of the first control step with the loop closed (IB) or updating (PB).

        IB: the first step out of the bootstrap phase; PB: the first determined
        tensor (the first EKF update). 0 if that never happened.

        Returns
        -------
        int
            Control-step index in ``[0, n)``.
        """
        if self.scheme == "ib":
            idx = np.flatnonzero(self.get("phase") > 0)
        else:
            idx = np.flatnonzero(self.get("determined"))
        return int(idx[0]) if idx.size else 0
