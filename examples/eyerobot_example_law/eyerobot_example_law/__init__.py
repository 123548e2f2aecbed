"""An example control law: the rcm law with the needle's bevel turned to a set side.

The rcm law puts the tip on the path with the needle line through the RCM; that leaves
one degree of freedom, the needle's roll q5, which it keeps where it is. This law
resolves it otherwise: it turns the roll to BEVEL_ROLL_RAD as it goes, no faster than
the controller lets the roll actuator move in one period.
"""

import math

import numpy as np

from eyerobot_control.laws import RcmLaw
from eyerobot_kinematics import rcm_inverse

BEVEL_ROLL_RAD = math.pi / 4  # the side the bevel faces [rad] (an example's choice)


class BevelLaw(RcmLaw):
    name = 'rcm_bevel'
    description = "rcm, the needle's bevel turned to 45 degrees as it goes"

    def solve(self, controller, tip):
        if not controller.inside_eye:
            return super().solve(controller, tip)
        roll = controller.roll()
        most = (controller.model.actuator_max_speed[5] * controller.config.actuator_speed_share
                * controller.period_s)  # the roll's step in one period [rad]
        roll += float(np.clip(BEVEL_ROLL_RAD - roll, -most, most))
        return rcm_inverse(tip, controller.scene.rcm_point, roll=roll,
                           model=controller.model, check=False)
