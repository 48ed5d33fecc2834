"""Symbolic derivations (sympy) and the generator of ``tt1d_ctrl/_generated``.

Nothing in ``tt1d_ctrl`` imports this package at run time; only ``tt1d derive`` does.
Each module derives one topic from first principles and checks every claimed
identity symbolically (an ``AssertionError`` stops the generator):

* ``tensor``: the 1D trifocal tensor from projection matrices (theory §2);
* ``dynamics``: element dynamics, decoupling matrices, the orientation step (theory §4);
* ``estimation_model``: the discrete model, EKF measurement, observability and the
  input-output linearising law (theory §5-§7);
* ``emit``: deterministic printing of CasADi builders and of the LaTeX summary.
"""
