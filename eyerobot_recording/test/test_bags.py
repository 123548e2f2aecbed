"""Reading, reporting and plotting bags, and `eyerobot-bag`, on hand-made bags whose figures
are known by construction.

The bags are real: BagWriter writes them, rclpy serialises the messages to CDR.
No ROS node runs here (rclpy.serialization needs no rclpy.init).
"""

import csv
import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from mcap.reader import make_reader
from nav_msgs.msg import Path as PathMessage
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from eyerobot_common import graph
from eyerobot_kinematics import default_scene
from eyerobot_kinematics.transforms import quaternion_from_rotation
from eyerobot_msgs.msg import ControllerStatus, TaskDelta
from eyerobot_recording import analysis, cli, contents, diff, reader
from eyerobot_recording import plot as plotting
from eyerobot_recording.bag_format import BagError
from eyerobot_recording.reader import as_bag, decode, deserialize, iter_messages
from eyerobot_recording.writer import BagWriter, qos_dict

PLANNED_PATH_TOPIC = graph.PLANNED_PATH.name
STATUS_TOPIC = graph.CONTROLLER_STATUS.name
SIM_TIP_TOPIC = graph.SIM_TIP_POSE.name
MEASURED_CP_TOPIC = graph.MEASURED_CP.name
SERVO_JP_TOPIC = graph.SERVO_JP.name
FORCE_TOPIC = graph.SIM_TROCAR_FORCE.name
UM = 1e-6
MS = 1_000_000  # [ns]
T0 = 1_700_000_000 * 1_000_000_000  # bag start [ns]
EXACT = 1e-12
QOS = [qos_dict(QoSProfile(depth=10))]
TYPES = {
    PLANNED_PATH_TOPIC: ('nav_msgs/msg/Path', PathMessage),
    STATUS_TOPIC: ('eyerobot_msgs/msg/ControllerStatus', ControllerStatus),
    SIM_TIP_TOPIC: ('geometry_msgs/msg/PoseStamped', PoseStamped),
    MEASURED_CP_TOPIC: ('geometry_msgs/msg/PoseStamped', PoseStamped),
    SERVO_JP_TOPIC: ('sensor_msgs/msg/JointState', JointState),
    FORCE_TOPIC: ('geometry_msgs/msg/WrenchStamped', WrenchStamped),
}


# --------------------------------------------------------------------------- bag makers

def stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def pose_message(ns, position, quaternion=(0.0, 0.0, 0.0, 1.0), frame_id='base'):
    message = PoseStamped()
    message.header.stamp, message.header.frame_id = stamp(ns), frame_id
    p, o = message.pose.position, message.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    o.x, o.y, o.z, o.w = (float(v) for v in quaternion)
    return message


def path_message(ns, points):
    message = PathMessage()
    message.header.stamp, message.header.frame_id = stamp(ns), 'base'
    message.poses = [pose_message(ns, p) for p in points]
    return message


def status_message(ns, state, event=ControllerStatus.EVENT_NONE,
                   source=TaskDelta.SOURCE_PLANNER, index=0):
    return ControllerStatus(header=pose_message(ns, (0, 0, 0)).header, state=state,
                            mode='rcm', event=event, event_source=source, event_index=index)


def wrench_message(ns, magnitude):
    message = WrenchStamped()
    message.header.stamp, message.header.frame_id = stamp(ns), 'base'
    # along (3, 4, 0) / 5
    message.wrench.force.x, message.wrench.force.y = 0.6 * magnitude, 0.8 * magnitude
    return message


def joint_state(ns, n=6):
    return JointState(header=pose_message(ns, (0, 0, 0)).header,
                      name=[f'a{i}' for i in range(n)], position=[0.001 * i for i in range(n)])


def write_bag(directory, messages, metadata=None, chunk_size=4 * 1024 * 1024, close=True):
    """A bag of (topic, log_time_ns, message), written in log-time order."""
    writer = BagWriter(directory, chunk_size=chunk_size)
    for topic, ns, message in sorted(messages, key=lambda m: m[1]):
        writer.add_topic(topic, TYPES[topic][0], QOS)
        writer.write(topic, serialize_message(message), log_time_ns=ns)
    if close:
        writer.close(metadata)
    return writer


def needle_quaternion(tip, rcm, miss, angle):
    """An orientation whose z axis (the needle line through `tip`) passes `miss` from
    `rcm`: z = cos(a) v + sin(a) n with v the unit vector to the RCM, n normal to it
    and sin(a) = miss / |rcm - tip|, so the distance is |rcm - tip| sin(a) = miss."""
    v = rcm - tip
    length = np.linalg.norm(v)
    v = v / length
    n = np.cross(v, [0.0, 0.0, 1.0])
    n /= np.linalg.norm(n)
    n = math.cos(angle) * n + math.sin(angle) * np.cross(v, n)
    s = miss / length
    z = math.sqrt(1 - s * s) * v + s * n
    x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    return quaternion_from_rotation(R)


class Run:
    """The made-up run: what went into the bag and the figures it must report."""

    def __init__(self, tip_topic=SIM_TIP_TOPIC, tip_offsets_m=(1 * UM, 3 * UM, 2 * UM)):
        scene = default_scene()
        self.scene = scene
        axes = scene.shape_plane_axes  # x: along the planned line; y, normal: across it
        # A decoy plan first; the last planned_path is the one that counts.
        decoy = scene.plane_to_base(np.array([[0.0, 1e-3], [0.5e-3, 1.2e-3], [1e-3, 1e-3]]))
        self.planned_x = np.linspace(-1e-3, 1e-3, 21)
        self.planned = scene.plane_to_base(np.stack([self.planned_x, np.zeros(21)], axis=1))
        msgs = [(PLANNED_PATH_TOPIC, T0 + 1 * MS, path_message(T0, decoy)),
                (PLANNED_PATH_TOPIC, T0 + 50 * MS, path_message(T0, self.planned))]
        # Controller states: tracking in [100, 200) ms and [250, 350) ms.
        states = [(0, ControllerStatus.IDLE), (10, ControllerStatus.ENTERING),
                  (100, ControllerStatus.TRACKING), (200, ControllerStatus.HOLDING),
                  (250, ControllerStatus.TRACKING), (350, ControllerStatus.DONE)]
        for at, state in states:
            msgs.append((STATUS_TOPIC, T0 + at * MS, status_message(T0 + at * MS, state)))
        # Steady statuses while tracking, each repeating the last event (REACHED k).
        reached = {}  # sample -> when first reached [ms]
        for at in range(105, 350, 10):
            if 200 <= at < 250:
                continue
            index = (at - 100) // 20
            reached.setdefault(index, at)
            msgs.append((STATUS_TOPIC, T0 + at * MS, status_message(
                T0 + at * MS, ControllerStatus.TRACKING, ControllerStatus.EVENT_REACHED,
                TaskDelta.SOURCE_PLANNER, index)))
        # Events that are not planner samples reached: a manual move, a refusal.
        msgs.append((STATUS_TOPIC, T0 + 201 * MS, status_message(
            T0 + 201 * MS, ControllerStatus.HOLDING, ControllerStatus.EVENT_REACHED,
            TaskDelta.SOURCE_MANUAL, 77)))
        msgs.append((STATUS_TOPIC, T0 + 202 * MS, status_message(
            T0 + 202 * MS, ControllerStatus.HOLDING, ControllerStatus.EVENT_REFUSED,
            TaskDelta.SOURCE_PLANNER, 99)))
        self.samples_reached = len(reached)
        # Tip poses every 1 ms, half a millisecond off the statuses.
        tip_errors, rcm_errors, self.tracking_count = [], [], 0
        for k in range(400):
            ns = T0 + k * MS + MS // 2
            tracking = 100 <= k < 200 or 250 <= k < 350
            # Along the segment being traced: from the sample last reached towards the
            # next, 0.1 mm in 20 ms (not past it); before sample 0, on the way to it.
            last = max((i for i, at in reached.items() if at <= k + 0.5), default=None)
            along = -1e-3 if last is None else \
                self.planned_x[last] + 1e-4 * min(0.99, (k + 0.5 - reached[last]) / 20)
            if tracking:
                offset = tip_offsets_m[k % 3]
                miss = (1 * UM, 3 * UM)[k % 2]
                if k >= 105:  # on the path from sample 0 reached (105 ms) on
                    tip_errors.append(offset)
                rcm_errors.append(miss)
            else:
                offset, miss = 50 * UM, 80 * UM  # must be left out of the figures
            phi = 0.37 * k
            across = offset * (math.cos(phi) * axes[1] + math.sin(phi) * axes[2])
            tip = scene.plane_to_base(np.array([along, 0.0])) + across
            q = needle_quaternion(tip, scene.rcm_point, miss, 0.91 * k)
            msgs.append((tip_topic, ns, pose_message(ns, tip, q)))
        self.tip_errors, self.rcm_errors = np.array(tip_errors), np.array(rcm_errors)
        # Trocar forces every 1 ms: while tracking 1, 2 or 9 mN (9 above the 7.5 mN
        # threshold, a fifth of the time); outside, 50 mN, left out of the figures.
        forces = []
        for k in range(400):
            ns = T0 + k * MS + MS // 4
            tracking = 100 <= k < 200 or 250 <= k < 350
            magnitude = (1e-3, 2e-3, 1e-3, 2e-3, 9e-3)[k % 5] if tracking else 50e-3
            if tracking:
                forces.append(magnitude)
            msgs.append((FORCE_TOPIC, ns, wrench_message(ns, magnitude)))
        self.forces = np.array(forces)
        # Servo commands every 1 ms over 0.4 s.
        for k in range(401):
            msgs.append((SERVO_JP_TOPIC, T0 + k * MS, joint_state(T0 + k * MS)))
        self.messages = msgs
        self.servo_count = 401
        self.duration_s = (max(m[1] for m in msgs) - min(m[1] for m in msgs)) * 1e-9


@pytest.fixture(scope='module')
def run():
    return Run()


@pytest.fixture(scope='module')
def bag_dir(run, tmp_path_factory):
    directory = tmp_path_factory.mktemp('bags') / 'run1'
    write_bag(directory, run.messages, {'dropped_total': '3', 'recorded_total': '1234'},
              chunk_size=4096)
    return directory


# --------------------------------------------------------------------------- report

def test_the_figures_go_by_the_stamps_not_by_when_the_recorder_heard_them(run, bag_dir,
                                                                        tmp_path):
    # The same run, but every status reached the recorder 3 ms late (six tip poses after
    # it was stamped): by log time the states would change six poses too late.
    late = [(topic, ns + 3 * MS if topic == STATUS_TOPIC else ns, message)
            for topic, ns, message in run.messages]
    write_bag(tmp_path / 'late', late, {'dropped_total': '3'})
    figures, original = analysis.report(tmp_path / 'late'), analysis.report(bag_dir)
    for key in ('samples_reached', 'tip_error_rms_m', 'tip_error_max_m', 'rcm_error_max_m'):
        assert figures[key] == original[key], key


def test_report_gives_the_errors_put_into_the_bag(run, bag_dir):
    figures = analysis.report(bag_dir)
    assert set(figures) == {'samples_planned', 'samples_reached', 'tip_error_rms_m',
                            'tip_error_max_m', 'path_distance_rms_m', 'path_distance_max_m',
                            'rcm_error_max_m', 'wall_duration_s', 'sim_duration_s',
                            'real_time_factor', 'control_rate_wall_hz', 'dropped_messages',
                            'trocar_force_rms_n', 'trocar_force_max_n',
                            'trocar_force_above_share', 'trace_sim_duration_s',
                            'plan_digest', 'recovered', 'lost'}
    assert figures['recovered'] is False and figures['lost'] == {'messages': 0, 'problems': []}
    # forces while tracking: 1, 2, 1, 2, 9 mN over and over
    assert figures['trocar_force_rms_n'] == pytest.approx(
        math.sqrt(np.mean(run.forces ** 2)), rel=1e-12)
    assert figures['trocar_force_rms_n'] == pytest.approx(math.sqrt(91e-6 / 5), rel=1e-12)
    assert figures['trocar_force_max_n'] == pytest.approx(9e-3, rel=1e-12)
    assert figures['trocar_force_above_share'] == pytest.approx(0.2)
    assert figures['trace_sim_duration_s'] == pytest.approx(0.25)  # TRACKING 100, DONE 350 ms
    assert figures['samples_planned'] == 21
    assert figures['samples_reached'] == run.samples_reached == 11
    # The made-up tip runs on the segment being traced, 1-3 um off it: as far from the
    # whole path.
    rms = math.sqrt(np.mean(run.tip_errors ** 2))
    assert figures['tip_error_rms_m'] == pytest.approx(rms, abs=EXACT)
    assert figures['tip_error_max_m'] == pytest.approx(3 * UM, abs=EXACT)
    assert figures['path_distance_rms_m'] == pytest.approx(rms, abs=EXACT)
    assert figures['path_distance_max_m'] == pytest.approx(3 * UM, abs=EXACT)
    assert figures['rcm_error_max_m'] == pytest.approx(3 * UM, abs=EXACT)
    assert figures['wall_duration_s'] == pytest.approx(run.duration_s, abs=1e-12)
    # The poses are stamped as logged: 0.5 ms .. 399.5 ms, so sim runs as the wall.
    assert figures['sim_duration_s'] == pytest.approx(0.399, abs=1e-12)
    assert figures['real_time_factor'] == pytest.approx(0.399 / run.duration_s, rel=1e-12)
    assert figures['control_rate_wall_hz'] == pytest.approx(401 / 0.4, rel=1e-12)
    assert re.fullmatch('[0-9a-f]{16}', figures['plan_digest'])
    assert figures['dropped_messages'] == 3
    json.dumps(figures)  # plain JSON types


def test_the_analysis_uses_only_poses_logged_while_tracking(run, bag_dir):
    result = analysis.analyse(bag_dir)
    assert result.tip_topic == SIM_TIP_TOPIC
    assert result.tracking.sum() == len(run.rcm_errors) == 200
    # The tip error counts from sample 0 reached (105 ms): the approach is not the path.
    on_path = np.isfinite(result.path_distance)
    assert on_path.sum() == len(run.tip_errors) == 195
    assert np.all(result.tracking[on_path])
    np.testing.assert_array_equal(np.isfinite(result.tip_error), on_path)
    np.testing.assert_allclose(result.path_distance[on_path], run.tip_errors, atol=EXACT)
    np.testing.assert_allclose(result.tip_error[on_path], run.tip_errors, atol=EXACT)
    np.testing.assert_allclose(result.rcm_error[result.tracking], run.rcm_errors, atol=EXACT)
    assert np.isnan(result.tip_error[~result.tracking]).all()


def test_a_bag_of_two_plans_is_judged_by_the_last_ones_trace(tmp_path):
    """A trace of plan A stopped at its sample 4, then plan B (3 samples) traced to its end:
    the figures are B's (3 of 3 reached, the tip 2 um off B), never A's samples counted as
    B's or A's poses measured against B's path. Each sample is reached 10 ms after the one
    before; a pose is logged 5 ms after each reached sample."""
    A = np.array([[0.0, 0.0, 0.0], [1e-4, 0.0, 0.0], [2e-4, 0.0, 0.0], [3e-4, 0.0, 0.0],
                  [4e-4, 0.0, 0.0], [5e-4, 0.0, 0.0]])
    B = A[:3] + [0.0, 1e-3, 0.0]  # 1 mm away from A
    off = np.array([0.0, 0.0, 2 * UM])  # across both paths (they lie in z = 0)
    TRACKING, DONE, HOLDING = (ControllerStatus.TRACKING, ControllerStatus.DONE,
                               ControllerStatus.HOLDING)
    REACHED = ControllerStatus.EVENT_REACHED
    messages = [(PLANNED_PATH_TOPIC, T0, path_message(T0, A)),
                (STATUS_TOPIC, T0 + MS, status_message(T0 + MS, TRACKING))]
    t = T0 + 10 * MS
    for k in range(5):  # A's samples 0..4, the tip on them
        messages += [(STATUS_TOPIC, t, status_message(t, TRACKING, REACHED, index=k)),
                     (SIM_TIP_TOPIC, t + 5 * MS, pose_message(t + 5 * MS, A[k]))]
        t += 10 * MS
    messages.append((STATUS_TOPIC, t, status_message(t, HOLDING)))  # stopped
    messages.append((PLANNED_PATH_TOPIC, t + MS, path_message(t + MS, B)))
    t += 10 * MS
    messages.append((STATUS_TOPIC, t, status_message(t, TRACKING)))
    started = t
    t += 10 * MS
    for k in range(3):  # B's samples 0..2, the tip 2 um off them
        messages += [(STATUS_TOPIC, t, status_message(t, TRACKING, REACHED, index=k)),
                     (SIM_TIP_TOPIC, t + 5 * MS, pose_message(t + 5 * MS, B[k] + off))]
        t += 10 * MS
    messages.append((STATUS_TOPIC, t, status_message(t, DONE, REACHED, index=2)))
    write_bag(tmp_path / 'two', messages)
    figures = analysis.report(tmp_path / 'two')
    assert (figures['samples_planned'], figures['samples_reached']) == (3, 3)
    assert figures['tip_error_max_m'] == pytest.approx(2 * UM, abs=EXACT)
    assert figures['tip_error_rms_m'] == pytest.approx(2 * UM, abs=EXACT)
    assert figures['trace_sim_duration_s'] == pytest.approx((t - started) * 1e-9, abs=1e-12)


def test_the_tip_error_is_to_the_segment_being_traced_and_the_path_distance_to_any(tmp_path):
    """An L of three samples, 1 mm legs: sample 0 reached at 10 ms, 1 at 20 ms, 2 at 30 ms.
    A tip 1 um above the middle of the first leg at 15 ms is 1 um off both the segment
    0-1 it traces and the path; the same tip at 25 ms, when it should trace 1-2, is still
    1 um off the path but sqrt(0.5^2 + 0.001^2) mm off its segment (the point (1, 0.5)
    mm is the segment's nearest to (0.5, 0) mm: 0.5 mm along x)."""
    L = np.array([[0.0, 0.0, 0.0], [1e-3, 0.0, 0.0], [1e-3, 1e-3, 0.0]])
    TRACKING, DONE = ControllerStatus.TRACKING, ControllerStatus.DONE
    REACHED = ControllerStatus.EVENT_REACHED
    up = np.array([5e-4, 0.0, 1 * UM])
    messages = [(PLANNED_PATH_TOPIC, T0, path_message(T0, L)),
                (STATUS_TOPIC, T0 + MS, status_message(T0 + MS, TRACKING))]
    for k in range(3):
        t = T0 + (10 + 10 * k) * MS
        state = DONE if k == 2 else TRACKING
        messages.append((STATUS_TOPIC, t, status_message(t, state, REACHED, index=k)))
    for at in (15, 25):
        t = T0 + at * MS
        messages.append((SIM_TIP_TOPIC, t, pose_message(t, up)))
    write_bag(tmp_path / 'L', messages)
    result = analysis.analyse(tmp_path / 'L')
    np.testing.assert_allclose(result.path_distance, [1 * UM, 1 * UM], atol=EXACT)
    np.testing.assert_allclose(result.tip_error, [1 * UM, math.hypot(5e-4, 1 * UM)],
                               atol=EXACT)
    figures = analysis.report(tmp_path / 'L')
    assert figures['tip_error_max_m'] == pytest.approx(math.hypot(5e-4, 1 * UM), abs=EXACT)
    assert figures['path_distance_max_m'] == pytest.approx(1 * UM, abs=EXACT)


def test_segment_distance_by_hand():
    starts = np.array([[0.0, 0.0, 0.0]] * 3 + [[1.0, 1.0, 1.0]])
    ends = np.array([[2.0, 0.0, 0.0]] * 3 + [[1.0, 1.0, 1.0]])  # the last: a point
    points = np.array([[1.0, 3.0, 0.0], [-3.0, 0.0, 4.0], [5.0, 4.0, 0.0], [1.0, 1.0, 3.0]])
    np.testing.assert_allclose(analysis.segment_distance(points, starts, ends),
                               [3.0, 5.0, 5.0, 2.0], atol=EXACT)


def test_a_bag_of_an_older_message_definition_is_read_with_its_own():
    """The stored reference run was recorded before ControllerStatus had `tracing_path`:
    its statuses decode with the definition the bag holds (the fields they had)."""
    reference = Path(__file__).resolve().parents[2] / 'tests' / 'data' / 'reference_heart'
    raws = [raw for raw in iter_messages(as_bag(reference), [STATUS_TOPIC])]
    assert 'tracing_path' not in raws[0].definition  # the older definition
    statuses = [decode(raw) for raw in raws]
    assert not hasattr(statuses[0], 'tracing_path')
    assert {s.state for s in statuses} >= {ControllerStatus.TRACKING, ControllerStatus.DONE}
    with pytest.raises(BagError, match='neither with this version'):
        deserialize(raws[0].type, raws[0].data[:12], raws[0].definition)
    # diff decodes them so too (it raised on the first status).
    assert diff.differences(reference, reference) == []


def test_report_falls_back_to_measured_cp(tmp_path):
    made = Run(tip_topic=MEASURED_CP_TOPIC)
    write_bag(tmp_path / 'cp', made.messages)
    figures = analysis.report(tmp_path / 'cp')
    assert figures['path_distance_max_m'] == pytest.approx(3 * UM, abs=EXACT)
    assert figures['rcm_error_max_m'] == pytest.approx(3 * UM, abs=EXACT)
    assert figures['dropped_messages'] is None  # no recorder metadata record
    assert analysis.analyse(tmp_path / 'cp').tip_topic == MEASURED_CP_TOPIC


def test_report_of_a_bag_with_only_servo_commands(tmp_path):
    write_bag(tmp_path / 'servo', [(SERVO_JP_TOPIC, T0 + k * MS, joint_state(T0))
                                   for k in range(11)])
    assert analysis.report(tmp_path / 'servo') == {
        'samples_planned': 0, 'samples_reached': 0, 'tip_error_rms_m': None,
        'tip_error_max_m': None, 'path_distance_rms_m': None, 'path_distance_max_m': None,
        'rcm_error_max_m': None, 'wall_duration_s': pytest.approx(0.01, abs=1e-15),
        'sim_duration_s': None, 'real_time_factor': None,  # no stamped tip poses
        'control_rate_wall_hz': pytest.approx(1100.0), 'dropped_messages': None,
        'trocar_force_rms_n': None, 'trocar_force_max_n': None,
        'trocar_force_above_share': None, 'trace_sim_duration_s': None, 'plan_digest': None,
        'recovered': False, 'lost': {'messages': 0, 'problems': []}}


def test_polyline_distance_is_the_brute_force_minimum():
    rng = np.random.default_rng(7)
    vertices = np.cumsum(rng.normal(size=(300, 3)) * 40e-6, axis=0) + [-0.06, 0.087, 0.057]
    vertices[10] = vertices[11]  # a zero-length segment
    points = vertices[rng.integers(0, 300, 2000)] + rng.normal(size=(2000, 3)) * 30e-6
    a, d = vertices[:-1], np.diff(vertices, axis=0)
    w = points[:, None] - a[None]
    length2 = (d * d).sum(-1)
    t = np.clip(np.einsum('nmk,mk->nm', w, d) / np.where(length2 > 0, length2, 1), 0, 1)
    brute = np.linalg.norm(w - t[..., None] * d, axis=-1).min(axis=1)
    np.testing.assert_allclose(analysis.polyline_distance(points, vertices), brute,
                               rtol=0, atol=1e-15)
    single = analysis.polyline_distance(points[:3], vertices[:1])
    np.testing.assert_allclose(single, np.linalg.norm(points[:3] - vertices[0], axis=-1))


def test_the_pose_fast_path_reads_what_rclpy_reads():
    datas, expected = [], []
    for i in range(12):
        message = pose_message(T0 + i, (0.1 * i, -0.2, 0.3 + i), (0.1, 0.2, 0.3, 0.9),
                               frame_id='b' * i)
        datas.append(serialize_message(message))
        decoded = deserialize_message(datas[-1], PoseStamped).pose
        expected.append([decoded.position.x, decoded.position.y, decoded.position.z,
                         decoded.orientation.x, decoded.orientation.y, decoded.orientation.z,
                         decoded.orientation.w])
    positions, quaternions = reader.pose_arrays(datas)
    np.testing.assert_array_equal(np.hstack([positions, quaternions]), expected)


# --------------------------------------------------------------------------- info, CSV

def test_info_counts_the_topics(run, bag_dir):
    summary = contents.info(bag_dir)
    counts = {topic: sum(1 for m in run.messages if m[0] == topic) for topic in
              {m[0] for m in run.messages}}
    assert {name: t['count'] for name, t in summary['topics'].items()} == counts
    assert summary['topics'][SIM_TIP_TOPIC]['type'] == 'geometry_msgs/msg/PoseStamped'
    assert summary['topics'][SIM_TIP_TOPIC]['rate_hz'] == pytest.approx(1000.0)
    assert summary['topics'][SERVO_JP_TOPIC]['rate_hz'] == pytest.approx(1000.0)
    assert summary['message_count'] == len(run.messages)
    assert summary['duration_s'] == pytest.approx(run.duration_s)
    assert summary['start_time_ns'] == T0
    assert summary['start_time'].startswith('2023-11-14T22:13:20')
    assert summary['file_size_bytes'] == (bag_dir / 'run1_0.mcap').stat().st_size
    assert summary['recovered'] is False and summary['problems'] == []
    assert summary['recorder_metadata'] == {'dropped_total': '3', 'recorded_total': '1234'}


def test_flatten_names_every_field():
    flat = contents.flatten(joint_state(T0 + 5, n=2))
    assert flat == {'header.stamp.sec': 1_700_000_000, 'header.stamp.nanosec': 5,
                    'header.frame_id': 'base', 'name.0': 'a0', 'name.1': 'a1',
                    'position.0': 0.0, 'position.1': 0.001}
    path = contents.flatten(path_message(T0, [(1, 2, 3), (4, 5, 6)]))
    assert path['poses.1.pose.position.x'] == 4.0
    assert path['poses.0.pose.orientation.w'] == 1.0
    assert path['poses.1.header.frame_id'] == 'base'


def test_export_csv_writes_one_row_per_message(run, bag_dir, tmp_path):
    rows = contents.export_csv(bag_dir, SIM_TIP_TOPIC, tmp_path / 'tip.csv')
    with open(tmp_path / 'tip.csv', newline='') as file:
        table = list(csv.reader(file))
    assert rows == len(table) - 1 == 400
    assert table[0] == ['log_time_ns', 'header.stamp.sec', 'header.stamp.nanosec',
                        'header.frame_id', 'pose.position.x', 'pose.position.y',
                        'pose.position.z', 'pose.orientation.x', 'pose.orientation.y',
                        'pose.orientation.z', 'pose.orientation.w']
    first = next(m for m in sorted(run.messages, key=lambda m: m[1]) if m[0] == SIM_TIP_TOPIC)
    assert int(table[1][0]) == first[1]
    assert float(table[1][4]) == first[2].pose.position.x


def test_export_csv_takes_the_union_of_the_fields_in_order(tmp_path):
    write_bag(tmp_path / 'js', [(SERVO_JP_TOPIC, T0, joint_state(T0, n=1)),
                                (SERVO_JP_TOPIC, T0 + MS, joint_state(T0, n=3))])
    contents.export_csv(tmp_path / 'js', SERVO_JP_TOPIC, tmp_path / 'js.csv')
    with open(tmp_path / 'js.csv', newline='') as file:
        header, short, long = list(csv.reader(file))
    assert header == ['log_time_ns', 'header.stamp.sec', 'header.stamp.nanosec',
                      'header.frame_id', 'name.0', 'name.1', 'name.2', 'position.0',
                      'position.1', 'position.2']
    assert short[5:7] == ['', ''] and long[5:7] == ['a1', 'a2']


def test_export_of_an_unknown_topic_lists_the_topics(bag_dir, tmp_path):
    with pytest.raises(BagError, match='no topic .*/nope.*/eyerobot/sim/tip_pose'):
        contents.export_csv(bag_dir, '/nope', tmp_path / 'x.csv')


# --------------------------------------------------------------------------- plot

@pytest.mark.parametrize('extension, magic', [('svg', b'<?xml'), ('pdf', b'%PDF')])
def test_plot_writes_the_format_of_the_extension(bag_dir, tmp_path, extension, magic):
    out = tmp_path / f'plot.{extension}'
    assert cli.main(['plot', str(bag_dir), '-o', str(out)]) == 0
    assert out.read_bytes().startswith(magic)


def test_plot_writes_a_png(bag_dir, tmp_path):
    png = plotting.plot(bag_dir, tmp_path / 'run.png')
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert png.stat().st_size > 20_000


def test_plot_of_a_bag_with_some_topics_only(tmp_path):
    write_bag(tmp_path / 'servo', [(SERVO_JP_TOPIC, T0 + k * MS, joint_state(T0))
                                   for k in range(11)])
    png = plotting.plot(tmp_path / 'servo', tmp_path / 'servo.png')
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_the_comparison_plot_takes_runs_and_step_responses(bag_dir, tmp_path):
    from matplotlib.image import imread
    times = np.arange(1, 51) * 0.002
    steps = [('a', times, -50e-6 * np.exp(-times / 0.02)), ('b', times, np.zeros(50))]
    without = plotting.plot_comparison([('a', bag_dir), ('b', bag_dir)], tmp_path / 'two.png')
    both = plotting.plot_comparison([('a', bag_dir), ('b', bag_dir)], tmp_path / 'three.png',
                                    steps=steps)
    # The step responses are a third panel: the figure grows by its height.
    assert imread(both).shape[0] > imread(without).shape[0] * 1.2
    assert imread(both).shape[1] == imread(without).shape[1]


def test_plot_leaves_no_pyplot_state(bag_dir, tmp_path):
    plotting.plot(bag_dir, tmp_path / 'a.png')
    assert 'matplotlib.pyplot' not in sys.modules or not sys.modules[
        'matplotlib.pyplot'].get_fignums()


# --------------------------------------------------------------------------- files

def test_a_bare_mcap_reads_like_its_directory(bag_dir):
    bare = bag_dir / 'run1_0.mcap'
    assert analysis.report(bare) == analysis.report(bag_dir)
    assert list(reader.iter_messages(bare)) == list(reader.iter_messages(bag_dir))
    assert contents.info(bare)['topics'] == contents.info(bag_dir)['topics']


def test_messages_are_topic_type_time_bytes_and_definition(run, bag_dir):
    raw = list(reader.iter_messages(bag_dir, [STATUS_TOPIC]))
    assert len(raw) == sum(1 for m in run.messages if m[0] == STATUS_TOPIC)
    topic, type_name, ns, data, definition = raw[0]
    assert (topic, type_name, ns) == (STATUS_TOPIC, 'eyerobot_msgs/msg/ControllerStatus', T0)
    assert definition.startswith('# What the controller is doing')  # the bag's own text
    assert deserialize_message(data, ControllerStatus).state == ControllerStatus.IDLE
    decoded = next(reader.read_messages(bag_dir, [STATUS_TOPIC]))
    assert decoded[3].state == ControllerStatus.IDLE


def make_file(name, data):
    def make(directory):
        (directory / name).write_bytes(data)
        return directory / name
    return make


def make_dir(directory):
    (directory / 'dir').mkdir()
    (directory / 'dir' / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n')
    return directory / 'dir'


@pytest.mark.parametrize('make, message', [
    (lambda directory: directory / 'missing', 'no such file or directory'),
    (make_file('empty.mcap', b''), 'empty file'),
    (make_file('noise.mcap', np.random.default_rng(1).bytes(5000)), 'not an MCAP file'),
    (make_dir, r'no \.mcap file in this directory'),
    (make_file('magic.mcap', b'\x89MCAP'), 'inside the MCAP magic'),
])
def test_unreadable_bags_give_a_clear_error(tmp_path, make, message):
    path = make(tmp_path)
    with pytest.raises(BagError, match=message):
        reader.open_bag(path)
    assert cli.main(['info', str(path)]) == 2


def test_a_file_cut_inside_its_header_has_nothing_to_recover(bag_dir, tmp_path):
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes((bag_dir / 'run1_0.mcap').read_bytes()[:14])
    with pytest.raises(BagError, match='before the end of its MCAP header'):
        reader.open_bag(cut)


def data_end(path):
    """Where the data section ends (the summary starts) in a closed file: the footer
    record (opcode, length, summary_start, summary_offset_start, crc) before the magic."""
    data = path.read_bytes()
    footer = data[-8 - 29:-8]
    assert footer[0] == 0x02  # the footer opcode
    return struct.unpack('<Q', footer[9:17])[0]


def last_chunk_middle(path):
    with open(path, 'rb') as file:
        chunk = make_reader(file).get_summary().chunk_indexes[-1]
    return chunk.chunk_start_offset + chunk.chunk_length // 2


@pytest.mark.parametrize('where', ['0.25', '0.5', '0.75', 'last chunk'])
def test_a_truncated_copy_is_recovered_as_a_prefix(bag_dir, tmp_path, where):
    original_file = bag_dir / 'run1_0.mcap'
    data = original_file.read_bytes()
    size = last_chunk_middle(original_file) if where == 'last chunk' else int(
        data_end(original_file) * float(where))
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:size])
    bag = reader.open_bag(cut)
    original = list(reader.iter_messages(bag_dir))
    kept = list(reader.iter_messages(bag))
    assert bag.recovered
    assert 0 < len(kept) < len(original)
    assert kept == original[:len(kept)]
    assert bag.message_count == len(kept)
    [problem] = bag.problems
    assert 'truncated' in problem and f'{len(kept)} messages recovered' in problem
    summary = contents.info(bag)
    assert summary['recovered'] is True and summary['message_count'] == len(kept)
    # The record is written at close, before the last chunk is finished.
    assert summary['recorder_metadata'] == (
        None if where != 'last chunk' else {'dropped_total': '3', 'recorded_total': '1234'})
    analysis.report(bag)  # the figures of what is left


def test_a_copy_cut_in_its_summary_keeps_every_message(bag_dir, tmp_path):
    data = (bag_dir / 'run1_0.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:(data_end(bag_dir / 'run1_0.mcap') + len(data)) // 2])
    bag = reader.open_bag(cut)
    assert bag.recovered and 'truncated' in bag.problems[0]
    assert list(reader.iter_messages(bag)) == list(reader.iter_messages(bag_dir))
    assert bag.recorder_metadata == {'dropped_total': '3', 'recorded_total': '1234'}


def test_a_damaged_chunk_is_read_past_by_the_index(bag_dir, tmp_path):
    data = bytearray((bag_dir / 'run1_0.mcap').read_bytes())
    with open(bag_dir / 'run1_0.mcap', 'rb') as file:
        chunks = make_reader(file).get_summary().chunk_indexes
    chunk = chunks[len(chunks) // 2]
    middle = chunk.chunk_start_offset + chunk.chunk_length - 20
    data[middle] ^= 0xFF
    damaged = tmp_path / 'damaged.mcap'
    damaged.write_bytes(bytes(data))
    bag = reader.open_bag(damaged)
    kept = list(reader.iter_messages(bag))
    original = list(reader.iter_messages(bag_dir))
    assert bag.recovered and 'damaged' in bag.problems[0]
    # Only that chunk's messages are lost (test_reindex counts them exactly).
    assert 0 < len(original) - len(kept) == bag.lost_messages < len(original) / 10
    assert kept[-1] == original[-1]


def test_a_killed_writer_leaves_a_recoverable_bag(tmp_path):
    """SIGKILL a real writer after a flush: the flushed messages are all there."""
    script = textwrap.dedent(f'''
        import sys, time
        from rclpy.qos import QoSProfile
        from rclpy.serialization import serialize_message
        from sensor_msgs.msg import JointState
        from eyerobot_recording.writer import BagWriter, qos_dict
        writer = BagWriter(sys.argv[1], chunk_size=2048)
        writer.add_topic({SERVO_JP_TOPIC!r}, 'sensor_msgs/msg/JointState',
                         [qos_dict(QoSProfile(depth=10))])
        data = serialize_message(JointState(name=['a0', 'a1'], position=[1.0, 2.0]))
        for k in range(300):
            writer.write({SERVO_JP_TOPIC!r}, data, log_time_ns={T0} + k)
        writer.flush()
        for k in range(300, 310):  # still in the open chunk: lost with the process
            writer.write({SERVO_JP_TOPIC!r}, data, log_time_ns={T0} + k)
        print('flushed', flush=True)
        time.sleep(60)
    ''')
    directory = tmp_path / 'killed'
    process = subprocess.Popen([sys.executable, '-c', script, str(directory)],
                               stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().strip() == 'flushed'
    finally:
        process.kill()
        process.wait(timeout=10)
    # metadata.yaml is written as the bag opens and as topics come: it lists them.
    assert SERVO_JP_TOPIC in (directory / 'metadata.yaml').read_text()
    bag = reader.open_bag(directory)
    assert bag.recovered and bag.message_count == 300
    assert '300 messages recovered' in bag.problems[0]
    times = [m.log_time_ns for m in reader.iter_messages(bag)]
    assert times == [T0 + k for k in range(300)]
    assert analysis.report(bag)['control_rate_wall_hz'] == pytest.approx(300 / 299e-9)


def test_several_files_are_read_in_order(run, bag_dir, tmp_path):
    directory = tmp_path / 'split'
    directory.mkdir()
    shutil.copy(bag_dir / 'run1_0.mcap', directory / 'split_0.mcap')
    other = write_bag(tmp_path / 'more', [(SERVO_JP_TOPIC, T0 + 10**9, joint_state(T0))])
    shutil.copy(other.path, directory / 'split_1.mcap')
    summary = contents.info(directory)
    assert summary['topics'][SERVO_JP_TOPIC]['count'] == run.servo_count + 1
    assert len(summary['files']) == 2 and not summary['recovered']
    times = [m.log_time_ns for m in reader.iter_messages(directory, [SERVO_JP_TOPIC])]
    assert times[-1] == T0 + 10**9 and times[:-1] == sorted(times[:-1])
    # A recorder killed right after it opened its next file leaves it empty.
    (directory / 'split_2.mcap').write_bytes(b'')
    bag = reader.open_bag(directory)
    assert bag.recovered and bag.message_count == len(run.messages) + 1
    assert 'split_2.mcap: empty file' in bag.problems[0]


# --------------------------------------------------------------------------- the CLI

def test_cli_info_prints_a_table(bag_dir, capsys):
    assert cli.main(['info', str(bag_dir)]) == 0
    out = capsys.readouterr().out
    assert 'recovered:  no' in out and 'dropped_total=3' in out
    line = next(x for x in out.splitlines() if x.startswith(SIM_TIP_TOPIC))
    assert line.split()[1:] == ['geometry_msgs/msg/PoseStamped', '400', '1000.0']


def test_info_shows_the_recorders_per_topic_counts_as_columns(run, tmp_path, capsys):
    # (They came as one line of JSON, thousands of characters long.)
    counts = {SIM_TIP_TOPIC: 400, STATUS_TOPIC: 7}
    write_bag(tmp_path / 'counted', run.messages, {
        'received_total': '407', 'dropped_total': '2', 'received': json.dumps(counts),
        'dropped': json.dumps({SIM_TIP_TOPIC: 2, STATUS_TOPIC: 0})})
    assert cli.main(['info', str(tmp_path / 'counted')]) == 0
    out = capsys.readouterr().out
    assert 'recorder:   received_total=407, dropped_total=2\n' in out and '{' not in out
    header = next(x for x in out.splitlines() if x.startswith('topic'))
    assert header.split() == ['topic', 'type', 'count', 'rate', '[Hz]', 'received',
                              'dropped']
    line = next(x for x in out.splitlines() if x.startswith(SIM_TIP_TOPIC))
    assert line.split()[1:] == ['geometry_msgs/msg/PoseStamped', '400', '1000.0', '400', '2']
    line = next(x for x in out.splitlines() if x.startswith(PLANNED_PATH_TOPIC))
    assert line.split()[-2:] == ['-', '-']  # not counted by the recorder


def test_cli_report_prints_the_json(bag_dir, capsys):
    assert cli.main(['report', str(bag_dir)]) == 0
    assert json.loads(capsys.readouterr().out) == analysis.report(bag_dir)


@pytest.mark.parametrize('command', [['report'], ['plot', '-o', 'p.png']])
def test_cli_report_and_plot_of_a_bag_that_is_no_eyerobot_run_say_so(tmp_path, capsys,
                                                                     command, monkeypatch):
    # (They exited 0 with null figures, an empty plot.)
    from std_msgs.msg import String
    writer = BagWriter(tmp_path / 'other')
    writer.add_topic('/chatter', 'std_msgs/msg/String', QOS)
    writer.write('/chatter', serialize_message(String(data='hello')), log_time_ns=T0)
    writer.close()
    monkeypatch.chdir(tmp_path)
    assert cli.main([command[0], str(tmp_path / 'other'), *command[1:]]) == 2
    printed = capsys.readouterr()
    assert printed.out == '' and printed.err.splitlines() == [
        f"eyerobot-bag: {tmp_path / 'other'}: no eyerobot run: none of its topics "
        "(/chatter) is of the graph's"]
    assert not (tmp_path / 'p.png').exists()


def test_cli_export_and_plot(bag_dir, tmp_path, capsys):
    assert cli.main(['export', str(bag_dir), '--topic', STATUS_TOPIC,
                         '--csv', str(tmp_path / 's.csv')]) == 0
    assert (tmp_path / 's.csv').read_text().startswith('log_time_ns,header.stamp.sec,')
    assert cli.main(['plot', str(bag_dir), '-o', str(tmp_path / 'p.png')]) == 0
    assert (tmp_path / 'p.png').read_bytes()[:4] == b'\x89PNG'


def test_cli_export_to_stdout_writes_only_the_csv(bag_dir, tmp_path, capsys):
    assert cli.main(['export', str(bag_dir), '--topic', SIM_TIP_TOPIC,
                     '--csv', str(tmp_path / 'tip.csv')]) == 0
    to_file = capsys.readouterr()
    assert to_file.out == f'{tmp_path / "tip.csv"}: 400 rows of {SIM_TIP_TOPIC}\n'
    assert cli.main(['export', str(bag_dir), '--topic', SIM_TIP_TOPIC, '--csv', '-']) == 0
    to_stdout = capsys.readouterr()
    with open(tmp_path / 'tip.csv', newline='', encoding='utf-8') as file:
        assert to_stdout.out == file.read()  # the same bytes as the file, and nothing else
    assert to_stdout.err == f'stdout: 400 rows of {SIM_TIP_TOPIC}\n'


def _closed_stdout_run(argv):
    """Run with stdout a pipe whose reader has gone, as in `argv | head -1` once head
    has read its line: the first write fails (EPIPE) whenever it comes."""
    read, write = os.pipe()
    os.close(read)
    try:
        return subprocess.run(argv, stdout=write, stderr=subprocess.PIPE, text=True,
                              timeout=120)
    finally:
        os.close(write)


def _installed(name):
    script = Path(sys.executable).parent / name
    if not script.exists():
        pytest.skip(f'{script} is not installed (pip install -e ./eyerobot_recording)')
    return str(script)


@pytest.mark.parametrize('argv', [
    ['info', '{bag}'], ['report', '{bag}'], ['diff', '{bag}', '{bag}'],
    ['export', '{bag}', '--topic', SIM_TIP_TOPIC, '--csv', '-'],
])
def test_cli_a_closed_pipe_ends_quietly_with_141(bag_dir, argv):
    # 141 = 128 + SIGPIPE: what the shell reports for seq, cat or yes in the same place.
    result = _closed_stdout_run([_installed('eyerobot-bag'),
                                 *(a.format(bag=bag_dir) for a in argv)])
    assert (result.returncode, result.stderr) == (141, '')


def test_cli_export_into_head_gives_the_header_and_no_traceback(bag_dir):
    script = _installed('eyerobot-bag')
    result = subprocess.run(f'{script} export {bag_dir} --topic {SIM_TIP_TOPIC} --csv - | head -1;'
                            ' echo "${PIPESTATUS[0]}"', shell=True, executable='/bin/bash',
                            capture_output=True, text=True, timeout=120)
    header, status = result.stdout.splitlines()
    assert header.startswith('log_time_ns,header.stamp.sec,')
    assert status in ('0', '141')  # which of head's exit and our next write comes first
    assert 'Traceback' not in result.stderr and 'Broken pipe' not in result.stderr


def test_cli_reports_a_recovered_bag_on_stderr(bag_dir, tmp_path, capsys):
    data = (bag_dir / 'run1_0.mcap').read_bytes()
    (tmp_path / 'cut.mcap').write_bytes(data[:len(data) // 2])
    assert cli.main(['report', str(tmp_path / 'cut.mcap')]) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)
    assert 'eyerobot-bag: warning:' in captured.err and 'messages recovered' in captured.err


@pytest.mark.parametrize('argv, message', [
    (['info', '/nonexistent/bag'], 'no such file or directory'),
    (['export', '{bag}', '--topic', '/nope', '--csv', '{tmp}/x.csv'], 'no topic'),
    (['export', '{bag}', '--topic', STATUS_TOPIC, '--csv', '/nonexistent/dir/x.csv'],
     'No such file or directory'),
    (['plot', '{bag}', '-o', '{tmp}/x.tiff2'], 'cannot write a picture as .tiff2; the formats: '),
    (['report', '{bag}', '--scene', '{tmp}/missing.yaml'], 'cannot read the scene'),
    (['frobnicate'], 'invalid choice'),
    ([], 'required'),
])
def test_cli_user_errors_exit_2_with_a_message(bag_dir, tmp_path, capsys, argv, message):
    argv = [a.format(bag=bag_dir, tmp=tmp_path) for a in argv]
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith('eyerobot-bag: ') and message in captured.err
    assert 'Traceback' not in captured.err


def test_cli_help_exits_0(capsys):
    assert cli.main(['--help']) == 0
    assert 'eyerobot-bag' in capsys.readouterr().out


# --------------------------------------------------------------------------- diff

def _run_messages(log_offset_ns=0, idle_states=1, keep_alives=0, heartbeats=1, moved=None,
                  stale_before_entry=False):
    """A small run: idle states at 0, the entry at 2 ms, five periods of set-points and
    tip poses; `moved` = (period, offset) shifts one tip pose; `stale_before_entry`: the
    controller held a while for a late state before the entry."""
    log = T0 + log_offset_ns
    messages = [(SERVO_JP_TOPIC, log + i, joint_state(0)) for i in range(idle_states)]
    messages.append((STATUS_TOPIC, log + 10, status_message(0, ControllerStatus.IDLE)))
    if stale_before_entry:
        messages.append((STATUS_TOPIC, log + 11, status_message(0, ControllerStatus.HOLDING)))
        messages.append((STATUS_TOPIC, log + 12, status_message(0, ControllerStatus.IDLE)))
    messages.append((STATUS_TOPIC, log + 20, status_message(2 * MS, ControllerStatus.ENTERING)))
    for k in range(5):
        ns, t = (2 + 2 * k) * MS, log + (k + 1) * 1000
        x = 1e-5 * k + (moved[1] if moved and moved[0] == k else 0.0)
        messages.append((SERVO_JP_TOPIC, t, joint_state(ns)))
        for repeat in range(1 + (keep_alives if k == 4 else 0)):
            messages.append((SIM_TIP_TOPIC, t + 1 + repeat, pose_message(ns, (x, 0, 0))))
        for beat in range(heartbeats):  # the wall-clock status timer
            messages.append((STATUS_TOPIC, t + 500 + beat,
                             status_message(ns, ControllerStatus.ENTERING)))
    messages.append((STATUS_TOPIC, log + 9000, status_message(10 * MS, ControllerStatus.DONE)))
    return messages


def test_diff_finds_the_same_run_whatever_the_wall_clock_did(tmp_path):
    write_bag(tmp_path / 'a', _run_messages())
    # B: received at other times, more idle states before the entry, a hold for a late
    # state before the entry (a busy machine starting the nodes), the last state repeated
    # by keep-alives, more heartbeat statuses: the same run.
    write_bag(tmp_path / 'b', _run_messages(5 * MS, idle_states=4, keep_alives=3, heartbeats=3,
                                            stale_before_entry=True))
    assert diff.differences(tmp_path / 'a', tmp_path / 'b') == []
    assert cli.main(['diff', str(tmp_path / 'a'), str(tmp_path / 'b')]) == 0


def test_diff_says_where_two_runs_part(tmp_path, capsys):
    write_bag(tmp_path / 'a', _run_messages())
    write_bag(tmp_path / 'c', _run_messages(moved=(3, 1e-9)))  # 1 nm off in period 3
    found = diff.differences(tmp_path / 'a', tmp_path / 'c')
    assert [(d.topic, d.index) for d in found] == [(SIM_TIP_TOPIC, 3)]
    assert 'A stamped 0.008000 s, B 0.008000 s' in found[0].text
    assert cli.main(['diff', str(tmp_path / 'a'), str(tmp_path / 'c')]) == 1
    assert f'{SIM_TIP_TOPIC} (message 3): the messages differ' in capsys.readouterr().out
    write_bag(tmp_path / 'd', [m for m in _run_messages() if m[0] != SERVO_JP_TOPIC])
    assert [(d.topic, d.text) for d in diff.differences(tmp_path / 'a', tmp_path / 'd')] == \
        [(SERVO_JP_TOPIC, 'only in A')]


def test_a_bag_with_the_old_schemas_still_reads(tmp_path, monkeypatch):
    """Bags written before the schemas followed rosbag2 name their dependencies
    `MSG: pkg/msg/Type`; eyerobot-bag reads the types by name, not from the schemas."""
    from eyerobot_common import definitions
    from eyerobot_recording import writer as writer_module

    real = definitions.message_definition

    def old_style(type_name: str) -> str:
        return re.sub(r'^MSG: (\w+)/(\w+)$', r'MSG: \1/msg/\2', real(type_name),
                      flags=re.MULTILINE)

    monkeypatch.setattr(writer_module, 'message_definition', old_style)
    write_bag(tmp_path / 'old', _run_messages())
    with open(next((tmp_path / 'old').glob('*.mcap')), 'rb') as file:
        schemas = make_reader(file).get_summary().schemas.values()
        assert any(b'MSG: std_msgs/msg/Header' in s.data for s in schemas)
    assert diff.differences(tmp_path / 'old', _new_bag(tmp_path)) == []
    assert cli.main(['info', str(tmp_path / 'old')]) == 0


def _new_bag(tmp_path):
    write_bag(tmp_path / 'new', _run_messages())
    return tmp_path / 'new'


# --------------------------------------------------------------------------- compare

def test_compare_finds_the_run_whose_tip_strayed_twice_as_far(run, bag_dir, tmp_path, capsys):
    worse = tmp_path / 'worse'
    write_bag(worse, Run(tip_offsets_m=(2 * UM, 6 * UM, 4 * UM)).messages)
    same = tmp_path / 'same'
    write_bag(same, run.messages)
    figure = tmp_path / 'compare.svg'
    assert cli.main(['compare', str(bag_dir), str(same), str(worse), '-o', str(figure)]) == 1
    out = capsys.readouterr().out
    rms = math.sqrt(np.mean(run.tip_errors ** 2))
    row = next(line for line in out.splitlines() if line.startswith('tip error RMS [um]'))
    # A, the same run, the worse one (twice the errors), then the differences from A.
    assert row.split()[4:9] == [f'{rms / UM:.4f}', f'{rms / UM:.4f}', f'{2 * rms / UM:.4f}',
                                '+0.0000', '(+0.0']
    assert 'B (same): no figure worse than A' in out
    assert 'C (worse) is worse than A:' in out
    worse_lines = [line for line in out.split('C (worse) is worse than A:')[1].splitlines()
                   if line.startswith('  ')]
    assert [line.split(':')[0].strip() for line in worse_lines] == \
        ['tip error RMS [um]', 'tip error max [um]']
    assert figure.read_bytes().startswith(b'<?xml')  # the format of the extension
    # A tolerance above +100 % lets the doubled errors pass.
    assert cli.main(['compare', str(bag_dir), str(worse), '--tolerance', '101']) == 0
    capsys.readouterr()
    # JSON for a CI job: the figures of each run and what is worse.
    assert cli.main(['compare', str(bag_dir), str(worse), '--json']) == 1
    answer = json.loads(capsys.readouterr().out)
    assert [r['figures']['samples_reached'] for r in answer['runs']] == [run.samples_reached] * 2
    assert len(answer['worse'][str(worse)]) == 2


def test_compare_warns_when_the_runs_traced_different_plans(bag_dir, tmp_path, capsys):
    other = tmp_path / 'other'
    made = Run()
    made.messages = [(topic, ns, path_message(T0, made.planned[:-1]))
                     if topic == PLANNED_PATH_TOPIC and ns == T0 + 50 * MS else (topic, ns, m)
                     for topic, ns, m in made.messages]  # the last plan one sample short
    write_bag(other, made.messages)
    cli.main(['compare', str(bag_dir), str(other)])
    err = capsys.readouterr().err
    assert 'eyerobot-bag compare: warning: B (other) traced another plan than A (20 samples, A ' \
        '21): its figures are not of the same path' in err, err
    cli.main(['compare', str(bag_dir), str(other), '--json'])
    assert json.loads(capsys.readouterr().out)['different_plans'] == [str(other)]
    cli.main(['compare', str(bag_dir), str(bag_dir)])
    assert 'warning' not in capsys.readouterr().err


@pytest.mark.parametrize('options, message', [
    (['--tolerance', 'nan'], '--tolerance must be a finite percentage'),
    (['--floor', 'speed=1'], "no figure 'speed'"),
    (['-o', 'compare.xyz'], 'cannot write a picture as .xyz; the formats: '),
])
def test_compare_refuses_bad_options_with_the_reason(bag_dir, options, message, capsys):
    assert cli.main(['compare', str(bag_dir), str(bag_dir), *options]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count('\n') == 1, err
