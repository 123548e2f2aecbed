"""The viz node in its own process: what a 3D view needs, from the simulator's joints."""

import math

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from graph_testing import script
from ros_testing import STARTUP_TIMEOUT_S, ChildProcess, spin_until
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from eyerobot_common import graph
from eyerobot_kinematics import JOINT_NAMES, default_scene, forward
from eyerobot_kinematics.transforms import rotation_from_quaternion

pytestmark = pytest.mark.ros

UM = 1e-6


def _matrix(transform) -> np.ndarray:
    T = np.eye(4)
    r, t = transform.rotation, transform.translation
    T[:3, :3] = rotation_from_quaternion([r.x, r.y, r.z, r.w])
    T[:3, 3] = t.x, t.y, t.z
    return T


def _chain(transforms, child: str) -> np.ndarray:
    """base -> `child` through the transforms (by child frame)."""
    by_child = {t.child_frame_id: t for t in transforms}
    T = np.eye(4)
    while child != graph.BASE_FRAME:
        t = by_child[child]
        T = _matrix(t.transform) @ T
        child = t.header.frame_id
    return T


class Watcher:
    def __init__(self, node):
        self.got = {name: [] for name in ('description', 'tf', 'tf_static', 'scene', 'traced',
                                          'tip')}
        for name, cls, spec in [('description', String, graph.ROBOT_DESCRIPTION),
                                ('tf', TFMessage, graph.TF), ('tf_static', TFMessage,
                                                              graph.TF_STATIC),
                                ('scene', MarkerArray, graph.VIZ_SCENE),
                                ('traced', MarkerArray, graph.VIZ_TRACED_PATH),
                                ('tip', PoseStamped, graph.SIM_TIP_POSE)]:
            node.create_subscription(cls, spec.name, self.got[name].append, graph.qos(spec))


def test_the_robot_and_the_scene_as_a_3d_view_sees_them():
    """A late joiner gets the URDF, the fixed transforms and the scene; /tf from the
    simulator's joint states chains to the tip the simulator reports."""
    rclpy.init()
    node = rclpy.create_node('viz_test')
    try:
        with ChildProcess([script('eyerobot-sim'), '--ros-args', '-p', 'timing:=lockstep',
                           '-p', 'fidelity:=ideal']) as sim, \
                ChildProcess([script('eyerobot-viz')]) as viz:
            # Both up (their publishers there) before the watcher joins: it gets the
            # latched ones as a late joiner.
            spin_until(node, lambda: all(node.count_publishers(spec.name) > 0 for spec in (
                graph.ROBOT_DESCRIPTION, graph.TF_STATIC, graph.VIZ_SCENE, graph.SIM_TIP_POSE))
                or sim.proc.poll() is not None or viz.proc.poll() is not None,
                STARTUP_TIMEOUT_S, 'the simulator and the viz node up')
            watch = Watcher(node)
            got = watch.got
            spin_until(node, lambda: all(got[k] for k in ('description', 'tf_static',
                                                          'scene', 'tf', 'tip')),
                       STARTUP_TIMEOUT_S, 'the latched topics and a transform')
            assert '<robot name="eyerobot">' in got['description'][-1].data
            assert [(t.header.frame_id, t.child_frame_id)
                    for t in got['tf_static'][-1].transforms] == [('needle', 'tip')]
            scene = default_scene()
            markers = {m.ns: m for m in got['scene'][-1].markers}
            assert set(markers) == {'eye', 'retina', 'trocar', 'rcm_point'}
            eye = markers['eye']
            assert eye.type == Marker.SPHERE and eye.header.frame_id == graph.BASE_FRAME
            assert eye.scale.x == pytest.approx(2 * scene.eye_radius)
            rcm = markers['rcm_point'].pose.position
            np.testing.assert_allclose([rcm.x, rcm.y, rcm.z], scene.rcm_point)
            tf = got['tf'][-1]
            assert len(tf.transforms) == 6
            T = _chain([*tf.transforms, *got['tf_static'][-1].transforms], 'tip')
            tips = [p for p in got['tip'] if p.header.stamp == tf.transforms[0].header.stamp]
            assert tips, 'a tip pose with the stamp of the transforms'
            p = tips[-1].pose.position
            np.testing.assert_allclose(T[:3, 3], [p.x, p.y, p.z], atol=1e-9)
            assert sim.proc.poll() is None and viz.proc.poll() is None
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_the_traced_path_grows_and_bad_joint_states_are_refused():
    rclpy.init()
    node = rclpy.create_node('viz_trace_test')
    try:
        with ChildProcess([script('eyerobot-viz'), '--ros-args', '-p',
                           'traced_path_every:=1', '-p', 'traced_path_step_m:=1e-5']) as viz:
            watch = Watcher(node)
            publisher = node.create_publisher(JointState, graph.JOINT_STATES.name,
                                              graph.qos(graph.JOINT_STATES))
            spin_until(node, lambda: publisher.get_subscription_count() > 0,
                       STARTUP_TIMEOUT_S, 'the viz node to subscribe')
            q0 = np.array([0.0, 0.0, 0.0, 0.0, 0.02, 0.0])

            def send(q, names=JOINT_NAMES):
                publisher.publish(JointState(name=list(names), position=[float(v) for v in q]))

            # Bad ones first: refused, nothing published, the node keeps running. Each
            # refusal is in its log before the good ones go (their queue keeps 10: the bad
            # ones are not pushed out of it unread).
            send([math.nan, 0, 0, 0, 0.02, 0])
            send(q0[:5], JOINT_NAMES[:5])
            send(q0, [*JOINT_NAMES[:5], 'q9'])
            refusals = ('joint_states refused: positions must be finite',
                        "joint_states refused: no position for the joints ['q5']",
                        "joint_states refused: unknown joints ['q9']")
            spin_until(node, lambda: all(r in viz.output() for r in refusals) or
                       viz.proc.poll() is not None, STARTUP_TIMEOUT_S, 'the three refusals')
            assert viz.proc.poll() is None, viz.output()
            # Then 1 mm along q0 in 11 steps of 0.1 mm; the last is 2 um on (too close).
            qs = [q0 + [k * 1e-4, 0, 0, 0, 0, 0] for k in range(11)] + \
                [q0 + [1.002e-3, 0, 0, 0, 0, 0]]
            for i, q in enumerate(qs):  # each once the one before is out (the topic keeps 10)
                send(q)
                spin_until(node, lambda i=i: len(watch.got['tf']) > i, STARTUP_TIMEOUT_S,
                           f'the transforms of state {i}')
            spin_until(node, lambda: watch.got['traced'] and
                       len(watch.got['traced'][-1].markers[0].points) == 11, STARTUP_TIMEOUT_S,
                       'the traced path of 11 points')
            # The transforms, in order, are the good states' and only theirs: none came of
            # a bad one (it would be first, and one too many).
            rclpy.spin_once(node, timeout_sec=0.2)
            assert len(watch.got['tf']) == len(qs)
            spin_until(node, lambda: watch.got['tf_static'], STARTUP_TIMEOUT_S, 'tf_static')
            static = watch.got['tf_static'][-1].transforms
            for tf, q in zip(watch.got['tf'], qs, strict=True):
                np.testing.assert_allclose(_chain([*tf.transforms, *static], 'tip')[:3, 3],
                                           forward(q)[:3, 3], atol=1e-9)
            line = watch.got['traced'][-1].markers[0]
            assert line.type == Marker.LINE_STRIP and line.ns == 'traced_path'
            last = line.points[-1]
            np.testing.assert_allclose([last.x, last.y, last.z], forward(qs[10])[:3, 3],
                                       atol=1e-12)
            assert viz.stop() == 0
    finally:
        node.destroy_node()
        rclpy.shutdown()
