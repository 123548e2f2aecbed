"""The controller core driving the simulator core in one process, no ROS.

For figures that need no node graph (eyerobot_bringup.step_response, bench/tracking.py):
each `period()` measures (the actuators, and in realistic the needle's force on the
trocar and the retina's on its tip, as sim/trocar_force and sim/tip_force carry them),
runs one control period of the controller, sends its set-points (if any) and steps the
simulator by the control period, as the controller and sim nodes do over topics in
lockstep.
"""

import numpy as np


class InProcessLoop:
    """A Controller on an EyeRobotSim, one control period at a time; `t` is sim time [s]."""

    def __init__(self, controller, sim):
        self.controller, self.sim, self.t = controller, sim, 0.0
        self.period_s = controller.config.control_period_s
        self._steps = round(self.period_s / sim.dt)

    def measure(self) -> None:
        self.controller.measure(self.sim.measured_positions(), self.t)
        self.controller.measure_force(self.sim.needle.force_magnitude_n,
                                      float(np.linalg.norm(self.sim.retina_force())))

    def period(self):
        """One control period; returns the controller's StepOutput (events, request)."""
        self.measure()
        out = self.controller.step(self.t)
        if out.actuators is not None:
            self.sim.set_targets(out.actuators)
        self.sim.step(self._steps)
        self.t += self.period_s
        return out
