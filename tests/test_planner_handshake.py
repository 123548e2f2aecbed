"""The request_next_sample handshake with the planner node in its own process."""

import shutil
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from nav_msgs.msg import Path as PathMessage
from ros_testing import STARTUP_TIMEOUT_S, ChildProcess, spin_until

from eyerobot_common import graph
from eyerobot_msgs.msg import PathSample, SampleRequest
from eyerobot_msgs.srv import StartPath

pytestmark = pytest.mark.ros

ANSWER_TIMEOUT_S = 0.5  # the client asks again after this: a lost request or sample
GIVE_UP_S = 10.0


def _script(name: str) -> str:
    path = shutil.which(name, path=str(Path(sys.executable).parent))
    assert path, f'{name} is not installed in this venv (make setup)'
    return path


class HandshakeClient:
    """The controller's side of the handshake, with loss injected by the test."""

    def __init__(self, node):
        self.node = node
        self.samples: list[PathSample] = []
        self.paths: list[PathMessage] = []
        self.requests = node.create_publisher(SampleRequest, graph.REQUEST_NEXT_SAMPLE.name,
                                              graph.qos(graph.REQUEST_NEXT_SAMPLE))
        node.create_subscription(PathSample, graph.PATH_SAMPLE.name, self.samples.append,
                                 graph.qos(graph.PATH_SAMPLE))
        node.create_subscription(PathMessage, graph.PLANNED_PATH.name, self.paths.append,
                                 graph.qos(graph.PLANNED_PATH))

    def ask(self, index: int, lose_request=False, lose_answer=False) -> PathSample | None:
        """Ask for `index` until its sample arrives; the losses apply to the first try."""
        deadline = time.monotonic() + GIVE_UP_S
        first = True
        while time.monotonic() < deadline:
            seen = len(self.samples)
            if not (first and lose_request):
                self.requests.publish(SampleRequest(index=index))
            try:
                spin_until(self.node, lambda seen=seen: any(s.index == index
                                                            for s in self.samples[seen:]),
                           ANSWER_TIMEOUT_S, f'sample {index}')
            except AssertionError:
                first = False
                continue
            answer = next(s for s in self.samples[seen:] if s.index == index)
            if first and lose_answer:
                first = False
                continue  # pretend it never arrived: ask again
            return answer
        raise AssertionError(f'no sample {index} within {GIVE_UP_S} s')


def test_every_sample_exactly_once_in_order_with_repeats_and_losses():
    rclpy.init()
    node = rclpy.create_node('handshake_test')
    args = [_script('eyerobot-planner'), '--ros-args', '-p', 'shape:=square',
            '-p', 'step_m:=0.0003']
    try:
        with ChildProcess(args) as planner:
            client = HandshakeClient(node)
            spin_until(node, lambda: client.paths and client.requests.get_subscription_count()
                       or planner.proc.poll() is not None, STARTUP_TIMEOUT_S, 'the planner')
            assert planner.proc.poll() is None, planner.output()
            plan = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                             for p in client.paths[-1].poses])
            count = len(plan)
            assert count > 20
            received = []
            for k in range(count):
                sample = client.ask(k, lose_request=(k % 7 == 3), lose_answer=(k % 5 == 2))
                if k % 4 == 0:  # the same request again gets the same sample
                    again = client.ask(k)
                    assert (again.index, again.position) == (sample.index, sample.position)
                received.append(sample)
            assert [s.index for s in received] == list(range(count))
            assert all(s.count == count and s.shape == 'square' for s in received)
            assert [s.last for s in received] == [False] * (count - 1) + [True]
            assert all(s.header.frame_id == 'base' for s in received)
            np.testing.assert_allclose([[s.position.x, s.position.y, s.position.z]
                                        for s in received], plan, atol=0)
            # Past the end: no sample, the planner stays up.
            seen = len(client.samples)
            client.requests.publish(SampleRequest(index=count))
            # The planner says it refused (so the request was handled), and sent nothing.
            spin_until(node, lambda: 'refused' in planner.output(), GIVE_UP_S,
                       'the planner to refuse the request past the end')
            rclpy.spin_once(node, timeout_sec=0.2)
            assert len(client.samples) == seen
            assert planner.proc.poll() is None
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_start_path_switches_shape_and_refuses_bad_requests():
    rclpy.init()
    node = rclpy.create_node('start_path_test')
    try:
        with ChildProcess([_script('eyerobot-planner')]) as planner:
            client = HandshakeClient(node)
            service = node.create_client(StartPath, graph.START_PATH.name)
            spin_until(node, lambda: service.service_is_ready() or planner.proc.poll()
                       is not None, STARTUP_TIMEOUT_S, 'the start_path service')
            assert planner.proc.poll() is None, planner.output()

            def call(**fields):
                # Asked again if no answer comes (each request is idempotent): on a loaded
                # machine the first answer can go out before the server's response writer
                # has matched this client, and is lost.
                for _ in range(3):
                    future = service.call_async(StartPath.Request(**fields))
                    rclpy.spin_until_future_complete(node, future, timeout_sec=10.0)
                    if future.done():
                        return future.result()
                raise AssertionError('no answer from start_path to three requests in 30 s')

            for bad, message in [({'shape': 'star'}, "unknown shape 'star'"),
                                 ({'shape': 'circle', 'scale': 0.02}, 'refused'),
                                 ({'shape': 'circle', 'centre': [1.0, 2.0]}, 'centre'),
                                 ({'shape': 'circle', 'scale': float('nan')}, 'finite'),
                                 ({'shape': '/no/such/file.txt'}, 'cannot read')]:
                response = call(**bad)
                assert not response.accepted and message in response.message, response.message
            response = call(shape='circle', rotation=0.5)
            assert response.accepted, response.message
            spin_until(node, lambda: client.paths and len(client.paths[-1].poses) > 0 and
                       client.ask(0).shape == 'circle', 10.0, 'the circle')
            assert planner.proc.poll() is None
    finally:
        node.destroy_node()
        rclpy.shutdown()
