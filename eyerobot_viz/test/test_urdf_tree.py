"""The URDF tree's transforms against hand-worked cases and against the kinematics."""

import math

import numpy as np
import pytest

from eyerobot_kinematics import JOINT_NAMES, forward
from eyerobot_sim.urdf import TIP_LINK, robot_urdf
from eyerobot_viz.urdf_tree import UrdfError, UrdfTree

TWO_JOINTS = '''<robot name="two">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="turn" type="revolute">
    <origin xyz="1 0 0" rpy="0 0 0"/><parent link="a"/><child link="b"/>
    <axis xyz="0 0 2"/>
  </joint>
  <joint name="slide" type="prismatic">
    <origin xyz="0 0 0.5" rpy="0 0 0"/><parent link="b"/><child link="c"/>
    <axis xyz="1 0 0"/>
  </joint>
</robot>'''


def test_a_revolute_then_a_prismatic_joint_by_hand():
    tree = UrdfTree(TWO_JOINTS)
    assert tree.root == 'a' and [j.name for j in tree.joints] == ['turn', 'slide']
    # turn by 90 deg about z at (1, 0, 0), then slide 2 along the turned x: the child
    # frame c is at (1, 2, 0.5), its x axis along the parent's y.
    T = tree.link_pose('c', {'turn': math.pi / 2, 'slide': 2.0})
    np.testing.assert_allclose(T[:3, 3], [1.0, 2.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(T[:3, 0], [0.0, 1.0, 0.0], atol=1e-15)
    (parent, child, turn), _ = tree.moving_transforms({'turn': math.pi / 2, 'slide': 2.0})
    assert (parent, child) == ('a', 'b')
    np.testing.assert_allclose(turn[:3, 3], [1.0, 0.0, 0.0])


def test_the_robots_chain_is_the_forward_kinematics():
    tree = UrdfTree(robot_urdf())
    assert [j.name for j in tree.moving_joints] == list(JOINT_NAMES)
    assert [j.child for j in tree.fixed_joints] == [TIP_LINK]
    rng = np.random.default_rng(3)
    for q in rng.uniform([-2e-3, -0.1, -2e-3, -0.1, 0.0, -1.0],
                         [2e-3, 0.1, 2e-3, 0.1, 0.03, 1.0], size=(20, 6)):
        T = tree.link_pose(TIP_LINK, dict(zip(JOINT_NAMES, q, strict=True)))
        np.testing.assert_allclose(T, forward(q), atol=1e-12)


@pytest.mark.parametrize('text, words', [
    ('<robot><link name="a"/>', 'not valid XML'),
    ('<robt/>', 'not <robot>'),
    (TWO_JOINTS.replace('type="revolute"', 'type="planar"'), "type 'planar'"),
    (TWO_JOINTS.replace('xyz="0 0 2"', 'xyz="0 0 0"'), 'the axis is zero'),
    (TWO_JOINTS.replace('xyz="1 0 0" rpy', 'xyz="1 nan 0" rpy'), 'finite numbers'),
    (TWO_JOINTS.replace('<child link="c"/>', '<child link="d"/>'), "unknown link 'd'"),
    (TWO_JOINTS.replace('<link name="c"/>', '<link name="c"/><link name="e"/>'),
     'exactly one root link'),
])
def test_a_bad_urdf_is_refused_with_the_reason(text, words):
    with pytest.raises(UrdfError, match=words):
        UrdfTree(text)


def test_missing_or_non_finite_positions_are_refused():
    tree = UrdfTree(TWO_JOINTS)
    with pytest.raises(UrdfError, match=r"no position for the joints \['slide'\]"):
        tree.moving_transforms({'turn': 0.0})
    with pytest.raises(UrdfError, match='finite'):
        tree.moving_transforms({'turn': math.nan, 'slide': 0.0})
