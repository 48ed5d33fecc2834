"""Access to the generated CasADi functions: the single numeric source of truth.

Every derived quantity the package evaluates (tensor, rates, decoupling matrices,
model, Jacobians, observability, IO linearisation) comes from a function generated
by ``tt1d derive`` into :mod:`tt1d_ctrl._generated`. This module builds each one once
(:func:`casadi_function`) and offers two ways to call it:

* :func:`evaluate` for convenience: NumPy in, NumPy copies out (~20 µs per call);
* :class:`Evaluator` for the control loop: preallocated input and output buffers
  bound through ``casadi.Function.buffer()``, so a call costs about 0.1 µs plus the
  arithmetic. Its outputs are views that the next call overwrites.

Available names: see :data:`NAMES`.
"""

from __future__ import annotations

import math
from functools import cache

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl._generated import BUILDERS

__all__ = ["NAMES", "Evaluator", "casadi_function", "evaluate"]

#: Names of the generated functions.
NAMES = tuple(sorted(BUILDERS))


@cache
def casadi_function(name: str) -> ca.Function:
    """The generated ``casadi.Function`` called ``name`` (built once, then cached).

    Parameters
    ----------
    name : str
        One of :data:`NAMES`, e.g. ``"tensor_from_poses"``.

    Returns
    -------
    casadi.Function
        With named inputs and outputs, as generated.
    """
    try:
        builder = BUILDERS[name]
    except KeyError:
        raise ValueError(
            f"no generated function {name!r}; expected one of {', '.join(NAMES)}"
        ) from None
    return builder()


def _shape(f: ca.Function, i: int, out: bool) -> tuple[int, ...]:
    sp = f.sparsity_out(i) if out else f.sparsity_in(i)
    rows, cols = sp.size1(), sp.size2()
    return (rows,) if cols == 1 else (rows, cols)


#: Buffer layouts of the functions evaluated so far, by identity (the functions are
#: built once and cached, and the entry keeps each alive): ``(function, input shapes,
#: output shapes)``. Querying CasADi for them took half of an evaluator's start.
_LAYOUTS: dict[int, tuple[ca.Function, list, list]] = {}


def _layout(f: ca.Function) -> tuple[list[tuple[int, ...]], list[tuple[int, ...]]]:
    """The (dense) shapes of ``f``'s inputs and outputs, checked once per function."""
    known = _LAYOUTS.get(id(f))
    if known is not None and known[0] is f:
        return known[1], known[2]
    for i in range(f.n_in()):
        if f.nnz_in(i) != f.numel_in(i):  # pragma: no cover - generator makes dense
            raise ValueError(f"input {i} of {f.name()} is sparse")
    for i in range(f.n_out()):
        if f.nnz_out(i) != f.numel_out(i):  # pragma: no cover
            raise ValueError(f"output {i} of {f.name()} is sparse")
    shapes_in = [_shape(f, i, False) for i in range(f.n_in())]
    shapes_out = [_shape(f, i, True) for i in range(f.n_out())]
    _LAYOUTS[id(f)] = (f, shapes_in, shapes_out)
    return shapes_in, shapes_out


class Evaluator:
    """Buffered, allocation-free evaluation of one generated function.

    Parameters
    ----------
    name : str or casadi.Function
        One of :data:`NAMES`, or a function composed from them (dense inputs and
        outputs), e.g. the fused EKF steps of :mod:`tt1d_ctrl.filters.fused_ekf`.

    Attributes
    ----------
    inputs : list of ndarray
        One preallocated array per input, in the function's input order; write into
        them (``ev.inputs[0][:] = x``) and call :meth:`run`, or pass arguments to
        :meth:`__call__`.
    outputs : list of ndarray
        One array per output: ``(n,)`` for columns, ``(rows, cols)`` otherwise. They
        are views of the result buffers, overwritten by the next evaluation.

    Examples
    --------
    >>> ev = Evaluator("tensor_from_poses")
    >>> (T,) = ev([-0.55, -1.35, -0.61], [0.0, 0.0, 0.0])
    >>> T.shape
    (8,)
    """

    __slots__ = ("_buf", "_eval", "_flat_in", "function", "inputs", "outputs")

    def __init__(self, name: str | ca.Function) -> None:
        f = casadi_function(name) if isinstance(name, str) else name
        self.function = f
        shapes_in, shapes_out = _layout(f)
        self._flat_in = [np.zeros(math.prod(shape)) for shape in shapes_in]
        flat_out = [np.zeros(math.prod(shape)) for shape in shapes_out]
        self._buf, self._eval = f.buffer()
        # CasADi's stubs ask for a size, but its binding takes just the memoryview.
        for i, a in enumerate(self._flat_in):
            self._buf.set_arg(i, memoryview(a))  # type: ignore[call-arg, arg-type]
        for i, a in enumerate(flat_out):
            self._buf.set_res(i, memoryview(a))  # type: ignore[call-arg, arg-type]
        # CasADi stores matrices column-major: a Fortran-order view of the flat buffer.
        self.inputs = [
            a.reshape(shape, order="F")
            for a, shape in zip(self._flat_in, shapes_in, strict=True)
        ]
        self.outputs = [
            a.reshape(shape, order="F")
            for a, shape in zip(flat_out, shapes_out, strict=True)
        ]

    def run(self) -> list[NDArray[np.float64]]:
        """Evaluate on the current :attr:`inputs`; return :attr:`outputs`.

        Returns
        -------
        list of ndarray
            :attr:`outputs` itself: views overwritten by the next evaluation.
        """
        self._eval()
        return self.outputs

    def __call__(self, *args: ArrayLike) -> list[NDArray[np.float64]]:
        """Copy ``args`` into the input buffers, evaluate, return the output views.

        Parameters
        ----------
        *args : array_like
            One value per input, in the function's input order, each broadcastable
            to the shape of its buffer in :attr:`inputs`.

        Returns
        -------
        list of ndarray
            :attr:`outputs` itself: views overwritten by the next evaluation (copy
            them to keep the values).

        Raises
        ------
        ValueError
            If the number of arguments differs from the number of inputs.
        """
        for buf, a in zip(self.inputs, args, strict=True):
            buf[...] = a
        self._eval()
        return self.outputs


def evaluate(name: str, *args: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    """Evaluate a generated function on NumPy arguments; return fresh arrays.

    Parameters
    ----------
    name : str
        One of :data:`NAMES`.
    *args : array_like
        The inputs in the function's order (see its docstring in ``_generated``).

    Returns
    -------
    tuple of ndarray
        One array per output, ``(n,)`` for columns, ``(rows, cols)`` otherwise.
    """
    f = casadi_function(name)
    if len(args) != f.n_in():
        raise ValueError(
            f"{name} takes {f.n_in()} inputs ({', '.join(f.name_in())}), "
            f"got {len(args)}"
        )
    res = f.call([np.asarray(a, dtype=float) for a in args])
    return tuple(
        np.array(r).reshape(_shape(f, i, True), order="F") for i, r in enumerate(res)
    )
