"""Assembly: a scenario's components, found by name and put together.

Between the runtime (a controller driven by observations) and the simulator: the
scheme's law and filter of a scenario (:mod:`tt1d_ctrl.assembly.components`), the
controller built from them (:mod:`tt1d_ctrl.assembly.build`), and the lines said
where a scenario is outside its components' design
(:mod:`tt1d_ctrl.assembly.design`). The simulator, ``tt1d replay`` and a robot's own
program all build their controllers here.
"""
