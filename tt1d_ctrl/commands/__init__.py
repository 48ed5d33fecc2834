"""Subcommands of the ``tt1d`` command line, one module each (see ``tt1d_ctrl.cli``)."""
