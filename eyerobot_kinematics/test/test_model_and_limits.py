"""The robot model file, the limits it implies, and the limit checks."""

import math

import numpy as np
import pytest
import yaml

from eyerobot_kinematics import (
    ACTUATOR_NAMES,
    ModelFileError,
    UnreachableTarget,
    check_limits,
    default_model,
    joints_to_actuators,
    limit_violations,
    load_model,
    within_limits,
)
from eyerobot_kinematics.model import DEFAULT_MODEL_FILE

MM = 1e-3


def test_default_model_has_the_design_values():
    m = default_model()
    assert (m.l1, m.l2, m.l3) == (0.0325, 0.00133, 0.0405)
    assert (m.d1, m.d2, m.d3, m.d4) == (0.022, 0.020, 0.022, 0.05535)
    assert m.pcjm_spacing == 0.017
    assert tuple(a.name for a in m.actuators) == ACTUATOR_NAMES
    np.testing.assert_array_equal(m.actuator_lower[:5], [-0.025] * 4 + [0.0])
    np.testing.assert_array_equal(m.actuator_upper[:5], [0.025] * 4 + [0.05])
    np.testing.assert_array_equal(m.actuator_max_speed[:5], [0.005] * 5)
    np.testing.assert_array_equal(m.pose('home'), np.zeros(6))


def test_joint_box_by_hand():
    # |q1| <= atan((25 + 25) / 17) = 71.22 deg; q0 = L2 within +-25 mm; q4 = L5 in [0, 50] mm.
    m = default_model()
    assert m.joint_upper[1] == pytest.approx(math.atan(50 / 17))
    assert m.joint_lower[3] == pytest.approx(-math.atan(50 / 17))
    assert (m.joint_lower[0], m.joint_upper[4]) == (-0.025, 0.05)


def test_unknown_pose_name_is_refused():
    with pytest.raises(KeyError, match="no named pose 'nowhere'"):
        default_model().pose('nowhere')


def _write_model(tmp_path, edit):
    data = yaml.safe_load(DEFAULT_MODEL_FILE.read_text())
    edit(data)
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_changed_length_loads_and_is_used(tmp_path):
    def longer_needle(data):
        data['dh'][4][3] = 0.06  # d4
    model = load_model(_write_model(tmp_path, longer_needle))
    assert model.d4 == 0.06


@pytest.mark.parametrize('edit, message', [
    (lambda d: d['dh'][2].__setitem__(5, 0.0), 'row 3 .*alpha'),
    (lambda d: d['dh'][1].__setitem__(1, 'prismatic'), 'row 2 .*revolute'),
    (lambda d: d['dh'].pop(), '6 rows'),
    (lambda d: d.pop('pcjm_spacing'), 'malformed'),
    (lambda d: d.__setitem__('pcjm_spacing', -1.0), 'pcjm_spacing'),
    (lambda d: d['dh'][0].__setitem__(3, 'abc'), 'malformed'),
    (lambda d: d['dh'][0].__setitem__(3, float('nan')), 'finite'),
    (lambda d: d['actuators'][0].__setitem__(2, -0.03), 'lower < upper'),
    (lambda d: d['actuators'].reverse(), 'in order'),
    (lambda d: d['named_poses'].__setitem__('bad', [0, 0]), "'bad' needs 6"),
])
def test_a_bad_model_file_is_refused_with_the_reason(tmp_path, edit, message):
    with pytest.raises(ModelFileError, match=message):
        load_model(_write_model(tmp_path, edit))


def test_unreadable_model_files_are_refused(tmp_path):
    with pytest.raises(ModelFileError, match='cannot read'):
        load_model(tmp_path / 'missing.yaml')
    corrupt = tmp_path / 'corrupt.yaml'
    corrupt.write_text('dh: [[q0, prismatic\n')
    with pytest.raises(ModelFileError, match='cannot read'):
        load_model(corrupt)


def test_limit_violation_named_from_a_pcjm_angle_alone():
    # q1 = atan(30/17) is inside the joint box (71.2 deg) but needs L1 = -30 mm.
    q = np.array([0.0, math.atan(30 / 17), 0, 0, 0, 0])
    np.testing.assert_allclose(joints_to_actuators(q)[0], -30 * MM)
    violations = limit_violations(q)
    assert [v.name for v in violations] == ['L1']
    assert str(violations[0]) == 'L1 = -30.000000 mm is outside [-25.000, 25.000] mm'
    with pytest.raises(UnreachableTarget, match='L1 = -30.000000 mm'):
        check_limits(q)


def test_within_limits_batch_and_edges():
    m = default_model()
    q = np.zeros((4, 6))
    q[1, 4] = m.actuator_upper[4]          # on the L5 limit: allowed
    q[2, 4] = m.actuator_upper[4] + 1e-6   # beyond it
    q[3, 5] = 4.0                          # beyond R6's pi
    np.testing.assert_array_equal(within_limits(q), [True, True, False, False])
    violations = limit_violations(q)
    assert {(v.name, v.index) for v in violations} == {
        ('q4', (2,)), ('L5', (2,)), ('q5', (3,)), ('R6', (3,))}
    with pytest.raises(UnreachableTarget) as info:
        check_limits(q)
    assert info.value.indices == ((2,), (3,))


def test_angle_violations_are_shown_in_radians_and_degrees():
    q = np.array([0, 0, 0, 0, 0, 3.5])
    assert 'R6 = 3.500000 rad (200.535 deg)' in str(limit_violations(q)[-1])
