"""The step response of the control laws on the realistic simulator, in-process."""

import pytest

from eyerobot_bringup.compare import LAWS
from eyerobot_bringup.step_response import STEP_M, step_response

UM = 1e-6
T = 0.002  # the demo's control period [s]
BY_NAME = {law.name: law for law in LAWS}


@pytest.mark.parametrize('name, overshoots', [('jacobian_overdamped', False),
                                              ('jacobian_critical', False),
                                              ('jacobian_overshooting', True)])
def test_the_jacobian_gain_decides_whether_the_step_overshoots(name, overshoots):
    # eyerobot_bringup.compare: with one period of sensor latency the loop is
    # x(k+1) = x(k) + g (r - x(k-1)); it has complex poles (overshoot) above g = 1/4.
    law = BY_NAME[name]
    response = step_response(law.law, T, 'realistic', law.config(T))
    assert response.reach_time_s is not None
    assert response.progress_m[0] < -0.9 * STEP_M  # it starts a step away
    if overshoots:
        assert response.overshoot_m > 0.5 * UM
    else:
        assert response.overshoot_m == 0.0
        assert -1 * UM <= response.final_m < 0  # stops short, within the reach tolerance


def test_the_rcm_law_settles_on_the_goal():
    response = step_response('rcm', T, 'realistic')
    assert response.reach_time_s is not None
    assert abs(response.final_m) < 0.1 * UM
