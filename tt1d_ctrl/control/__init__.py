"""The control laws, each owning its parameters.

Two-step sliding mode on tensor outputs with commutation and switching functions
(image-based), IO-linearisation with its references (position-based), and the turn
towards the target.

Layer: above :mod:`tt1d_ctrl.geometry`; independent of filters, vision and the
simulator.
"""
