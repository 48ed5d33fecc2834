"""Reports of a run.

Figures, the Markdown/HTML document, the errata table.

Layer: above :mod:`tt1d_ctrl.analysis`; only the CLI is above it.
"""
