"""Faults of the real robot injected in the realistic simulator, each found by the
controller: the controller core on the simulator core in one process (no ROS), the
needle through the RCM at the shape's centre, moving to and fro by manual moves.

The sim times to detect printed here are the table of docs/guides/control.md ("Faults of
the robot").
"""

import numpy as np
import pytest

from eyerobot_bringup.experiment import Experiment
from eyerobot_control.control import Event, Refused, Source, State
from eyerobot_kinematics import default_scene, joints_to_actuators, rcm_inverse

SCENE = default_scene()
PERIOD_S = 0.002  # the graph's control period (eyerobot.yaml)
START = joints_to_actuators(rcm_inverse(SCENE.shape_centre, SCENE.rcm_point))
MOVE_M = np.array([0.4e-3, 0.0, 0.0])  # to and fro along x, from the shape's centre
FAULT_AT_S = 0.2


# For the eye moving onto the needle: the tip 1.05 mm before the retina's pole, just inside
# the safe region, on the trocar's axis.
DEEP = joints_to_actuators(rcm_inverse(
    SCENE.eye_centre + (SCENE.safe_radius - 0.05e-3) * SCENE.trocar_axis, SCENE.rcm_point))


def _run(faults: str, seconds: float = 1.0, start=START):
    """Move to and fro until the controller holds or faults (or `seconds` of sim time).
    Returns (the experiment, the time of the period that found it or None, the
    set-points sent since)."""
    experiment = Experiment(task='hold', fidelity='realistic', params={
        'sim': {'faults': faults, 'initial_actuators': list(start)},
        'control_period_s': PERIOD_S})
    experiment.reset()
    controller = experiment.controller
    moves, found, after = 0, None, []
    controller.accept_delta(MOVE_M, moves, Source.MANUAL)
    while experiment.t_s < seconds and (found is None or experiment.t_s < found + 0.2):
        t = experiment.t_s
        out = experiment.period()
        if found is not None and out.actuators is not None:
            after.append(out.actuators)
        elif found is None and controller.state in (State.HOLDING, State.FAULT):
            found = t
        if any(event == Event.REACHED for event, *_ in out.events):
            moves += 1
            controller.accept_delta(MOVE_M * (2 if moves % 2 == 0 else -2), moves,
                                    Source.MANUAL)
    return experiment, found, after


@pytest.fixture(scope='module')
def no_fault():
    return _run('', seconds=1.5)


def test_without_a_fault_the_watches_stay_quiet(no_fault):
    experiment, found, _ = no_fault
    assert found is None, experiment.controller.text
    assert experiment.controller.state in (State.IDLE, State.TRACKING)


# fault, the state and the words the controller says, the most sim time to find it [s]
FAULTS = [
    ('stall L2 at 0.2', State.FAULT, 'actuator L2 stalled', 0.05),
    ('slip L3 at 0.2', State.FAULT, 'actuator L3 slipped', 0.05),
    ('sensor_freeze L3 at 0.2', State.FAULT, 'the sensor of L3 read the same for 10 states',
     None),
    ('sensor_jump L4 at 0.2 by 2e-4', State.FAULT, 'the sensor of L4 jumped', None),
    ('trocar_shift at 0.2 by 0 2e-4 0', State.FAULT, 'the needle pushes the trocar', 0.2),
    # The eye 2 mm towards the needle along the trocar's axis over 0.2 s: the retina's pole
    # comes 2 mm nearer the tip, which starts 1.05 mm from it and backs off by the first
    # manual move meanwhile.
    (f'eye_move at 0.2 by {" ".join(str(-2e-3 * v) for v in SCENE.trocar_axis)}',
     State.FAULT, 'the needle touches the retina: its tip feels', 0.3),
]


@pytest.mark.parametrize('faults, state, words, most_s', FAULTS,
                         ids=[f[0].split(' at')[0] for f in FAULTS])
def test_each_fault_is_found_said_and_the_robot_holds(faults, state, words, most_s):
    experiment, found, after = _run(faults, start=DEEP if faults.startswith('eye_move') else START)
    controller = experiment.controller
    assert found is not None, f'{faults}: not found'
    print(f'{faults}: found after {(found - FAULT_AT_S) * 1e3:.0f} ms of sim time: '
          f'{controller.text}')
    assert controller.state == state and words in controller.text, controller.text
    if 'sensor_freeze' in faults:
        # Hand-worked: the reading of the state at 0.2 s is the first frozen one; its 10th
        # repeat is the state at 0.22 s, whose period finds it.
        assert found == pytest.approx(FAULT_AT_S + 10 * PERIOD_S)
    elif 'sensor_jump' in faults:
        assert found == pytest.approx(FAULT_AT_S)  # the first reading that jumped
    elif 'eye_move' in faults:
        # Not before the retina can reach the tip: 1.05 mm of the eye's 2 mm in 0.2 s.
        assert FAULT_AT_S + 0.1 <= found <= FAULT_AT_S + most_s
    else:
        assert FAULT_AT_S <= found <= FAULT_AT_S + most_s
    assert after == [], 'set-points were sent after the fault'  # the robot holds


def test_after_a_frozen_sensor_resume_leaves_the_robot_idle_and_a_move_finds_it_again():
    experiment, found, _ = _run('sensor_freeze L3 at 0.2')
    controller = experiment.controller
    controller.resume()
    assert controller.state == State.IDLE
    controller.accept_delta(-MOVE_M, 100, Source.MANUAL)
    for _ in range(40):
        experiment.period()
    assert controller.state == State.FAULT and 'sensor of L3' in controller.text


def test_after_a_sensor_jump_resume_is_refused_while_the_sensor_reads_off():
    experiment, _, _ = _run('sensor_jump L4 at 0.2 by 2e-4')
    with pytest.raises(Refused, match='L4 reads .* off its last trusted reading'):
        experiment.controller.resume()
    assert experiment.controller.state == State.FAULT
