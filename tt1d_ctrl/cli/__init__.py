"""The ``tt1d`` command line.

:mod:`.main` dispatches to one module per subcommand.

Layer: the top; nothing in the package imports it.
"""
