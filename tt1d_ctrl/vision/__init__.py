"""Cameras and images.

Central camera models (unified sphere, pinhole), rendered marker scenes, feature
detection, matching and tracking into bearings.

Layer: above :mod:`tt1d_ctrl.geometry` (tracking verifies tracks with the tensor).
"""
