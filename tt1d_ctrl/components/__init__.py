"""The package's own components: its laws and pose filters, each with its spec.

Each module declares one component's spec (:mod:`tt1d_ctrl.contracts`), which
:mod:`tt1d_ctrl.registry` finds by name, as it finds those of installed packages.
"""
