"""The planner node (`eyerobot-planner`): plans the shape and serves its samples.

Answers `request_next_sample` (eyerobot_msgs/SampleRequest) with the sample
asked for on `path_sample` (eyerobot_msgs/PathSample): asking for k gets k,
asking again gets k again; a request past the end is logged and not answered.
Publishes the whole plan on `planned_path` (nav_msgs/Path, transient local).
The `start_path` service (eyerobot_msgs/StartPath) plans another shape at run
time; a refused plan leaves the current one in place. Setting a planning
parameter re-plans, and is refused if the new plan is. While the controller traces
the path (its status says `tracing_path`), both are refused: a plan changed mid-path
would splice two shapes into one trace.
"""

import math
import time
from dataclasses import dataclass

import numpy as np
from nav_msgs.msg import Path as PathMessage
from rclpy.node import Node

from eyerobot_common import graph, parameters, schema
from eyerobot_common.faults import Dropper
from eyerobot_common.messages import pose_stamped
from eyerobot_common.nodes import run_node
from eyerobot_kinematics import Scene, forward, load_scene
from eyerobot_msgs.msg import ControllerStatus, PathSample, SampleRequest
from eyerobot_msgs.srv import StartPath

from .placement import DEFAULT_STEP_M, RESAMPLE, PlannedPath, plan_path
from .shapes import load_shape

# A controller status older than this (wall clock) no longer says what the controller
# does: it is gone or stalled (it sends one every 0.1 s at least) [s].
CONTROLLER_SILENT_S = 5.0
PARAMETERS = schema.beside(__file__, 'planner')  # planner.params.yaml
# The parameters that say what to plan: setting one at run time re-plans.
PLAN_PARAMETERS = tuple(p for p in PARAMETERS if p.name in (
    'shape', 'scale_m', 'centre', 'rotation_rad', 'step_m', 'loops', 'densify'))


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


def plan_request(values: dict) -> PlanRequest:
    """What to plan, from the PLAN_PARAMETERS' values by name (as the node holds them,
    or as a params file gives them: the launcher plans before it starts the node)."""
    centre = tuple(float(v) for v in values['centre'])
    return PlanRequest(str(values['shape']), float(values['scale_m']),
                       () if centre == (0.0,) else centre, float(values['rotation_rad']),
                       float(values['step_m']), int(values['loops']), str(values['densify']))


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


class PlannerNode(Node):

    def __init__(self, **node_kwargs):
        super().__init__('planner', namespace=graph.NAMESPACE, **node_kwargs)
        values = parameters.declare_parameters(self, PARAMETERS)
        self.dropper = Dropper(values['drop_share'], values['drop_seed'])
        self.scene = load_scene(values['scene_file'] or None)
        self.server = SampleServer(self._request_from_parameters({}).plan(self.scene))
        self.requests_answered = 0
        self.requests_refused = 0
        self._foreign: str | None = None  # another run on the domain, once heard
        self._sample_pub = self.create_publisher(PathSample, graph.PATH_SAMPLE.name,
                                                 graph.qos(graph.PATH_SAMPLE))
        self._path_pub = self.create_publisher(PathMessage, graph.PLANNED_PATH.name,
                                               graph.qos(graph.PLANNED_PATH))
        self.create_subscription(SampleRequest, graph.REQUEST_NEXT_SAMPLE.name,
                                 self._on_request, graph.qos(graph.REQUEST_NEXT_SAMPLE))
        self._tracing: tuple[float, int] | None = None  # (wall time, index) of the trace
        self.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name,
                                 self._on_status, graph.qos(graph.CONTROLLER_STATUS))
        self.create_service(StartPath, graph.START_PATH.name, self._on_start_path)
        self.add_on_set_parameters_callback(
            parameters.on_set_callback(PLAN_PARAMETERS, self._replan))
        self._publish_path()
        self.get_logger().info(f'planned {self._describe(self.server.path)}')

    # Planning -------------------------------------------------------------------------
    def _request_from_parameters(self, overrides: dict) -> PlanRequest:
        return plan_request({p.name: overrides.get(p.name, self.get_parameter(p.name).value)
                             for p in PLAN_PARAMETERS})

    def _adopt(self, path: PlannedPath) -> None:
        self.server = SampleServer(path)
        self._publish_path()
        self.get_logger().info(f'planned {self._describe(path)}')

    @staticmethod
    def _describe(path: PlannedPath) -> str:
        return (f'{path.shape}: {path.count} samples, scale {path.scale_m * 1e3:.3f} mm/unit, '
                f'{path.loops} loop(s)')

    def _on_status(self, status: ControllerStatus) -> None:
        self._tracing = (time.monotonic(), int(status.index)) if status.tracing_path else None

    def _check_not_tracing(self) -> None:
        """ValueError while the controller traces the path (another plan would splice)."""
        if self._tracing is None or time.monotonic() - self._tracing[0] > CONTROLLER_SILENT_S:
            return
        path = self.server.path
        raise ValueError(f'the controller is tracing {path.shape} (sample {self._tracing[1]} '
                         f'of {path.count}): stop it first (eyerobot-ctl stop), then plan '
                         'another')

    def _replan(self, changes: dict) -> None:
        """Plan with the changed parameters; a refused plan raises and the plan stays."""
        try:
            self._check_not_tracing()
            path = self._request_from_parameters(changes).plan(self.scene)
        except (ValueError, TypeError) as error:
            self.get_logger().warning(f'parameters refused, the plan stays: {error}')
            raise
        self._adopt(path)

    def _on_start_path(self, request: StartPath.Request, response: StartPath.Response):
        try:
            values = [request.scale, request.rotation, *request.centre]
            if not all(math.isfinite(v) for v in values):
                raise ValueError('scale, rotation and centre must be finite')
            if len(request.centre) not in (0, 3):
                raise ValueError(f'centre needs 0 or 3 values, got {len(request.centre)}')
            self._check_not_tracing()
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
    def on_foreign_run(self, text: str) -> None:
        """Another run on the domain (eyerobot_common.runs): no sample is sent again."""
        self._foreign = text

    def _on_request(self, request: SampleRequest) -> None:
        if self._foreign is not None:
            self.requests_refused += 1
            self.get_logger().error(f'request_next_sample refused: {self._foreign}',
                                    throttle_duration_sec=5.0)
            return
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
        poses = forward(path.joints)  # the orientation with the needle through the RCM
        poses[:, :3, 3] = path.points
        message.poses = [pose_stamped(T, message.header.stamp) for T in poses]
        self._path_pub.publish(message)


def main(args=None) -> None:
    run_node(PlannerNode, 'eyerobot-planner', args)
