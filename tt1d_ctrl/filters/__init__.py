"""Pose filters whose measurements are tensor elements.

The EKF (filterpy), its UKF variant and the same EKF fused into one CasADi function
per step.

Layer: above :mod:`tt1d_ctrl.geometry`; independent of control, vision and the
simulator.
"""
