"""Many runs.

Monte Carlo campaigns over sweep tables, the noise-seed Monte Carlo of a scenario,
and the benchmark.

Layer: above :mod:`tt1d_ctrl.sim`.
"""
