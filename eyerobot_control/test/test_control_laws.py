"""Each control law drives the simulator core through the heart (no ROS)."""

import pytest
from control_harness import run

from eyerobot_control.control import RCM, State

UM = 1e-6


@pytest.fixture(scope='module')
def rcm_run():
    return run(RCM)


def test_the_rcm_law_traces_the_heart_through_the_trocar(rcm_run):
    path = rcm_run['path']
    assert rcm_run['final_state'] == State.DONE
    assert rcm_run['reached'] == list(range(path.count))
    assert max(rcm_run['tip_error_at_reach']) < 1 * UM
    assert max(rcm_run['rcm_error']) < 1 * UM


@pytest.mark.parametrize('law', ['jacobian', 'delta_ik'])
def test_the_seed_laws_trace_the_heart_but_leave_the_rcm(law, rcm_run):
    result = run(law)
    path = result['path']
    assert result['final_state'] == State.DONE
    assert result['reached'] == list(range(path.count))
    drift = max(result['tip_error_at_reach'])
    if law == 'jacobian':  # it steers the tip onto each sample: reached within the tolerance
        assert drift <= 1 * UM
    else:
        # The seed's delta-IK adds each delta to FK of where the robot is: what is left of
        # the last sample (up to the 1 um tolerance) carries over, and adds up.
        assert 1 * UM < drift < path.count * 1 * UM
    # They keep the needle's orientation, not the RCM: the needle line wanders off the
    # trocar point by about the shape's size. Reported, not hidden.
    worst = max(result['rcm_error'])
    print(f'{law}: tip error at reach max {drift / UM:.2f} um, RCM error max '
          f'{worst / UM:.1f} um (rcm law: '
          f'{max(rcm_run["rcm_error"]) / UM:.4f} um)')
    assert worst > 100 * UM
