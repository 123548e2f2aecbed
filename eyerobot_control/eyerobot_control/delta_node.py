"""The delta node (`eyerobot-delta`), the seed's GetDelta and manual switch.

With `source` = planner it turns `path_sample` into `delta` (sample k minus
sample k-1; the first from the measured tip to sample 0), plus an optional
constant `offset`; with `source` = manual it passes `manual_delta` through. It says its source on
`delta/source` (latched), so that the controller refuses a trace that no sample would
reach.
"""


from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from std_msgs.msg import String

from eyerobot_common import graph, parameters, schema
from eyerobot_common.faults import Dropper
from eyerobot_common.messages import finite, stamp_seconds
from eyerobot_common.nodes import run_node
from eyerobot_kinematics import load_scene
from eyerobot_msgs.msg import PathSample, TaskDelta

from .deltas import DeltaMaker

PARAMETERS = schema.beside(__file__, 'delta')  # delta.params.yaml
# What the delta node does; both may be changed at run time.
SWITCHES = tuple(p for p in PARAMETERS if p.name in ('source', 'offset'))


class DeltaNode(Node):

    def __init__(self, **node_kwargs):
        super().__init__('delta', namespace=graph.NAMESPACE, **node_kwargs)
        values = parameters.declare_parameters(self, PARAMETERS)
        self.source = values['source']
        self.maker = DeltaMaker(values['offset'])
        self.dropper = Dropper(values['drop_share'], values['drop_seed'])
        self.scene = load_scene(values['scene_file'] or None)
        self.tip = None
        self.tip_stamp = None         # [s]
        self.tip_header_stamp = None  # the same, as a message stamp
        self.pending_first = None  # sample 0, waiting for the tip measured at its request
        self.refused = 0
        self._pub = self.create_publisher(TaskDelta, graph.DELTA.name, graph.qos(graph.DELTA))
        self._source_pub = self.create_publisher(String, graph.DELTA_SOURCE.name,
                                                 graph.qos(graph.DELTA_SOURCE))
        self._source_pub.publish(String(data=self.source))
        self.create_subscription(PathSample, graph.PATH_SAMPLE.name, self._on_sample,
                                 graph.qos(graph.PATH_SAMPLE))
        self.create_subscription(TaskDelta, graph.MANUAL_DELTA.name, self._on_manual,
                                 graph.qos(graph.MANUAL_DELTA))
        self.create_subscription(PoseStamped, graph.MEASURED_CP.name, self._on_tip,
                                 graph.qos(graph.MEASURED_CP))
        self.add_on_set_parameters_callback(parameters.on_set_callback(SWITCHES, self._switch))
        self.get_logger().info(f'delta node up: source {self.source}')

    def _switch(self, changes: dict) -> None:
        if changes.get('source', self.source) != self.source:
            self.source = changes['source']
            self._source_pub.publish(String(data=self.source))
            self.get_logger().info(f'source {self.source}')
        if 'offset' in changes:
            self.maker.offset[:] = changes['offset']

    def _on_tip(self, pose: PoseStamped) -> None:
        p = pose.pose.position
        self.tip = (p.x, p.y, p.z)
        self.tip_header_stamp = pose.header.stamp
        self.tip_stamp = stamp_seconds(pose.header.stamp)
        if self.pending_first is not None and self._tip_is_current(self.pending_first):
            sample, self.pending_first = self.pending_first, None
            self._on_sample(sample)

    def _tip_is_current(self, sample: PathSample) -> bool:
        """The tip was measured at (or after) the request that sample 0 answers: the first
        delta is from the tip when tracing starts, not from an older reading."""
        return self.tip_stamp is not None and self.tip_stamp >= stamp_seconds(sample.header.stamp)

    def _on_sample(self, sample: PathSample) -> None:
        if self.source != graph.PLANNER_SOURCE:
            return
        if sample.index == 0 and not self._tip_is_current(sample):
            self.pending_first = sample
            return
        position = (sample.position.x, sample.position.y, sample.position.z)
        if not finite(position):
            self._refuse(f'sample {sample.index} has a position that is not finite')
            return
        if self.scene.distance_from_centre(position) > self.scene.eye_radius:
            self._refuse(f'sample {sample.index} at {position} [m] is outside the eye: refused')
            return
        delta = self.maker.sample(int(sample.index), position, self.tip)
        if delta is None:
            self._refuse(f'sample {sample.index}: the sample before it (or, for sample 0, '
                         'the measured tip) is not known')
            return
        message = TaskDelta(index=sample.index, source=TaskDelta.SOURCE_PLANNER,
                            last=sample.last)
        message.header.stamp, message.header.frame_id = sample.header.stamp, graph.BASE_FRAME
        message.delta.x, message.delta.y, message.delta.z = delta.tolist()
        if self.dropper.keep():
            self._pub.publish(message)

    def _on_manual(self, message: TaskDelta) -> None:
        if self.source != graph.MANUAL_SOURCE:
            self._refuse(f'manual delta {message.index} ignored: source is {self.source!r}')
            return
        message.source = TaskDelta.SOURCE_MANUAL
        message.header.frame_id = graph.BASE_FRAME
        if self.tip_header_stamp is not None:  # the loop's time base (sim time in lockstep)
            message.header.stamp = self.tip_header_stamp
        self._pub.publish(message)

    def _refuse(self, text: str) -> None:
        self.refused += 1
        self.get_logger().warning(text, throttle_duration_sec=1.0)


def main(args=None) -> None:
    run_node(DeltaNode, 'eyerobot-delta', args)
