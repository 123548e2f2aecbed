"""The needle in the spring trocar against beam theory, worked out by hand.

27 G tube, OD 0.41 mm, ID 0.21 mm, steel E = 200 GPa (physics.yaml):
I = pi (0.41^4 - 0.21^4) mm^4 / 64 = 1.2916e-15 m^4, EI = 2.5833e-4 N m^2.
Needle length L = 30 mm (robot.yaml); trocar spring k_t = 100 N/m.
"""

import numpy as np
import pytest

from eyerobot_sim.needle import bent_tip_pose, needle_load, trocar_stiffness_in_series
from eyerobot_sim.physics_model import default_physics

PHYSICS = default_physics()
NEEDLE = PHYSICS.needle
K_TROCAR = PHYSICS.trocar_stiffness_npm
L = 0.030
MM, UM = 1e-3, 1e-6


def needle_along_x(tip=(0.0, 0.0, 0.0)):
    """A needle pose with its tip at `tip`, pointing along +x (tip z axis = base x)."""
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    T[:3, 3] = tip
    return T


def test_the_section_gives_the_bending_stiffness_worked_by_hand():
    assert NEEDLE.area_moment_m4 == pytest.approx(1.2916e-15, rel=1e-4)
    assert NEEDLE.bending_stiffness_nm2 == pytest.approx(2.5833e-4, rel=1e-4)


def test_the_issue_s_figures_follow_tip_stiffness_and_a_force_at_the_trocar():
    EI = NEEDLE.bending_stiffness_nm2
    # A force at the tip: 3 EI / L^3 = 28.7 N/m ("about 30 N/m").
    assert 3 * EI / L ** 3 == pytest.approx(28.70, rel=1e-3)
    # 1 mN at the trocar 20 mm from the hub: w_tip = F a^2 (3L - a) / 6EI = 18.06 um.
    a, F = 20 * MM, 1e-3
    assert F * a * a * (3 * L - a) / (6 * EI) == pytest.approx(18.06 * UM, rel=1e-3)


def test_a_needle_through_the_rcm_feels_nothing():
    T = needle_along_x()
    load = needle_load(T, L, rcm_point=(-10 * MM, 0.0, 0.0), needle=NEEDLE,
                       trocar_npm=K_TROCAR)
    assert load.in_trocar and load.trocar_distance_m == pytest.approx(20 * MM)
    assert load.force_magnitude_n == 0.0
    np.testing.assert_array_equal(bent_tip_pose(T, load), T)


def test_a_lateral_offset_gives_the_series_springs_force_and_the_beam_s_tip():
    # The RCM 10 mm behind the tip (a = 20 mm from the hub) and 100 um off the needle, +y.
    T = needle_along_x()
    load = needle_load(T, L, rcm_point=(-10 * MM, 100 * UM, 0.0), needle=NEEDLE,
                       trocar_npm=K_TROCAR)
    # needle at a: 3 EI / a^3 = 96.87 N/m; with the trocar's 100 N/m in series: 49.21 N/m;
    # F = 49.21 N/m * 100 um = 4.921 mN, along +y (towards the RCM)
    assert trocar_stiffness_in_series(20 * MM, NEEDLE, K_TROCAR) == pytest.approx(49.21,
                                                                                  rel=1e-3)
    np.testing.assert_allclose(load.force_n, [0.0, 4.921e-3, 0.0], rtol=1e-3, atol=1e-12)
    # w_tip = F a^2 (3L - a) / 6EI = 4.921 mN * 400 mm^2 * 70 mm / 1.5500e-3 N m^2 = 88.9 um
    np.testing.assert_allclose(load.tip_deflection_m, [0.0, 88.9 * UM, 0.0], rtol=1e-3,
                               atol=1e-12)
    # The bent needle passes the RCM closer than the rigid one: the trocar spring takes
    # F / k_t = 49.2 um of the 100 um, the needle's bending at a the rest.
    EI = NEEDLE.bending_stiffness_nm2
    bend_at_a = load.force_n[1] * (20 * MM) ** 3 / (3 * EI)
    assert bend_at_a + load.force_n[1] / K_TROCAR == pytest.approx(100 * UM, rel=1e-9)
    # The tip turns towards the force by F a^2 / 2EI = 3.81 mrad, about +z (x turns to +y).
    np.testing.assert_allclose(load.tip_rotation_rad, [0.0, 0.0, 3.810e-3], rtol=1e-3,
                               atol=1e-12)
    bent = bent_tip_pose(T, load)
    np.testing.assert_allclose(bent[:3, 3], [0.0, 88.9 * UM, 0.0], rtol=1e-3, atol=1e-12)
    assert bent[1, 2] == pytest.approx(np.sin(3.810e-3), rel=1e-3)  # the needle axis's y


def test_out_of_the_trocar_there_is_no_force():
    T = needle_along_x()
    before_tip = needle_load(T, L, rcm_point=(1 * MM, 100 * UM, 0.0), needle=NEEDLE,
                             trocar_npm=K_TROCAR)  # the RCM ahead of the tip
    outside = needle_load(T, L, rcm_point=(-10 * MM, 100 * UM, 0.0), needle=NEEDLE,
                          trocar_npm=K_TROCAR, inside_eye=False)
    assert not before_tip.in_trocar and not outside.in_trocar
    assert before_tip.force_magnitude_n == outside.force_magnitude_n == 0.0
