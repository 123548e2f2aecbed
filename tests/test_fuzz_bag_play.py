"""Fuzz: `eyerobot-bag play` on corrupt bags, into the running graph.

Cut, garbled, wrong-schema, hostile metadata, bad options: what is readable plays (exit 0,
warnings in one line each), the rest is refused in one line (exit 2); junk and NaN played
onto the graph's command topics move nothing (the rule for bad input: tests/fuzzing.py).
"""

import random
from collections import Counter
from pathlib import Path

import pytest
import yaml
from fuzzing import Stillness, bad_delta, bad_joint_state, one_line, run_batch
from fuzzing import fuzz_graph as fuzz_graph
from mcap.writer import CompressionType, Writer
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from eyerobot_common.definitions import message_definition
from eyerobot_common.graph import (
    DELTA,
    MANUAL_DELTA,
    NAMESPACE,
    REQUEST_NEXT_SAMPLE,
    SERVO_JP,
)
from eyerobot_msgs.msg import SampleRequest, TaskDelta
from eyerobot_recording.writer import BagWriter, qos_dict

pytestmark = pytest.mark.ros

BAG_CUTS, BAG_GARBLES = 12, 12  # seeded cases, besides the hand-picked ones
BAG_T0 = 1_797_000_000_000_000_000  # [ns], an epoch time as recorded
MS = 1_000_000
STREAM = f'{NAMESPACE}/fuzz/stream'    # no node of the graph subscribes these two
LATCHED = f'{NAMESPACE}/fuzz/latched'


def _wire(message) -> bytes:
    data = serialize_message(message)
    return data + bytes(-len(data) % 4)


def _undecodable(rng, cls) -> bytes:
    """Bytes that do not decode as `cls`: what a subscriber of its topic drops."""
    while True:
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 48)))
        try:
            deserialize_message(data, cls)
        except Exception:  # noqa: BLE001 (rclpy raises several kinds on junk)
            return data


def _base_bag(path: Path, rng, compression=CompressionType.NONE) -> Path:
    """A small bag as the recorder writes it: a stream and a latched topic nobody in the
    graph takes, and the graph's command topics with what the nodes refuse (bytes that do
    not decode, NaN set-points and deltas, requests for samples that do not exist).

    Uncompressed by default, so that every record has the same place in every run and the
    seeded damage hits the same ones (rclpy leaves CDR's padding bytes as memory had
    them, and zstd's output, and so every offset after it, changes with them)."""
    writer = BagWriter(path, chunk_size=2048, compression=compression)  # many chunks
    reliable = qos_dict(QoSProfile(depth=10))
    for topic, type_name in ((STREAM, 'sensor_msgs/msg/JointState'),
                             (LATCHED, 'std_msgs/msg/String'),
                             (SERVO_JP.name, SERVO_JP.type), (MANUAL_DELTA.name, MANUAL_DELTA.type),
                             (DELTA.name, DELTA.type),
                             (REQUEST_NEXT_SAMPLE.name, REQUEST_NEXT_SAMPLE.type)):
        writer.add_topic(topic, type_name, [reliable])
    for i in range(200):
        t = BAG_T0 + i * MS
        writer.write(STREAM, _wire(JointState(name=['q'], position=[float(i)])), t)
        if i == 0:
            writer.write(LATCHED, _wire(String(data='the scene')), t)
        if i % 10 == 5:
            writer.write(SERVO_JP.name, _wire(bad_joint_state(rng)), t)
            writer.write(SERVO_JP.name, _undecodable(rng, JointState), t)
            writer.write(MANUAL_DELTA.name, _wire(bad_delta(rng)), t)
            writer.write(DELTA.name, _undecodable(rng, TaskDelta), t)
            writer.write(REQUEST_NEXT_SAMPLE.name, _wire(SampleRequest(index=10 ** 6)), t)
    writer.close()
    return path


def _other_writer(path: Path, channels, messages=3) -> Path:
    """A bare .mcap of another writer: `channels` are (topic, schema name, schema
    encoding, message encoding, channel metadata)."""
    with open(path, 'wb') as file:
        writer = Writer(file)
        writer.start(profile='ros2')
        ids = []
        for topic, schema, schema_encoding, encoding, metadata in channels:
            try:
                data = message_definition(schema).encode()
            except Exception:  # noqa: BLE001 (a type nobody has)
                data = b'int32 x\n'
            ids.append(writer.register_channel(topic, encoding, writer.register_schema(
                schema, schema_encoding, data), metadata=metadata))
        for i in range(messages):
            for channel in ids:
                writer.add_message(channel, log_time=BAG_T0 + i * MS, data=_wire(
                    String(data=str(i))), publish_time=BAG_T0 + i * MS)
        writer.finish()
    return path


def _corrupt_bags(rng, base: Path, folder: Path) -> list[Path]:
    mcap = base / f'{base.name}_0.mcap'
    data = mcap.read_bytes()
    bags = []

    def bag_dir(name: str, content: bytes, metadata: bytes | None = None) -> Path:
        directory = folder / name
        directory.mkdir()
        (directory / f'{name}_0.mcap').write_bytes(content)
        (directory / 'metadata.yaml').write_bytes(
            (base / 'metadata.yaml').read_bytes().replace(base.name.encode(), name.encode())
            if metadata is None else metadata)
        return directory

    for i in range(BAG_CUTS):  # cut in the middle (and at the ends of its header)
        at = rng.choice([rng.randrange(len(data)), 8, 9, 20, len(data) - 1])
        bags.append(bag_dir(f'cut{i}', data[:at]))
    for i in range(BAG_GARBLES):  # bytes overwritten, zeroed, left out, put in
        garbled = bytearray(data)
        kind, at = i % 4, rng.randrange(8, len(data))
        if kind == 0:
            for _ in range(rng.randrange(1, 30)):
                garbled[rng.randrange(8, len(data))] = rng.randrange(256)
        elif kind == 1:
            size = rng.randrange(1, 500)
            garbled[at:at + size] = bytes(len(garbled[at:at + size]))
        elif kind == 2:
            del garbled[at:at + rng.randrange(1, 100)]
        else:
            garbled[at:at] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 100)))
        bags.append(bag_dir(f'garbled{i}', bytes(garbled)))
    metadata = (base / 'metadata.yaml').read_bytes()
    for i, content in enumerate([b'\xff\xfe garbage', b'[' * 10_000, b'- a\n- b\n',
                                 b'rosbag2_bagfile_information:\n  relative_file_paths: '
                                 b'[../../../etc/passwd, nope.mcap]\n', b'',
                                 metadata.replace(b'offered_qos_profiles', b'offered_qos_pro')
                                 ]):
        bags.append(bag_dir(f'metadata{i}', data, content))
    for name, content in [('empty.mcap', b''), ('magic.mcap', data[:8]),
                          ('garbage.mcap', bytes(rng.randrange(256) for _ in range(5000))),
                          ('magic_then_garbage.mcap', data[:8] + bytes(rng.randrange(256)
                                                                       for _ in range(5000))),
                          ('doubled.mcap', data + data), ('reversed.mcap', data[::-1])]:
        (folder / name).write_bytes(content)
        bags.append(folder / name)
    (folder / 'no_mcap').mkdir()
    (folder / 'no_mcap' / 'metadata.yaml').write_bytes(metadata)
    bags.append(folder / 'no_mcap')
    string, qos = 'std_msgs/msg/String', {'offered_qos_profiles': yaml.safe_dump([{
        'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
        'durability': 'volatile'}])}
    for i, channels in enumerate([  # wrong schemas and channels of other writers
            [(STREAM, 'os/path/join', 'ros2msg', 'cdr', qos)],
            [(STREAM, 'rclpy/node/Node', 'ros2msg', 'cdr', qos), (LATCHED, string, 'ros2msg',
                                                                    'cdr', qos)],
            [(STREAM, '', 'ros2msg', 'cdr', qos)],
            [(STREAM, 'nosuch_msgs/msg/Thing', 'ros2msg', 'cdr', qos)],
            [(STREAM, string, 'ros2msg', 'json', qos)],
            [(STREAM, string, 'jsonschema', 'cdr', qos)],
            [(SERVO_JP.name, string, 'ros2msg', 'cdr', qos)],  # a String on servo_jp
            [(f'{STREAM}{k}', string, 'ros2msg', 'cdr', {'offered_qos_profiles': value})
             for k, value in enumerate(('- {history: keep_last, depth: abc}', '[' * 5000,
                                        '1' * 5000, '- {history: keep_last, depth: '
                                        '99999999999999999999}', '- {history: keep_last, '
                                        'depth: [1]}', '&a [*a]', ': :'))]]):
        bags.append(_other_writer(folder / f'writer{i}.mcap', channels))
    return bags


def test_corrupt_bags_play_what_is_readable_or_are_refused_in_one_line(fuzz_graph, tmp_path):
    node, graph = fuzz_graph
    rng = random.Random(20261221)
    still = Stillness(node)
    base = _base_bag(tmp_path / 'base', rng)
    (tmp_path / 'corrupt').mkdir()
    bags = [base, *_corrupt_bags(rng, base, tmp_path / 'corrupt')]
    # As the recorder writes it (zstd chunks), whole and cut at three places.
    recorded = _base_bag(tmp_path / 'recorded', random.Random(1), CompressionType.ZSTD)
    data = (recorded / 'recorded_0.mcap').read_bytes()
    for share in (3, 2, 1.5):
        cut = tmp_path / 'corrupt' / f'recorded_cut_{share}.mcap'
        cut.write_bytes(data[:int(len(data) / share)])
        bags.append(cut)
    bags.append(recorded)
    fast = ['--rate', '1000', '--delay', '0']
    cases = [['play', str(bag), *fast] for bag in bags]
    options = [['--rate', 'nan'], ['--rate', '0'], ['--rate', '-1'], ['--rate', 'inf'],
               ['--start-offset', 'nan'], ['--start-offset', '-1'],
               ['--start-offset', '1e300'], ['--delay', '-1'], ['--delay', 'inf'],
               ['--delay', 'nan'], ['--topics', '/nope'], ['--exclude', STREAM, LATCHED,
                                                           SERVO_JP.name, MANUAL_DELTA.name,
                                                           DELTA.name,
                                                           REQUEST_NEXT_SAMPLE.name],
               ['--topics', STREAM, '--clock', '--exclude', STREAM], ['--rate', 'x']]
    cases += [['play', str(base), *option] for option in options]
    results = run_batch('eyerobot_recording.cli:main', cases, tmp_path, 60)
    outcome = Counter()
    for argv, result in zip(cases, results, strict=True):
        assert result['traceback'] is None, (argv, result['traceback'])
        assert result['code'] in (0, 2), (argv, result)
        if result['code'] == 2:
            # The reason in one line (after an argument's: the usage below it; after what
            # began to play, for a bag found bad as it plays).
            lines = [line for line in result['stderr'].strip().splitlines()
                     if not line.startswith('playing ')]
            one_line(lines[0], 'eyerobot-bag: ')
            assert result['stdout'] == '', result
            outcome['refused'] += 1
        else:
            played = result['stdout'].strip()
            assert played.startswith('played ') and len(played.splitlines()) == 1, result
            # What plays, said once (no status line: stderr is no terminal); warnings.
            lines = result['stderr'].splitlines()
            assert sum(line.startswith('playing ') for line in lines) == 1, lines
            warnings = [line for line in lines if not line.startswith('playing ')]
            assert all(line.startswith('eyerobot-bag: warning: ') and len(line) <= 2000
                       for line in warnings), result['stderr'][-2000:]
            outcome['played, with warnings' if warnings else 'played'] += 1
    graph.alive()
    still.check()
    print(f'\nfuzz: eyerobot-bag play, {len(cases)} runs ({len(bags)} bags: cut, garbled, '
          f'damaged metadata, other writers; {len(options)} bad options): {dict(outcome)}; '
          'no traceback, the robot did not move')
