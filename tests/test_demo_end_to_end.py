"""The main job end to end: eyerobot-demo in lockstep, judged from the bag it leaves."""

import array
import contextlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import foxglove_decoders
import numpy as np
import pytest
import rclpy
from graph_testing import bag_statuses_and_plan, reached_in_order
from ros_testing import free_port, spin_until
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from eyerobot_common import graph
from eyerobot_kinematics import default_scene
from eyerobot_msgs.msg import ControllerStatus, TaskDelta
from eyerobot_recording import open_bag, read_messages
from eyerobot_recording.analysis import report
from eyerobot_recording.diff import differences
from eyerobot_recording.reader import deserialize, header_stamps_ns, iter_messages

# The demos run for minutes on a loaded 2-core machine; each subprocess has its own timeout.
pytestmark = [pytest.mark.ros, pytest.mark.timeout(2 * 900 + 60)]  # 2 x DEMO_TIMEOUT_S

UM = 1e-6
# The recorded types with a std_msgs/Header.
STAMPED_TYPES = {'nav_msgs/msg/Path', 'geometry_msgs/msg/PoseStamped', 'sensor_msgs/msg/JointState',
                 'eyerobot_msgs/msg/ControllerStatus', 'eyerobot_msgs/msg/PathSample',
                 'eyerobot_msgs/msg/TaskDelta', 'eyerobot_msgs/msg/SampleRequest'}
# A bound on a failure, not a speed: the realistic heart (about 18,000 control periods)
# took 269 s with a second suite beside it, and 336 s when a soak came on top (56
# periods a second); its own --timeout is 60 s less.
DEMO_TIMEOUT_S = 900
REFERENCE = Path(__file__).parent / 'data' / 'reference_heart'
# The two runs compared message for message: a hold on stale state (state_timeout_s is
# wall clock, 0.5 s by default) is the machine's doing, not the run's, and a loaded one
# stalled the loop that long (HOLDING in one run, TRACKING in the other).
NO_STALE_HOLD = ('--set', 'controller.state_timeout_s=20.0')


def _demo(*args) -> subprocess.CompletedProcess:
    """The demo run to its end; if it overruns, it and its nodes (its own process group)
    are killed, so that no graph is left in this worker's ROS domain for later tests."""
    demo = shutil.which('eyerobot-demo', path=str(Path(sys.executable).parent))
    command = [sys.executable, demo, *args, '--timeout', str(DEMO_TIMEOUT_S - 60)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=DEMO_TIMEOUT_S)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # whatever of its graph is left
        proc.wait()
    return subprocess.CompletedProcess(command, proc.returncode, out, err)


# A small triangle (0.3 mm a side at the scene's 1.5 mm per unit): the runs that check
# the options, the comparison and determinism, in seconds of tracing, not tens.
TRIANGLE = '# x y [shape units]\n0 0\n0.2 0\n0.1 0.2\n0 0\n'


@pytest.fixture(scope='module')
def triangle(tmp_path_factory):
    path = tmp_path_factory.mktemp('shapes') / 'triangle.txt'
    path.write_text(TRIANGLE)
    return path


@pytest.fixture(scope='module')
def triangle_run(tmp_path_factory, triangle):
    """The triangle on the default simulator (realistic), as the comparison's rcm run
    should repeat it."""
    out = tmp_path_factory.mktemp('demo') / 'triangle'
    # The Foxglove bridge watches too, on a free port.
    return out, _demo('--shape', str(triangle), '--out', str(out), '--foxglove',
                      str(free_port()), *NO_STALE_HOLD)


@pytest.fixture(scope='module')
def heart_run(tmp_path_factory):
    """`make demo`'s run: the heart on the default simulator (realistic)."""
    out = tmp_path_factory.mktemp('demo') / 'heart'
    return out, _demo('--shape', 'heart', '--out', str(out))


@pytest.fixture
def run(request, tmp_path, triangle):
    shape, fidelity = request.param
    if shape == 'heart':
        return request.getfixturevalue('heart_run')
    out = tmp_path / shape
    return out, _demo('--shape', str(triangle), '--fidelity', fidelity, '--out', str(out))


# The heart as a new user runs it (`make demo`: the default simulator, realistic, against
# the targets), and the kinematic simulator's exactness.
@pytest.mark.parametrize('run', [('heart', None), ('triangle', 'ideal')], indirect=True,
                         ids=['heart-realistic', 'triangle-ideal'])
def test_demo_traces_the_shape_through_the_trocar(run):
    out, result = run
    realistic = '--fidelity' not in result.args
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    for name in ('report.json', 'plot.png', 'scene.png', 'bag/metadata.yaml', 'bag/bag_0.mcap'):
        assert (out / name).is_file(), name

    bag = open_bag(out / 'bag')
    assert not bag.recovered
    # Every sample reached once and in order.
    statuses, planned = bag_statuses_and_plan(bag)
    assert planned and reached_in_order(statuses) == list(range(planned))

    # One time base: in lockstep every stamp of every topic is sim time (the run takes
    # less than a minute of it; wall-clock stamps are 1.7e9 s).
    stamped = [name for name, topic in bag.topics.items() if topic.type in STAMPED_TYPES]
    assert graph.PLANNED_PATH.name in stamped and graph.CONTROLLER_STATUS.name in stamped
    late = [(topic, message.header.stamp.sec) for topic, _, _, message in
            read_messages(bag, stamped) if message.header.stamp.sec > 600]
    assert late == []

    figures = report(bag, default_scene())
    assert figures['samples_reached'] == figures['samples_planned'] == planned
    assert figures['dropped_messages'] == 0, bag.recorder_metadata  # per topic
    if realistic:  # the targets for the rcm law on the realistic simulator
        assert figures['tip_error_rms_m'] <= 5 * UM and figures['tip_error_max_m'] <= 15 * UM
        assert figures['trocar_force_max_n'] <= 2e-3
    else:  # ideal: exact but for the reach tolerance (1 um) at which sample 0 counts
        assert figures['tip_error_rms_m'] < 1 * UM
        assert figures['rcm_error_max_m'] < 5 * UM
        assert figures['trocar_force_max_n'] is None  # no trocar spring in ideal
    written = json.loads((out / 'report.json').read_text())
    assert written.keys() == figures.keys()
    for key, value in figures.items():
        if value is None:  # e.g. no trocar force: the ideal simulator has no trocar spring
            assert written[key] is None, key
        elif not isinstance(value, float):  # counts, flags, what a damaged bag lost
            assert written[key] == value, key
        else:
            assert written[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    assert 'samples planned / reached' in result.stdout
    assert np.isfinite(figures['control_rate_wall_hz'])


def test_the_default_demo_is_no_worse_than_the_stored_reference(heart_run):
    # tests/data/reference_heart: the same demo, recorded with tools/reference_bag.py; a
    # change that makes the controller worse beyond the default tolerance fails here.
    out, result = heart_run
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    tool = shutil.which('eyerobot-bag', path=str(Path(sys.executable).parent))
    compared = subprocess.run([tool, 'compare', str(REFERENCE), str(out / 'bag'), '-o',
                               str(out / 'compare.png')], capture_output=True, text=True,
                              timeout=120)
    print(compared.stdout)  # pytest -s shows the table
    assert compared.returncode == 0, compared.stdout + compared.stderr
    assert 'no figure worse than A' in compared.stdout
    assert (out / 'compare.png').stat().st_size > 0


def test_the_comparisons_run_of_a_law_is_that_laws_demo_run_again(tmp_path, triangle,
                                                                  triangle_run):
    """One outcome per run: the comparison's rcm run is the triangle demo run again (the
    same seeds, the same defaults), message for message, and its figures its bag's report.
    (Two laws compared, their table and figure: the compare-laws tutorial,
    tests/test_tutorials.py.)"""
    out = tmp_path / 'compare'
    result = _demo('--compare', '--laws', 'rcm', '--shape', str(triangle), '--out', str(out),
                   *NO_STALE_HOLD)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    rows = json.loads((out / 'compare.json').read_text())
    assert [r['law'] for r in rows] == ['rcm']
    assert rows[0]['figures'] == report(open_bag(out / 'rcm' / 'bag'), default_scene())
    assert triangle_run[1].returncode == 0, triangle_run[1].stdout[-3000:]
    assert differences(triangle_run[0] / 'bag', out / 'rcm' / 'bag') == []


def _plain(value):
    """A decoded rclpy message as Foxglove's decoders give it in JSON (decode_bag.mjs):
    dicts of fields, lists for arrays."""
    if hasattr(value, 'get_fields_and_field_types'):
        return {name: _plain(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if isinstance(value, list | tuple | array.array | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, bytes):  # rclpy's `byte` (DiagnosticStatus.level): one byte
        return value[0]
    if isinstance(value, float) and math.isnan(value):  # JSON has no NaN: null
        return None
    return value


def test_the_bag_opens_in_foxglove_and_rosbags(triangle_run):
    """Every message of a demo bag decodes with Foxglove's own libraries (the schemas are
    rosbag2's) and with rosbags, to the values rclpy decodes from the same bytes."""
    out, result = triangle_run
    assert result.returncode == 0, result.stdout[-3000:]
    bag = open_bag(out / 'bag')
    script = foxglove_decoders.install()
    mcap = next((out / 'bag').glob('*.mcap'))
    code, printed, stderr = foxglove_decoders.decode(script, mcap)
    assert code == 0 and printed['errors'] == [], (printed.get('errors'), stderr[-2000:])
    datas = {}
    for message in iter_messages(bag):
        datas.setdefault((message.topic, message.type), []).append(message.data)
    # every topic with messages (a channel may have none: the bridge's manual_delta)
    assert {topic for topic, _ in datas} == {
        topic for topic, entry in printed['topics'].items() if entry['count'] > 0}
    # What a 3D panel needs is in the bag: the robot, its transforms, the scene.
    view = [graph.JOINT_STATES, graph.ROBOT_DESCRIPTION, graph.TF, graph.TF_STATIC,
            graph.VIZ_SCENE, graph.VIZ_TRACED_PATH]
    assert {(spec.name, spec.type) for spec in view} <= set(datas)
    assert '<robot name="eyerobot">' in printed['topics'][graph.ROBOT_DESCRIPTION.name][
        'first']['data']
    info = subprocess.run([sys.executable, shutil.which('eyerobot-bag', path=str(
        Path(sys.executable).parent)), 'info', str(out / 'bag')], capture_output=True,
        text=True, timeout=120)
    assert info.returncode == 0, info.stderr
    for spec in view:
        assert spec.name in info.stdout and spec.type in info.stdout, spec.name
    for (topic, type_name), raw in datas.items():
        seen = printed['topics'][topic]
        assert seen['type'] == type_name and seen['count'] == len(raw), topic
        if type_name in STAMPED_TYPES:
            assert [int(t) for t in seen['stamps']] == header_stamps_ns(raw, type_name).tolist()
        assert seen['first'] == _plain(deserialize(type_name, raw[0])), topic

    with AnyReader([out / 'bag'], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        counts = {}
        for connection, _, data in reader.messages():
            reader.deserialize(data, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    assert counts == {topic: len(raw) for (topic, _), raw in datas.items()}


def test_laws_without_compare_is_refused():
    demo = shutil.which('eyerobot-demo', path=str(Path(sys.executable).parent))
    result = subprocess.run([sys.executable, demo, '--laws', 'rcm'], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2 and '--laws needs --compare' in result.stderr


def test_ctrl_c_mid_trace_stops_cleanly_and_still_reports(tmp_path):
    """SIGINT to the process group, as a terminal sends it: no traceback, the bag closed,
    the report of what ran written, exit code 130."""
    demo = shutil.which('eyerobot-demo', path=str(Path(sys.executable).parent))
    out = tmp_path / 'interrupted'
    proc = subprocess.Popen([sys.executable, demo, '--shape', 'circle', '--fidelity',
                             'ideal', '--out', str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL,
                            start_new_session=True)
    rclpy.init()
    node = rclpy.create_node('demo_interrupt_test')
    reached = set()

    def on_status(status):
        if status.event == ControllerStatus.EVENT_REACHED and \
                status.event_source == TaskDelta.SOURCE_PLANNER:
            reached.add(status.event_index)

    node.create_subscription(ControllerStatus, graph.CONTROLLER_STATUS.name, on_status,
                             graph.qos(graph.CONTROLLER_STATUS))
    try:
        spin_until(node, lambda: len(reached) >= 3 or proc.poll() is not None,
                   DEMO_TIMEOUT_S / 2, 'three samples reached')
        os.killpg(proc.pid, signal.SIGINT)
        output, _ = proc.communicate(timeout=120)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, output[-3000:]
    assert 'Traceback' not in output and 'interrupted (Ctrl-C or SIGTERM)' in output, output
    assert (out / 'bag' / 'metadata.yaml').is_file()
    figures = json.loads((out / 'report.json').read_text())
    assert 0 < figures['samples_reached'] < figures['samples_planned'], figures
    logs = ''.join(p.read_text() for p in (out / 'logs').glob('*.log'))
    assert 'Traceback' not in logs and 'context is' not in logs, logs[-3000:]


def test_keep_up_keeps_the_graph_and_the_panel_up_after_the_run_until_ctrl_c(tmp_path,
                                                                             triangle):
    """(eyerobot-demo --panel exited with the run: a page opened late said No connection.)"""
    import queue
    import threading
    import time
    import urllib.request
    demo = shutil.which('eyerobot-demo', path=str(Path(sys.executable).parent))
    port, out = free_port(), tmp_path / 'kept'
    proc = subprocess.Popen([sys.executable, demo, '--shape', str(triangle), '--fidelity',
                             'ideal', '--keep-up', '--panel', str(port), '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    lines = queue.Queue()

    def read() -> None:
        for line in proc.stdout:
            lines.put(line)
    threading.Thread(target=read, daemon=True).start()
    printed = []
    try:
        deadline = time.monotonic() + DEMO_TIMEOUT_S / 2
        while not any('stay up (--keep-up)' in line for line in printed):
            assert proc.poll() is None and time.monotonic() < deadline, ''.join(printed)
            try:
                printed.append(lines.get(timeout=1.0))
            except queue.Empty:
                pass
        time.sleep(2.0)  # the run is over: still up
        assert proc.poll() is None
        panel = next(line.split(': ', 1)[1].strip() for line in printed
                     if line.startswith('the web panel: '))
        with urllib.request.urlopen(panel, timeout=10) as page:
            assert page.status == 200
        assert not (out / 'report.json').exists()  # the report after the stop
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    while not lines.empty():
        printed.append(lines.get())
    output = ''.join(printed)
    assert proc.returncode == 0 and 'Traceback' not in output, output[-3000:]
    figures = json.loads((out / 'report.json').read_text())
    assert figures['samples_reached'] == figures['samples_planned'] > 0, figures
