"""The batched engine: many ideal-sensor runs advanced in lockstep as arrays.

:func:`simulate_batch` runs ``B`` scenarios at once, each exactly as
:func:`~tt1d_ctrl.sim.simulation.simulate` runs it alone: its own random stream (the
seed's, drawn in the same order), its own controller, record and summary. What the
runs have in common is evaluated once per step for all of them, as arrays
``(B, ...)``: the sensor's projection of every landmark (the view function mapped
over the batch, ``casadi.Function.map``), the design rows of the current bearings
against each run's fixed views (:func:`~tt1d_ctrl.geometry.fixed_views.design_rows`),
for IB runs the fit after each run's SVD (unit tensor, sign, the meter's
determination, mapped) and the plant's exact flow (mapped). What each run decides
for itself stays per run: its SVD (the same LAPACK call as alone), the runtime
controller's step (estimate, filter, law, safety) and the actuators. The mapped
functions are the single run's functions evaluated column by column and the NumPy
parts the same operations element by element, so each run equals its single run
(bit for bit on this machine; tested within 1e-12 m).

Which scenarios it takes: the ideal sensor seeing every landmark in every view (no
outliers, no dropped points, no projection-centre error; not the analytic sensor,
not rendered images), either scheme and law. :func:`batch_reason` says why another
cannot be batched; :func:`simulate_batch` runs those alone. Runs of different periods
or landmark counts are batched in separate groups.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cache

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.control.camera1_heading import votes_batch
from tt1d_ctrl.conventions import wrap_angle
from tt1d_ctrl.functions import Evaluator, casadi_function
from tt1d_ctrl.geometry.fixed_views import design_rows
from tt1d_ctrl.geometry.kernels import fix_signs, null_vectors, unit_tensor
from tt1d_ctrl.runtime.meter import CurrentFit, determination_function
from tt1d_ctrl.runtime.observation import Bearings
from tt1d_ctrl.sim.bearing_sensor import BearingSensor, view_function
from tt1d_ctrl.sim.result import SimulationResult
from tt1d_ctrl.sim.scenario import Scenario
from tt1d_ctrl.sim.simulation import Run, simulate

__all__ = ["RunError", "batch_reason", "simulate_alone", "simulate_batch"]

#: What a run that could not be set up or started gives instead of its record
#: (the exceptions a campaign reports as a failed run).
RunError = ValueError | RuntimeError | ArithmeticError
_ERRORS = (ValueError, RuntimeError, ArithmeticError)


def batch_reason(sc: Scenario) -> str | None:
    """Why the batched engine cannot run ``sc``, or None when it can.

    Parameters
    ----------
    sc : Scenario
        A run.

    Returns
    -------
    str or None
        A short reason (e.g. ``"rendered images"``), or None.
    """
    if sc.camera.mode == "rendered":
        return "rendered images"
    if sc.sensor.mode == "analytic":
        return "the analytic sensor"
    if sc.sensor.outlier_fraction > 0 or sc.sensor.dropout_fraction > 0:
        return "outliers or dropped points (the views are not fixed)"
    if any(sc.camera.center_error):
        return "a projection-centre error"
    return None


@cache
def _mapped(f: ca.Function, runs: int) -> ca.Function:
    """``f`` evaluated for ``runs`` runs, inputs and outputs side by side."""
    return f.map(runs)


def _columns(a: NDArray) -> NDArray:
    """A mapped function's buffer as (rows, runs x columns), also for one run."""
    return a.reshape((a.shape[0], -1), order="F")


def _bearing_sensor(run: Run) -> BearingSensor:
    sensor = run.measure.sensor
    assert isinstance(sensor, BearingSensor), "batch_reason() admits the ideal sensor"
    return sensor


class _Lockstep:
    """The shared evaluations of one group of compatible runs (same period, n)."""

    def __init__(self, runs: list[Run]) -> None:
        self.runs = runs
        B = len(runs)
        sensors = [_bearing_sensor(r) for r in runs]
        n = sensors[0].landmarks.shape[0]
        self.view = Evaluator(_mapped(view_function(n), B))
        pose, xy, sigma, self.z, _ = map(_columns, self.view.inputs)  # offset 0
        self.pose = pose
        for j, s in enumerate(sensors):
            xy[:, 2 * j : 2 * j + 2] = s.landmarks[:, :2]
            sigma[0, j] = s.params.noise
        self._sensors = sensors
        contractions = []
        for r in runs:
            fixed = r.measure.estimator.meter.fixed_views
            assert fixed is not None
            contractions.append([c.T for c in fixed.contractions])
        self._CT = np.array(contractions).transpose(1, 0, 2, 3).copy()  # (2, B, 6, n)
        # IB runs: the whole fit, their estimate needs no covariance (PB: the rows)
        self.fitted = [r.res.scenario.scheme == "ib" for r in runs]
        self.unit = Evaluator(_mapped(unit_tensor(True).function, B))
        self.decide = Evaluator(_mapped(determination_function(6), B))
        self._vt = _columns(self.unit.inputs[0])
        _, self._s, min_gap = map(_columns, self.decide.inputs)
        min_gap[0, :] = [r.res.scenario.sensor.min_gap for r in runs]
        self.flow = Evaluator(_mapped(casadi_function("exact_flow"), B))
        self._x, self._u, ell, dt = map(_columns, self.flow.inputs)
        ell[0, :] = [r.robot.params.ell for r in runs]
        dt[...] = runs[0].period

    def observe(self, active: list[int]) -> list[Bearings | None]:
        """The observations of the ``active`` runs' current views (None for others).

        Each draws its noise from its own stream, in the single run's order. The
        bearings come with their design rows, and for IB runs with their fit
        (:class:`~tt1d_ctrl.runtime.meter.CurrentFit`): each run's SVD (LAPACK, as
        alone), then the unit tensor, its sign and the determination for all runs
        at once (the meter's functions, mapped).
        """
        theta2, M = self._bearings(active)
        obs: list[Bearings | None] = [None] * len(self.runs)
        fitted = [j for j in active if self.fitted[j]]
        if fitted:
            for j in list(fitted):
                try:
                    sv, vt = null_vectors(M[j])
                except np.linalg.LinAlgError:  # its own step raises it again
                    fitted.remove(j)
                    continue
                self._vt[:, 6 * j : 6 * j + 6] = vt
                self._s[:, j] = sv
            T = fix_signs(_columns(self.unit.run()[0]).T)  # (B, 8), fresh
            self.decide.inputs[0][...] = T.T.reshape(self.decide.inputs[0].shape)
            N, gap, determined, degenerate = map(_columns, self.decide.run())
            self._preload_headings(fitted, N, determined, degenerate)
            for j in fitted:
                fit = CurrentFit(
                    T[j], N[:, j], float(gap[0, j]), bool(determined[0, j]),
                    bool(degenerate[0, j]),
                )  # fmt: skip
                obs[j] = Bearings(theta2[j], fit=fit)
        for j in active:
            if obs[j] is None:
                obs[j] = Bearings(theta2[j], M[j])
        return obs

    def _preload_headings(
        self, fitted: list[int], N: NDArray, determined: NDArray, degenerate: NDArray
    ) -> None:
        """Camera 1's heading votes of the runs that will add this step's tensor.

        The IB steppers add every determined tensor until their estimate is
        complete; the votes of all of them are computed at once
        (:func:`~tt1d_ctrl.control.camera1_heading.votes_batch`) and preloaded.
        """
        need = []
        for j in fitted:
            heading = self.runs[j].ctrl.heading
            if heading is None or heading.complete:
                continue
            if determined[0, j] and not degenerate[0, j]:
                need.append(j)
        if not need:
            return
        tensors = np.ascontiguousarray(N[:, need].T)  # (k, 8)
        for j, t, votes in zip(need, tensors, votes_batch(tensors), strict=True):
            self.runs[j].ctrl.heading.preload(t, votes)  # type: ignore[union-attr]

    def _bearings(self, active: list[int]) -> tuple[NDArray, NDArray]:
        """The current bearings (B, n) of every run and their rows (B, n, 6).

        Only the ``active`` runs draw their noise; the others' columns are stale.
        """
        for j in active:
            run = self.runs[j]
            self.pose[:, j] = run.robot.x
            self._sensors[j].draw(self.z[:, j])
        theta = _columns(self.view.run()[0])
        theta2 = wrap_angle(theta.T)  # (B, n): each run's bearings contiguous
        return theta2, design_rows(theta2, self._CT[0], self._CT[1])

    def advance(self, moving: list[int]) -> None:
        """Move the ``moving`` runs' robots for one period under their commands."""
        ev = self.flow
        for j in moving:
            robot = self.runs[j].robot
            self._x[:, j] = robot.x
            self._u[:, j] = robot.u
        x_next = _columns(ev.run()[0])
        period = self.runs[0].period
        for j in moving:
            self.runs[j].robot.arrive(x_next[:, j], period)


def simulate_alone(sc: Scenario, *, fused: bool = True) -> SimulationResult | RunError:
    """:func:`~tt1d_ctrl.sim.simulation.simulate`, its :data:`RunError` returned.

    Parameters
    ----------
    sc : Scenario
        The run.
    fused : bool, optional
        As :func:`~tt1d_ctrl.sim.simulation.simulate`.

    Returns
    -------
    SimulationResult or RunError
        The record, or the exception the run raised (a campaign's failed run).
    """
    try:
        return simulate(sc, fused=fused, warn=False)  # a campaign's run
    except _ERRORS as exc:
        return exc


def _lockstep(runs: list[Run], progress: Callable[[int], None] | None) -> list:
    """Step the runs of one group together; each run's record or its error."""
    group = _Lockstep(runs)
    out: list[SimulationResult | RunError | None] = [None] * len(runs)
    period = runs[0].period
    active = list(range(len(runs)))
    k = 0
    while active:
        t = k * period
        observations = group.observe(active)
        moving = []
        for j in active:
            run = runs[j]
            obs = observations[j]
            try:
                cmd = run.ctrl.step(t, obs, run.robot.u_nominal)
                if run.act(k, t, cmd):
                    moving.append(j)
            except _ERRORS as exc:  # e.g. a stop at the first step: cannot start
                out[j] = exc
        group.advance(moving)
        still = []
        for j in moving:
            runs[j].moved(k)
            if k + 1 < runs[j].n:
                still.append(j)
        going_on = set(still)
        for j in active:
            if j in going_on:
                continue
            if out[j] is None:
                try:
                    out[j] = runs[j].finish()
                except _ERRORS as exc:  # as alone: the run's error, not the batch's
                    out[j] = exc
            if progress is not None:
                progress(1)
        active = still
        k += 1
    return out


def simulate_batch(
    scenarios: Sequence[Scenario],
    *,
    fused: bool = True,
    progress: Callable[[int], None] | None = None,
) -> list[SimulationResult | RunError]:
    """Run many scenarios, in lockstep where they allow it.

    Parameters
    ----------
    scenarios : sequence of Scenario
        The runs (any mix; see :func:`batch_reason`).
    fused : bool, optional
        As :func:`~tt1d_ctrl.sim.simulation.simulate`.
    progress : callable, optional
        Called with 1 as each run ends.

    Returns
    -------
    list
        In the order of ``scenarios``: each run's record, equal to ``simulate`` of
        it alone (but for the wall-clock timings of rendered runs, which run alone
        anyway), or the exception its single run raises (:data:`RunError`: an
        invalid scenario, a run stopped at its first step), so that one failing run
        does not lose the others.
    """
    out: list[SimulationResult | RunError | None] = [None] * len(scenarios)
    groups: dict[tuple[float, int], list[tuple[int, Run]]] = {}
    for i, sc in enumerate(scenarios):
        if batch_reason(sc) is not None:
            out[i] = simulate_alone(sc, fused=fused)
        else:
            try:
                run = Run(sc, fused=fused)
            except _ERRORS as exc:
                out[i] = exc
            else:  # runs step together with those of their period and landmarks
                key = (run.period, _bearing_sensor(run).landmarks.shape[0])
                groups.setdefault(key, []).append((i, run))
                continue
        if progress is not None:
            progress(1)
    for members in groups.values():
        where, runs = zip(*members, strict=True)
        for i, r in zip(where, _lockstep(list(runs), progress), strict=True):
            out[i] = r
    assert all(r is not None for r in out)
    return out  # type: ignore[return-value]
