"""The recorder writes bags that the ROS tools read, and survives being killed."""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from mcap.reader import make_reader
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_testing import EXIT_TIMEOUT_S, STARTUP_TIMEOUT_S, ChildProcess, sample_message, spin_until
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

import eyerobot_msgs.msg
from eyerobot_common import graph
from eyerobot_recording.bag_format import RECORDER_METADATA

pytestmark = pytest.mark.ros

# Topics of these tests only, under the graph's namespace (the recorder records those).
TEST_TOPICS = f'{graph.NAMESPACE}/test'
STREAM = f'{TEST_TOPICS}/stream'
KILL_TEST_PUBLISH_S = 5.0  # published for this long before the recorder is killed
# What was published this many flush intervals before the kill must be on disk (one
# interval is the claim; the rest, 2 s at 0.5 s, is lag a loaded 2-core machine may add:
# a bound five times the claim, not the claim itself). The first 2.5 s of the 5 s are
# held to it.
LAG_FLUSHES = 5
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
PER_TOPIC = 50


def _script(name: str) -> str:
    path = shutil.which(name, path=str(Path(sys.executable).parent))
    assert path, f'{name} is not installed in this venv (make setup)'
    return path


def _wait_recorded(node, publishers, timeout_s=STARTUP_TIMEOUT_S):
    spin_until(node, lambda: all(p.get_subscription_count() > 0 for p in publishers),
               timeout_s, 'the recorder to subscribe')


def test_a_recorded_run_opens_with_rosbags_and_mcap(tmp_path):
    bag = tmp_path / 'run1'
    types = {f'{TEST_TOPICS}/{name}': cls for name, cls in
             [(n, getattr(eyerobot_msgs.msg, n)) for n in
              ('PathSample', 'SampleRequest', 'TaskDelta', 'ControllerStatus')]}
    types[f'{TEST_TOPICS}/joint_state'] = JointState
    rclpy.init()
    node = rclpy.create_node('recorder_test')
    try:
        publishers = {topic: node.create_publisher(cls, topic, RELIABLE)
                      for topic, cls in types.items()}
        latched = node.create_publisher(JointState, f'{TEST_TOPICS}/latched', LATCHED)
        with ChildProcess([_script('eyerobot-record'), '--ros-args',
                           '-p', f'output:={bag}']) as recorder:
            _wait_recorded(node, [*publishers.values(), latched])
            sent = {}
            for topic, publisher in publishers.items():
                sent[topic] = [sample_message(types[topic], seed=i) for i in range(PER_TOPIC)]
                for message in sent[topic]:
                    publisher.publish(message)
            latched.publish(JointState(name=['L1']))
            # Every message in the recorder's reader (acknowledged: reliable), which its
            # close takes in: a wait until it is so, not a sleep that hopes it is.
            for publisher in [*publishers.values(), latched]:
                assert publisher.wait_for_all_acked(Duration(seconds=STARTUP_TIMEOUT_S)), \
                    f'{publisher.topic_name}: not all acknowledged by the recorder within ' \
                    f'{STARTUP_TIMEOUT_S} s'
            hashes = {topic: str(node.get_publishers_info_by_topic(topic)[0].topic_type_hash)
                      for topic in publishers}
            assert recorder.stop() == 0, recorder.output()
        assert (bag / 'metadata.yaml').is_file() and (bag / 'run1_0.mcap').is_file()

        typestore = get_typestore(Stores.ROS2_JAZZY)
        with AnyReader([bag], default_typestore=typestore) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
            decoded = {}
            for connection, _, raw in reader.messages():
                decoded.setdefault(connection.topic, []).append(
                    reader.deserialize(raw, connection.msgtype))
            digests = {c.topic: c.digest for c in reader.connections}
        for topic in publishers:
            assert counts[topic] == PER_TOPIC
            assert len(decoded[topic]) == PER_TOPIC
            assert digests[topic] == hashes[topic]
        assert decoded[f'{TEST_TOPICS}/ControllerStatus'][7].text == sent[
            f'{TEST_TOPICS}/ControllerStatus'][7].text
        assert decoded[f'{TEST_TOPICS}/PathSample'][3].position.y == \
            sent[f'{TEST_TOPICS}/PathSample'][3].position.y

        with open(bag / 'run1_0.mcap', 'rb') as file:
            reader = make_reader(file)
            summary = reader.get_summary()
            assert reader.get_header().profile == 'ros2'
            assert summary.statistics.message_count == 5 * PER_TOPIC + 1
            assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
            assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
            assert all(c.metadata['topic_type_hash'].startswith('RIHS01_')
                       for c in summary.channels.values())
            records = {m.name: m.metadata for m in reader.iter_metadata()}
            assert records[RECORDER_METADATA]['dropped_total'] == '0'
            assert summary.chunk_indexes and all(
                c.compression == 'zstd' for c in summary.chunk_indexes)
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_sigkill_loses_at_most_the_flush_interval(tmp_path):
    from eyerobot_recording import open_bag, read_messages
    from eyerobot_recording.reindex import reindex

    bag = tmp_path / 'killed'
    flush_period_s = 0.5
    rclpy.init()
    node = rclpy.create_node('recorder_kill_test')
    try:
        publisher = node.create_publisher(JointState, STREAM, RELIABLE)
        with ChildProcess([_script('eyerobot-record'), '--ros-args', '-p', f'output:={bag}',
                           '-p', f'flush_period_s:={flush_period_s}']) as recorder:
            _wait_recorded(node, [publisher])
            start = time.monotonic()
            published_at = []
            while time.monotonic() - start < KILL_TEST_PUBLISH_S:
                publisher.publish(JointState(name=[str(len(published_at))]))
                published_at.append(time.monotonic())
                rclpy.spin_once(node, timeout_sec=0.005)
            os.kill(recorder.proc.pid, signal.SIGKILL)
            killed_at = time.monotonic()
            recorder.proc.wait(10)
        older = sum(1 for t in published_at if t < killed_at - LAG_FLUSHES * flush_period_s)
        assert older > 0, 'nothing was published long enough before the kill to be judged'
        # metadata.yaml was written as the bag opened and as the topic came (never closed).
        assert STREAM in (bag / 'metadata.yaml').read_text()
        recovered = open_bag(bag)
        names = [int(m.name[0]) for *_, m in read_messages(recovered, [STREAM])]
        assert recovered.recovered
        assert len(names) >= older, \
            f'{len(names)} messages on disk; {older} were published more than ' \
            f'{LAG_FLUSHES} flush intervals ({LAG_FLUSHES * flush_period_s} s) before the kill'
        assert names == list(range(len(names)))
        # reindex makes a complete bag of it, which rosbags opens as rosbag2 would.
        repaired = reindex(bag).output
        with AnyReader([repaired], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            [connection] = [c for c in reader.connections if c.topic == STREAM]
            assert connection.msgcount == len(names)
            assert [int(reader.deserialize(raw, c.msgtype).name[0])
                    for c, _, raw in reader.messages([connection])] == names
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_a_recorder_whose_output_pipe_has_gone_still_closes_its_bag(tmp_path):
    # `eyerobot-record ... 2>&1 | head -1`: head has gone when Ctrl-C comes; the closing
    # line to stderr fails (EPIPE) and must not stop the shutdown or change the status.
    from eyerobot_recording import open_bag

    bag = tmp_path / 'headless'
    read, write = os.pipe()
    os.close(read)
    rclpy.init()
    node = rclpy.create_node('recorder_pipe_test')
    recorder = None
    try:
        publisher = node.create_publisher(JointState, STREAM, RELIABLE)
        try:
            recorder = subprocess.Popen([_script('eyerobot-record'), '--ros-args', '-p',
                                         f'output:={bag}'], stdout=write, stderr=write,
                                        stdin=subprocess.DEVNULL)
        finally:
            os.close(write)
        _wait_recorded(node, [publisher])
        publisher.publish(JointState(name=['L1']))
        rclpy.spin_once(node, timeout_sec=0.5)
        recorder.send_signal(signal.SIGINT)
        assert recorder.wait(EXIT_TIMEOUT_S) == 0
        closed = open_bag(bag)
        assert not closed.recovered and closed.recorder_metadata  # closed, not cut
    finally:
        if recorder is not None and recorder.poll() is None:
            recorder.kill()
            recorder.wait()
        node.destroy_node()
        rclpy.shutdown()
