"""Geometry of the 1D trifocal tensor.

The tensor of poses and the trifocal constraint (:mod:`.tensor`), its estimation
from bearing triplets with the calibration constraints, RANSAC and degeneracy
detection (:mod:`.estimation`), the fixed-view fit (:mod:`.fixed_views`) and pose
recovery (:mod:`.recovery`).

Layer: above the conventions and the generated functions; below everything else.
"""
