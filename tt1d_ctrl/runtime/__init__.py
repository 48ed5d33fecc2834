"""The runtime controller a robot runs: observations and odometry in, commands out.

:class:`~tt1d_ctrl.runtime.controller.RuntimeController` owns the tracking, the tensor
estimate (:mod:`tt1d_ctrl.runtime.estimator`, :mod:`tt1d_ctrl.runtime.meter`), the PB
filter and the law (:mod:`tt1d_ctrl.runtime.steppers`); the simulator
(:mod:`tt1d_ctrl.sim`) is one of its clients.
"""
