"""The viz node (`eyerobot-viz`): what a 3D view (Foxglove, RViz) needs to show the robot
in the eye, published by the graph and so recorded in every bag.

`/robot_description` (the URDF, latched), `/tf_static` and `/tf` from the simulator's
`/joint_states` (robot_state_publisher's work: urdf_tree.UrdfTree), `viz/scene` (the eye,
retina, trocar, RCM point and planned path) and `viz/traced_path` (the tip's path so
far). A joint state that names other joints or holds a non-finite position is refused
with a warning. The topics: docs/guides/operating.md, "Seeing the robot".
"""

import time

import numpy as np
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from eyerobot_common import graph, parameters, schema
from eyerobot_common.nodes import run_node
from eyerobot_kinematics import load_scene
from eyerobot_kinematics.transforms import quaternion_from_rotation
from eyerobot_sim.urdf import TIP_LINK, robot_urdf

from .markers import scene_markers, traced_markers
from .urdf_tree import UrdfError, UrdfTree

PARAMETERS = schema.beside(__file__, 'viz')  # viz.params.yaml


def transform_message(parent: str, child: str, T: np.ndarray, stamp) -> TransformStamped:
    message = TransformStamped()
    message.header.stamp, message.header.frame_id, message.child_frame_id = stamp, parent, child
    t, q = message.transform.translation, message.transform.rotation
    t.x, t.y, t.z = (float(v) for v in T[:3, 3])
    q.x, q.y, q.z, q.w = (float(v) for v in quaternion_from_rotation(T[:3, :3]))
    return message


class VizNode(Node):

    def __init__(self, **node_kwargs):
        super().__init__('viz', namespace=graph.NAMESPACE, **node_kwargs)
        values = parameters.declare_parameters(self, PARAMETERS)
        self.step_m = values['traced_path_step_m']
        self.publish_every = values['traced_path_every']
        self.max_points = values['max_traced_points']
        self.scene = load_scene(values['scene_file'] or None)
        urdf = robot_urdf()
        self.tree = UrdfTree(urdf)
        self.joint_names = {j.name for j in self.tree.moving_joints}
        self.traced: list[np.ndarray] = []
        self.refused = 0
        self._states = 0
        self._traced_stamp = None
        self._last_warning = ('', 0.0)

        def publisher(cls, spec):
            return self.create_publisher(cls, spec.name, graph.qos(spec))

        self._tf_pub = publisher(TFMessage, graph.TF)
        self._scene_pub = publisher(MarkerArray, graph.VIZ_SCENE)
        self._traced_pub = publisher(MarkerArray, graph.VIZ_TRACED_PATH)
        publisher(String, graph.ROBOT_DESCRIPTION).publish(String(data=urdf))
        stamp = self.get_clock().now().to_msg()
        publisher(TFMessage, graph.TF_STATIC).publish(TFMessage(transforms=[
            transform_message(j.parent, j.child, j.transform(), stamp)
            for j in self.tree.fixed_joints]))
        self._scene_pub.publish(scene_markers(self.scene))
        self.create_subscription(JointState, graph.JOINT_STATES.name, self._on_joint_states,
                                 graph.qos(graph.JOINT_STATES))
        self.create_subscription(Path, graph.PLANNED_PATH.name, self._on_plan,
                                 graph.qos(graph.PLANNED_PATH))
        self.get_logger().info(f'viz up: {len(self.tree.joints)} joints, scene {self.scene.source}')

    def _on_joint_states(self, message: JointState) -> None:
        try:
            if len(message.name) != len(message.position):
                raise UrdfError(f'{len(message.name)} names but {len(message.position)} '
                                'positions')
            positions = dict(zip(message.name, (float(p) for p in message.position),
                                 strict=True))
            unknown = sorted(set(positions) - self.joint_names)
            if unknown:
                raise UrdfError(f'unknown joints {unknown}')
            moving = self.tree.moving_transforms(positions)
        except UrdfError as error:
            self.refused += 1
            self._warn(f'joint_states refused: {error}')
            return
        stamp = message.header.stamp
        self._tf_pub.publish(TFMessage(transforms=[
            transform_message(parent, child, T, stamp) for parent, child, T in moving]))
        tip = self.tree.link_pose(TIP_LINK, positions)[:3, 3]
        if not self.traced or np.linalg.norm(tip - self.traced[-1]) >= self.step_m:
            self.traced.append(tip)
            del self.traced[:-self.max_points]
            self._traced_stamp = stamp
        self._states += 1
        if self._states % self.publish_every == 0 and self._traced_stamp is not None:
            self._traced_pub.publish(traced_markers(self.traced, self._traced_stamp))
            self._traced_stamp = None  # nothing new since

    def _warn(self, text: str) -> None:
        """Each new reason at once; the same one again at most once a second (a flood)."""
        now = time.monotonic()
        if text != self._last_warning[0] or now - self._last_warning[1] >= 1.0:
            self.get_logger().warning(text)
            self._last_warning = (text, now)

    def _on_plan(self, message: Path) -> None:
        points = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z)
                           for p in message.poses], dtype=float).reshape(-1, 3)
        if not np.isfinite(points).all():
            self._warn('planned_path refused: a position is not finite')
            return
        self._scene_pub.publish(scene_markers(self.scene, points))
        self.traced.clear()  # a new plan: trace anew


def main(args=None) -> None:
    run_node(VizNode, 'eyerobot-viz', args)
