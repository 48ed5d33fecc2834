"""The simulator and its scenario.

The robot under held commands, the bearing sensors (ideal and rendered), the tensor
meter, the per-step control of both schemes, the closed loop, the scenario files and
the run's outputs.

Layer: composes control, filters and vision; below campaigns, analysis, report and
the CLI.
"""
