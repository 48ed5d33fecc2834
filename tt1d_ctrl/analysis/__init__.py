"""Verdicts on a run.

Stability (IB and PB), observability, chattering, and the verdict assembly that
reports read.

Layer: above :mod:`tt1d_ctrl.campaigns` (chattering and Monte Carlo run campaigns).
"""
