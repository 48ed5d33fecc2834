"""The runtime controller's own record of its steps, growing as it runs.

:class:`StepRecord` satisfies :class:`~tt1d_ctrl.runtime.steppers.StepLog` for a
controller that runs for as long as its robot does (the simulator hands the
controller its preallocated :class:`~tt1d_ctrl.sim.result.SimulationResult`
instead).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["StepRecord"]

#: Array fields and their row shapes.
_FIELDS = {
    "N": (8,), "outputs": (2,), "refs": (2,), "s": (2,), "det": (), "nis": (),
}  # fmt: skip


class StepRecord:
    """Time-major arrays of the controller's steps (row ``k`` = step ``k``).

    Parameters
    ----------
    capacity : int
        Rows allocated at first; doubled whenever a step needs more.
    columns : int
        How many columns the law logs (its spec's ``columns``).

    Attributes
    ----------
    N : ndarray, (capacity, 8)
        The measured normalised tensor.
    determined : ndarray of bool
    law : ndarray, (capacity, columns)
        The law's own columns (NaN where it computed none).
    outputs, refs, s : ndarray, (capacity, 2)
        The law's outputs, references and errors (IB: polar terms or xi; PB: the
        estimated position, m).
    det, nis : ndarray, (capacity,)
        IB: det of the decoupling matrix; PB: the filter's NIS (nan before updates).
    phase : ndarray of int
    events : dict
        Instants of the law's phases (s) and what it recovered (``phi1_deg``).
    """

    N: NDArray[np.float64]
    outputs: NDArray[np.float64]
    refs: NDArray[np.float64]
    s: NDArray[np.float64]
    det: NDArray[np.float64]
    nis: NDArray[np.float64]

    def __init__(self, capacity: int = 1024, columns: int = 0) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        for name, shape in _FIELDS.items():
            setattr(self, name, np.full((capacity, *shape), np.nan))
        self.law: NDArray[np.float64] = np.full((capacity, columns), np.nan)
        self.determined: NDArray[np.bool_] = np.zeros(capacity, dtype=bool)
        self.phase: NDArray[np.int_] = np.zeros(capacity, dtype=int)
        self.events: dict = {}

    @property
    def capacity(self) -> int:
        """Rows allocated."""
        return self.determined.shape[0]

    def reserve(self, k: int) -> None:
        """Make row ``k`` available (doubling the arrays as needed).

        Parameters
        ----------
        k : int
            The step about to be logged.
        """
        size = self.capacity
        if k < size:
            return
        while size <= k:
            size *= 2
        for name in (*_FIELDS, "law", "determined", "phase"):
            old = getattr(self, name)
            fill = np.nan if old.dtype.kind == "f" else 0
            new = np.full((size, *old.shape[1:]), fill, dtype=old.dtype)
            new[: old.shape[0]] = old
            setattr(self, name, new)
