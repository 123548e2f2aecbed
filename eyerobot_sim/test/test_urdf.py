"""The generated URDF is the kinematics model: PyBullet's tip pose equals forward(q)."""

import os
import tempfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from eyerobot_kinematics import JOINT_NAMES, actuators_to_joints, default_model, forward
from eyerobot_kinematics.transforms import rotation_from_quaternion
from eyerobot_sim.bullet import pybullet
from eyerobot_sim.urdf import MOVING_LINKS, TIP_LINK, robot_urdf


@pytest.fixture(scope='module')
def robot():
    client = pybullet.connect(pybullet.DIRECT)
    with tempfile.NamedTemporaryFile('w', suffix='.urdf', delete=False) as file:
        file.write(robot_urdf())
    body = pybullet.loadURDF(file.name, useFixedBase=True, physicsClientId=client,
                             flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
    os.unlink(file.name)
    names = {pybullet.getJointInfo(body, i, physicsClientId=client)[1].decode(): i
             for i in range(pybullet.getNumJoints(body, physicsClientId=client))}
    yield client, body, names
    pybullet.disconnect(client)


def test_urdf_names_the_joints_and_links():
    root = ET.fromstring(robot_urdf())
    assert [j.get('name') for j in root.iter('joint')] == [*JOINT_NAMES, 'tip_joint']
    assert [link.get('name') for link in root.iter('link')] == ['base', *MOVING_LINKS, TIP_LINK]


def test_pybullet_tip_pose_equals_forward_kinematics(robot):
    client, body, joints = robot
    tip = joints['tip_joint']  # a fixed joint's index is its child link's index
    rng = np.random.default_rng(4)
    m = default_model()
    for a in rng.uniform(m.actuator_lower, m.actuator_upper, (200, 6)):
        q = actuators_to_joints(a)
        for name, value in zip(JOINT_NAMES, q, strict=True):
            pybullet.resetJointState(body, joints[name], value, physicsClientId=client)
        # Index 0/1 is the link's inertial frame, which the URDF puts on the link frame;
        # PyBullet stores the link frame itself (index 4/5) in single precision.
        state = pybullet.getLinkState(body, tip, computeForwardKinematics=True,
                                      physicsClientId=client)
        T = forward(q)
        np.testing.assert_allclose(state[0], T[:3, 3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(rotation_from_quaternion(state[1]), T[:3, :3], rtol=0,
                                   atol=1e-12)
