"""The seed's entry procedure: align, translate, insert, always clear of the trocar wall;
and the way out, the entry in reverse."""

import numpy as np
import pytest

from eyerobot_kinematics import (
    actuators_to_joints,
    default_scene,
    forward,
    joints_to_actuators,
    rcm_depth,
    rcm_error,
    rcm_inverse,
    trocar_alignment,
)
from eyerobot_kinematics.contacts import TROCAR, contacts_at
from eyerobot_planner.entry import (
    ALIGN,
    INSERT,
    PIVOT,
    PIVOT_STEPS,
    RETRACT,
    TRANSLATE,
    WITHDRAW,
    EntryError,
    entry_plan,
    retract_plan,
)

SCENE = default_scene()
MM = 1e-3


def _along(q_from, q_to, count=200):
    """Configurations between two waypoints, linear in the actuators (as the controller moves)."""
    a0, a1 = joints_to_actuators(q_from), joints_to_actuators(q_to)
    return actuators_to_joints(a0 + np.linspace(0, 1, count)[:, None] * (a1 - a0))


def test_entry_from_home_aligns_translates_inserts():
    plan = entry_plan(np.zeros(6), SCENE)
    assert [w.phase for w in plan] == [ALIGN, TRANSLATE, INSERT]
    alignment = trocar_alignment(SCENE.trocar_outer, SCENE.trocar_inner)
    assert (plan[0].q[1], plan[0].q[3]) == (alignment.q1, alignment.q3)
    # After the translation the needle line is the trocar axis, the tip before the trocar.
    assert rcm_error(plan[1].q, SCENE.trocar_outer) < 1e-12
    assert rcm_error(plan[1].q, SCENE.trocar_inner) < 1e-12
    assert rcm_depth(plan[1].q, SCENE.trocar_outer) <= -1 * MM + 1e-12
    # The insertion ends 3 mm past the RCM.
    assert rcm_depth(plan[2].q, SCENE.rcm_point) == pytest.approx(3 * MM, abs=1e-12)
    assert all(w.duration_s > 0 for w in plan)


def test_the_needle_stays_on_the_trocar_axis_during_insertion():
    plan = entry_plan(np.zeros(6), SCENE)
    q_insert = _along(plan[1].q, plan[2].q)
    assert rcm_error(q_insert, SCENE.trocar_outer).max() < 1e-9
    assert rcm_error(q_insert, SCENE.trocar_inner).max() < 1e-9


def test_no_phase_touches_the_eye_or_the_trocar():
    plan = entry_plan(np.zeros(6), SCENE)
    q = np.zeros(6)
    for waypoint in plan:
        for config in _along(q, waypoint.q, 100):
            assert contacts_at(config, SCENE) == [], waypoint.phase
        q = waypoint.q


def test_an_extended_needle_is_retracted_first():
    start = np.array([0.0, 0.0, 0.0, 0.0, 1 * MM, 0.0])
    plan = entry_plan(start, SCENE)
    assert plan[0].phase == RETRACT and plan[0].q[4] == 0.0


def test_home_read_a_few_nanometres_out_needs_no_retract_step():
    # Noisy sensors put home's L5 (on its lower limit, 0) a few nm out.
    q = np.zeros(6)
    q[4] = 3e-9
    assert [w.phase for w in entry_plan(q, SCENE)] == [ALIGN, TRANSLATE, INSERT]
    q[4] = 2e-6  # out by more than RETRACTED_WITHIN_M (1 um): retracted first
    assert entry_plan(q, SCENE)[0].phase == RETRACT


def test_no_entry_from_inside_the_eye():
    plan = entry_plan(np.zeros(6), SCENE)
    with pytest.raises(EntryError, match='already inside the eye'):
        entry_plan(plan[-1].q, SCENE)


def test_a_trocar_the_needle_cannot_clear_is_refused():
    # A trocar 6.5 mm longer, towards the robot: the retracted tip (7 mm before the
    # outer end of the default trocar) would be inside it.
    longer = SCENE.trocar_outer - 6.5 * MM * SCENE.trocar_axis
    with pytest.raises(EntryError, match='cannot retract clear'):
        entry_plan(np.zeros(6), SCENE, trocar_points=(longer, SCENE.trocar_inner))
    with pytest.raises(EntryError, match='trocar'):  # an inner end outside the eye
        entry_plan(np.zeros(6), SCENE, trocar_points=(longer, SCENE.trocar_outer))


def test_given_trocar_points_override_the_scene():
    # 0.3 mm sideways and 0.1 mm deeper, so that the inner end stays inside the wall.
    shift = 0.3 * MM * SCENE.shape_plane_axes[0] + 0.1 * MM * SCENE.trocar_axis
    plan = entry_plan(np.zeros(6), SCENE, trocar_points=(SCENE.trocar_outer + shift,
                                                         SCENE.trocar_inner + shift))
    end = forward(plan[-1].q)[:3, 3]
    assert rcm_error(plan[-1].q, SCENE.trocar_inner + shift) < 1e-12
    assert np.linalg.norm(end - (SCENE.trocar_inner + shift)) == pytest.approx(3 * MM)


def test_retract_pivots_onto_the_axis_then_withdraws_along_it_and_clears_the_eye():
    rcm, axis = SCENE.rcm_point, SCENE.trocar_axis
    tip = SCENE.shape_centre + 1 * MM * SCENE.shape_plane_axes[0]  # off the axis
    q = rcm_inverse(tip, rcm)
    plan = retract_plan(q, SCENE)
    assert [w.phase for w in plan] == [PIVOT] * PIVOT_STEPS + [WITHDRAW, RETRACT]
    radius = np.linalg.norm(tip - rcm)
    previous = q
    for waypoint in plan[:PIVOT_STEPS]:  # about the RCM, at the tip's distance from it
        for between in _along(previous, waypoint.q, 20):
            assert rcm_error(between, rcm) < 1e-6
            assert all(c.body == TROCAR for c in contacts_at(between, SCENE))
        assert abs(np.linalg.norm(forward(waypoint.q)[:3, 3] - rcm) - radius) < 1e-9
        previous = waypoint.q
    pivoted = forward(plan[PIVOT_STEPS - 1].q)[:3, 3]
    np.testing.assert_allclose(pivoted, rcm + radius * axis, atol=1e-9)  # on the axis
    # Out along the axis, clearance_m (1 mm) before the outer end; only the needle moves.
    withdrawn = plan[PIVOT_STEPS]
    np.testing.assert_allclose(forward(withdrawn.q)[:3, 3],
                               SCENE.trocar_outer - 1 * MM * axis, atol=1e-9)
    np.testing.assert_allclose(withdrawn.q[:4], plan[PIVOT_STEPS - 1].q[:4])
    travel = radius + np.linalg.norm(rcm - SCENE.trocar_outer) + 1 * MM
    assert withdrawn.duration_s == pytest.approx(travel / 2e-3)  # at the insertion speed
    for between in _along(plan[PIVOT_STEPS - 1].q, withdrawn.q):
        assert contacts_at(between, SCENE) == []
    assert plan[-1].q[4] == 0.0  # then all the way back


def test_retract_from_outside_the_eye_is_refused():
    with pytest.raises(EntryError, match='not inside the eye'):
        retract_plan(np.zeros(6), SCENE)
