"""The planner node (`eyerobot-planner`): plans the shape and serves its samples.

Answers `request_next_sample` (eyerobot_msgs/SampleRequest) with the sample
asked for on `path_sample` (eyerobot_msgs/PathSample): asking for k gets k,
asking again gets k again; a request past the end is logged and not answered.
Publishes the whole plan on `planned_path` (nav_msgs/Path, transient local).
The `start_path` service (eyerobot_msgs/StartPath) plans another shape at run
time; a refused plan leaves the current one in place. Setting a planning
parameter re-plans, and is refused if the new plan is.
"""

import math
import sys
from dataclasses import dataclass

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMessage
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from eyerobot_kinematics import Scene, forward, graph, load_scene
from eyerobot_kinematics.transforms import quaternion_from_rotation
from eyerobot_msgs.msg import PathSample, SampleRequest
from eyerobot_msgs.srv import StartPath

from .faults import Dropper
from .placement import DEFAULT_STEP_M, RESAMPLE, PlannedPath, plan_path
from .shapes import load_shape


def qos(spec: graph.TopicSpec) -> QoSProfile:
    return QoSProfile(depth=spec.depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local
                      else DurabilityPolicy.VOLATILE)


@dataclass(frozen=True)
class PlanRequest:
    """What to plan: a shape (name or file) and where to put it."""

    shape: str
    scale_m: float = 0.0          # 0 = the scene's default [m per unit]
    centre: tuple[float, ...] = ()  # empty = the scene's shape centre, else 3 values [m]
    rotation_rad: float = 0.0
    step_m: float = DEFAULT_STEP_M
    loops: int = 1
    densify: str = RESAMPLE

    def plan(self, scene: Scene) -> PlannedPath:
        return plan_path(load_shape(self.shape), scene, scale_m=self.scale_m,
                         centre=list(self.centre) or None, rotation_rad=self.rotation_rad,
                         step_m=self.step_m, loops=self.loops, densify=self.densify)


class SampleServer:
    """The handshake's planner side: sample k for a request of k, as often as asked."""

    def __init__(self, path: PlannedPath):
        self.path = path

    def sample(self, index: int) -> tuple[np.ndarray, bool]:
        """(position (3,) [m] in base, last) of sample `index`; IndexError past the end."""
        if not 0 <= index < self.path.count:
            raise IndexError(f'sample {index} asked for, but the path has {self.path.count} '
                             f'samples (0 .. {self.path.count - 1})')
        return self.path.points[index], index == self.path.count - 1


_PLAN_PARAMETERS = ('shape', 'scale_m', 'centre', 'rotation_rad', 'step_m', 'loops', 'densify')


class PlannerNode(Node):

    def __init__(self, **node_kwargs):
        super().__init__('planner', namespace=graph.NAMESPACE, **node_kwargs)
        d = self.declare_parameter
        d('shape', 'heart', ParameterDescriptor(
            description='built-in shape (square, circle, heart, point) or a shape file'))
        d('scale_m', 0.0, ParameterDescriptor(
            description='size of one shape unit [m]; 0 = the scene default'))
        d('centre', [0.0], ParameterDescriptor(
            description='shape centre in base, 3 values [m]; [0.0] = the scene default'))
        d('rotation_rad', 0.0, ParameterDescriptor(
            description='rotation of the shape about the trocar axis [rad]'))
        d('step_m', DEFAULT_STEP_M, ParameterDescriptor(
            description='largest distance between two samples [m]'))
        d('loops', 1, ParameterDescriptor(description='times the shape is traced'))
        d('densify', RESAMPLE, ParameterDescriptor(
            description="'resample' (spacing <= step_m), 'midpoint' (the seed's) or 'none'"))
        scene_file = d('scene_file', '', ParameterDescriptor(
            description='scene YAML; empty = the default scene', read_only=True)).value
        self.dropper = Dropper(
            d('drop_share', 0.0, ParameterDescriptor(
                description='fault injection: share of samples not sent [0, 1)',
                read_only=True)).value,
            d('drop_seed', 0, ParameterDescriptor(description='seed of drop_share',
                                                  read_only=True)).value)
        self.scene = load_scene(scene_file or None)
        self.server = SampleServer(self._request_from_parameters({}).plan(self.scene))
        self.requests_answered = 0
        self.requests_refused = 0
        self._sample_pub = self.create_publisher(PathSample, graph.PATH_SAMPLE.name,
                                                 qos(graph.PATH_SAMPLE))
        self._path_pub = self.create_publisher(PathMessage, graph.PLANNED_PATH.name,
                                               qos(graph.PLANNED_PATH))
        self.create_subscription(SampleRequest, graph.REQUEST_NEXT_SAMPLE.name,
                                 self._on_request, qos(graph.REQUEST_NEXT_SAMPLE))
        self.create_service(StartPath, graph.START_PATH, self._on_start_path)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._publish_path()
        self.get_logger().info(f'planned {self._describe(self.server.path)}')

    # Planning -------------------------------------------------------------------------
    def _request_from_parameters(self, overrides: dict) -> PlanRequest:
        values = {name: overrides.get(name, self.get_parameter(name).value)
                  for name in _PLAN_PARAMETERS}
        centre = tuple(float(v) for v in values['centre'])
        if centre == (0.0,):
            centre = ()
        return PlanRequest(str(values['shape']), float(values['scale_m']), centre,
                           float(values['rotation_rad']), float(values['step_m']),
                           int(values['loops']), str(values['densify']))

    def _adopt(self, path: PlannedPath) -> None:
        self.server = SampleServer(path)
        self._publish_path()
        self.get_logger().info(f'planned {self._describe(path)}')

    @staticmethod
    def _describe(path: PlannedPath) -> str:
        return (f'{path.shape}: {path.count} samples, scale {path.scale_m * 1e3:.3f} mm/unit, '
                f'{path.loops} loop(s)')

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        changes = {p.name: p.value for p in parameters if p.name in _PLAN_PARAMETERS}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            path = self._request_from_parameters(changes).plan(self.scene)
        except (ValueError, TypeError) as error:
            self.get_logger().warning(f'parameters refused, the plan stays: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        self._adopt(path)
        return SetParametersResult(successful=True)

    def _on_start_path(self, request: StartPath.Request, response: StartPath.Response):
        try:
            values = [request.scale, request.rotation, *request.centre]
            if not all(math.isfinite(v) for v in values):
                raise ValueError('scale, rotation and centre must be finite')
            if len(request.centre) not in (0, 3):
                raise ValueError(f'centre needs 0 or 3 values, got {len(request.centre)}')
            current = self._request_from_parameters({})
            path = PlanRequest(request.shape, request.scale, tuple(request.centre),
                               request.rotation, current.step_m, current.loops,
                               current.densify).plan(self.scene)
        except (ValueError, TypeError) as error:
            response.accepted, response.message = False, f'refused, the plan stays: {error}'
            self.get_logger().warning(f'start_path {request.shape!r}: {response.message}')
            return response
        self._adopt(path)
        response.accepted, response.message = True, f'planned {self._describe(path)}'
        return response

    # The handshake --------------------------------------------------------------------
    def _on_request(self, request: SampleRequest) -> None:
        try:
            position, last = self.server.sample(int(request.index))
        except IndexError as error:
            self.requests_refused += 1
            self.get_logger().error(f'request_next_sample refused: {error}',
                                    throttle_duration_sec=1.0)
            return
        sample = PathSample(index=int(request.index), count=self.server.path.count, last=last,
                            shape=self.server.path.shape)
        # The request's stamp: the delta node pairs sample 0 with the tip measured then.
        sample.header.stamp = request.header.stamp
        sample.header.frame_id = graph.BASE_FRAME
        sample.position.x, sample.position.y, sample.position.z = position.tolist()
        if self.dropper.keep():
            self._sample_pub.publish(sample)
        self.requests_answered += 1

    def _publish_path(self) -> None:
        path = self.server.path
        message = PathMessage()
        message.header.stamp = self.get_clock().now().to_msg()
        message.header.frame_id = graph.BASE_FRAME
        quaternions = quaternion_from_rotation(forward(path.joints)[:, :3, :3])
        for point, quaternion in zip(path.points, quaternions, strict=True):
            pose = PoseStamped()
            pose.header = message.header
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = point.tolist()
            (pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z,
             pose.pose.orientation.w) = quaternion.tolist()
            message.poses.append(pose)
        self._path_pub.publish(message)


def main(args=None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        node = PlannerNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as error:  # a bad parameter, shape or scene at start-up
        print(f'eyerobot-planner: {error}', file=sys.stderr)
        raise SystemExit(2) from None
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
