"""Damage costs only what is damaged: a killed writer's bag repaired by `reindex`, a
damaged chunk skipped by the reader, and `eyerobot-bag reindex`'s errors.

The bags are real (BagWriter, rclpy's CDR); no ROS node runs here.
"""

import shutil
from io import BytesIO
from pathlib import Path

import pytest
import yaml
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from test_bags import (
    MS,
    QOS,
    SERVO_JP_TOPIC,
    SIM_TIP_TOPIC,
    T0,
    TYPES,
    Run,
    joint_state,
    pose_message,
    write_bag,
)

from eyerobot_recording import analysis, cli, reader
from eyerobot_recording.bag_format import BagError
from eyerobot_recording.reindex import default_output, reindex
from eyerobot_recording.writer import BagWriter

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
HASH = TYPESTORE.hash_rihs01(TYPES[SERVO_JP_TOPIC][0])  # rosbags checks it against its own
PUBLISHED_EARLIER_NS = 7  # each message's publish time is this much before its log time


def mcap_messages(path):
    """(topic, log time, publish time, sequence, bytes) of every message of an MCAP file
    read by the mcap library as a stream, in file order."""
    channels, out = {}, []
    with open(path, 'rb') as file:
        for record in StreamReader(file).records:
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Message):
                out.append((channels[record.channel_id], record.log_time, record.publish_time,
                            record.sequence, record.data))
    return out


def killed_bag(tmp_path, flushed=300, unflushed=5):
    """A bag as a writer killed mid-write leaves it: `flushed` messages on two topics
    written and flushed, then `unflushed` more whose last chunk is torn (the file copied
    halfway into it), metadata.yaml as the writer left it; and the expected messages."""
    writer = BagWriter(tmp_path / 'live', chunk_size=2048)
    writer.add_topic(SERVO_JP_TOPIC, TYPES[SERVO_JP_TOPIC][0], QOS, HASH)
    writer.add_topic(SIM_TIP_TOPIC, TYPES[SIM_TIP_TOPIC][0], QOS)
    expected = []

    def write(k):
        topic = SERVO_JP_TOPIC if k % 3 else SIM_TIP_TOPIC
        ns = T0 + k * MS
        data = serialize_message(joint_state(ns) if k % 3 else pose_message(ns, (k, 0, 0)))
        writer.write(topic, data, ns, ns - PUBLISHED_EARLIER_NS)
        return topic, ns, data

    for k in range(flushed):
        expected.append(write(k))
    writer.flush()
    flushed_size = writer.path.stat().st_size
    for k in range(flushed, flushed + unflushed):
        write(k)
    writer.flush()
    torn = writer.path.read_bytes()[:(flushed_size + writer.path.stat().st_size) // 2]
    directory = tmp_path / 'killed'
    directory.mkdir()
    (directory / 'killed_0.mcap').write_bytes(torn)
    # The writer's metadata.yaml names its file after its directory: the copy keeps the
    # killed recorder's own (topics, zero counts), its file name adapted to the copy.
    (directory / 'metadata.yaml').write_text(
        (writer.directory / 'metadata.yaml').read_text().replace('live_0', 'killed_0'))
    writer.close()
    return directory, expected, writer


def test_a_killed_writer_left_a_metadata_yaml_with_its_topics(tmp_path):
    directory, _, _ = killed_bag(tmp_path)
    info = yaml.safe_load((directory / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert info['message_count'] == 0 and info['relative_file_paths'] == ['killed_0.mcap']
    assert [t['topic_metadata']['name'] for t in info['topics_with_message_count']] == [
        SERVO_JP_TOPIC, SIM_TIP_TOPIC]
    assert info['topics_with_message_count'][0]['topic_metadata'][
        'type_description_hash'] == HASH


def test_reindex_repairs_a_killed_writers_bag(tmp_path):
    directory, expected, live = killed_bag(tmp_path)
    torn = reader.open_bag(directory)
    assert torn.recovered and torn.message_count == len(expected) == 300
    assert torn.lost_messages is None  # a file cut short cannot tell what it lost

    done = reindex(directory)
    assert done.output == tmp_path / 'killed-reindexed' == default_output(directory)
    assert done.messages == 300
    assert (directory / 'killed_0.mcap').stat().st_size < live.path.stat().st_size  # untouched

    repaired = reader.open_bag(done.output)
    assert not repaired.recovered and repaired.problems == [] and repaired.lost_messages == 0
    assert [(m.topic, m.log_time_ns, m.data) for m in reader.iter_messages(repaired)] == \
        expected
    # Publish times and sequence numbers as the writer gave them, in the same order.
    original = mcap_messages(live.path)[:300]
    [mcap_file] = done.output.glob('*.mcap')
    assert mcap_messages(mcap_file) == original
    assert all(log - publish == PUBLISHED_EARLIER_NS for _, log, publish, *_ in original)

    # A complete MCAP: summary, chunk indexes, statistics; the same schemas and channels.
    with open(mcap_file, 'rb') as file, open(live.path, 'rb') as live_file:
        summary, live_summary = make_reader(file).get_summary(), \
            make_reader(live_file).get_summary()
    assert summary.statistics.message_count == 300 and summary.chunk_indexes
    assert all(c.message_index_offsets for c in summary.chunk_indexes)
    assert [(s.name, s.encoding, s.data) for s in summary.schemas.values()] == \
        [(s.name, s.encoding, s.data) for s in live_summary.schemas.values()]
    assert [(c.id, c.topic, c.message_encoding, c.metadata)
            for c in summary.channels.values()] == \
        [(c.id, c.topic, c.message_encoding, c.metadata)
         for c in live_summary.channels.values()]

    # metadata.yaml, as BagWriter writes it at close, with the counts of what is kept.
    info = yaml.safe_load((done.output / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    counts = {t: sum(1 for m in expected if m[0] == t) for t in (SERVO_JP_TOPIC, SIM_TIP_TOPIC)}
    assert info['message_count'] == 300
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    assert info['duration']['nanoseconds'] == 299 * MS
    assert info['relative_file_paths'] == [mcap_file.name]
    assert {t['topic_metadata']['name']: t['message_count']
            for t in info['topics_with_message_count']} == counts
    topic = info['topics_with_message_count'][0]['topic_metadata']
    assert topic['offered_qos_profiles'] == QOS and topic['type_description_hash'] == HASH

    # rosbags reads it as rosbag2 would: every message, its bytes and time, the counts.
    with AnyReader([done.output], default_typestore=TYPESTORE) as bag:
        assert {c.topic: c.msgcount for c in bag.connections} == counts
        assert {c.topic: c.digest for c in bag.connections}[SERVO_JP_TOPIC] == HASH
        assert [(c.topic, t, bytes(d)) for c, t, d in bag.messages()] == expected
        assert bag.message_count == 300


def test_reindex_leaves_a_complete_bag_alone_unless_forced(tmp_path, capsys):
    write_bag(tmp_path / 'whole', [(SERVO_JP_TOPIC, T0 + k, joint_state(T0)) for k in range(5)])
    assert reindex(tmp_path / 'whole').output is None
    assert cli.main(['reindex', str(tmp_path / 'whole')]) == 0
    assert 'nothing to repair' in capsys.readouterr().out
    assert not (tmp_path / 'whole-reindexed').exists()
    assert cli.main(['reindex', str(tmp_path / 'whole'), '--force', '-o',
                     str(tmp_path / 'again')]) == 0
    assert [m.log_time_ns for m in reader.iter_messages(tmp_path / 'again')] == \
        [T0 + k for k in range(5)]
    # A metadata.yaml that disagrees with the file is something to repair.
    (tmp_path / 'whole' / 'metadata.yaml').unlink()
    assert reindex(tmp_path / 'whole').output == tmp_path / 'whole-reindexed'


def test_cli_reindex_says_what_it_wrote(tmp_path, capsys):
    directory, _, _ = killed_bag(tmp_path)
    assert cli.main(['reindex', str(directory), '-o', str(tmp_path / 'fixed')]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith(f'{tmp_path / "fixed"}: 300 messages on 2 topics')
    assert 'warning:' in captured.err and 'truncated' in captured.err
    # A bare file's repaired bag goes next to it.
    bare = tmp_path / 'bare.mcap'
    shutil.copy(directory / 'killed_0.mcap', bare)
    assert cli.main(['reindex', str(bare)]) == 0
    assert reader.open_bag(tmp_path / 'bare-reindexed').message_count == 300


@pytest.mark.parametrize('make, message', [
    (lambda d: d / 'missing', 'no such file or directory'),
    (lambda d: (d / 'noise.mcap').write_bytes(b'not an mcap file at all') and d / 'noise.mcap',
     'not an MCAP file'),
    (lambda d: (d / 'empty.mcap').write_bytes(b'') or d / 'empty.mcap', 'empty file'),
])
def test_cli_reindex_of_bad_input_exits_2_with_one_line(tmp_path, capsys, make, message):
    assert cli.main(['reindex', str(make(tmp_path))]) == 2
    err = capsys.readouterr().err
    assert err.startswith('eyerobot-bag: ') and message in err and err.count('\n') == 1
    assert not list(tmp_path.glob('*-reindexed'))


def test_cli_reindex_never_writes_over_an_output(tmp_path, capsys):
    directory, _, _ = killed_bag(tmp_path)
    (tmp_path / 'killed-reindexed').mkdir()
    assert cli.main(['reindex', str(directory)]) == 2
    err = capsys.readouterr().err
    assert 'killed-reindexed exists' in err and err.count('\n') == 1
    assert list((tmp_path / 'killed-reindexed').iterdir()) == []
    with pytest.raises(BagError, match='exists'):
        reindex(directory, tmp_path / 'killed-reindexed')


# --------------------------------------------------------------------------- damage

@pytest.fixture(scope='module')
def run_bag(tmp_path_factory):
    """test_bags' made-up run (1,231 messages) in small chunks (83 of them)."""
    made = Run()
    directory = tmp_path_factory.mktemp('damage') / 'run'
    write_bag(directory, made.messages, {'dropped_total': '0'}, chunk_size=2048)
    return directory


def chunk_messages(path, chunk):
    """(log time, bytes) of the messages of one chunk of an undamaged file."""
    with open(path, 'rb') as file:
        file.seek(chunk.chunk_start_offset + 9)  # past the record's opcode and length
        record = Chunk.read(ReadDataStream(BytesIO(file.read(chunk.chunk_length - 9))))
    return [(m.log_time, m.data) for m in breakup_chunk(record, validate_crc=True)
            if isinstance(m, Message)]


def damaged_copy(bag_dir, tmp_path, where):
    """A copy with 8 bytes overwritten inside chunk `where` (0..1 of the chunks); the
    chunk index entry it hit, how many chunks there are, the messages it held."""
    source = bag_dir / 'run_0.mcap'
    with open(source, 'rb') as file:
        chunks = make_reader(file).get_summary().chunk_indexes
    chunk = chunks[int(where * (len(chunks) - 1))]
    data = bytearray(source.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle:middle + 8] = b'\xa5' * 8
    damaged = tmp_path / 'damaged'
    damaged.mkdir()
    (damaged / 'damaged_0.mcap').write_bytes(bytes(data))
    return damaged, chunk, len(chunks), chunk_messages(source, chunk)


@pytest.mark.parametrize('where', [0.0, 0.5, 1.0])
def test_a_damaged_chunk_costs_only_its_messages(run_bag, tmp_path, where):
    damaged, chunk, chunks, inside = damaged_copy(run_bag, tmp_path, where)
    original = list(reader.iter_messages(run_bag))
    assert chunks > 50 and 0 < len(inside) < 100
    # The chunk's messages are a run of the file's: where it starts.
    start = next(i for i in range(len(original)) if [
        (m.log_time_ns, m.data) for m in original[i:i + len(inside)]] == inside)
    bag = reader.open_bag(damaged)
    kept = list(reader.iter_messages(bag))
    assert kept == original[:start] + original[start + len(inside):]
    assert bag.message_count == len(kept) and bag.recovered
    assert bag.lost_messages == len(inside)
    [problem] = bag.problems
    end = chunk.chunk_start_offset + chunk.chunk_length
    assert f'(bytes {chunk.chunk_start_offset}-{end} of' in problem
    assert f'{len(inside)} messages lost' in problem and f' of {chunks} (bytes' in problem
    assert bag.recorder_metadata == {'dropped_total': '0'}  # found by the metadata index
    figures = analysis.report(bag)
    assert figures['recovered'] is True
    assert figures['lost'] == {'messages': len(inside), 'problems': [problem]}
    assert figures['samples_planned'] == 21 and figures['samples_reached'] >= 10
    # reindex keeps what is readable: the damaged chunk's messages are gone, nothing else.
    done = reindex(damaged)
    assert list(reader.iter_messages(done.output)) == kept


def test_a_whole_bag_reports_nothing_lost(run_bag):
    figures = analysis.report(run_bag)
    assert figures['recovered'] is False
    assert figures['lost'] == {'messages': 0, 'problems': []}


def test_a_damaged_summary_falls_back_to_the_stream(run_bag, tmp_path):
    data = bytearray((run_bag / 'run_0.mcap').read_bytes())
    data[-60] ^= 0xFF  # in the summary offsets, just before the footer: its CRC fails
    (tmp_path / 'summary.mcap').write_bytes(bytes(data))
    bag = reader.open_bag(tmp_path / 'summary.mcap')
    assert bag.files[0].index is None
    assert list(reader.iter_messages(bag)) == list(reader.iter_messages(run_bag))


def test_a_file_cut_short_stays_a_prefix(run_bag, tmp_path):
    data = (run_bag / 'run_0.mcap').read_bytes()
    (tmp_path / 'cut.mcap').write_bytes(data[:len(data) // 3])
    bag = reader.open_bag(tmp_path / 'cut.mcap')
    kept = list(reader.iter_messages(bag))
    assert kept == list(reader.iter_messages(run_bag))[:len(kept)] and kept
    assert analysis.report(bag)['lost'] == {'messages': None, 'problems': bag.problems}


def test_iter_messages_reads_chunk_by_chunk(run_bag, monkeypatch):
    """Lazy: the first message comes after one chunk is read, not the whole file."""
    read = []
    real = reader._chunk_records
    monkeypatch.setattr(reader, '_chunk_records',
                        lambda file, chunk: read.append(chunk) or real(file, chunk))
    bag = reader.open_bag(run_bag)
    read.clear()
    next(reader.iter_messages(bag))
    assert len(read) == 1
    assert Path(bag.files[0].path).name == 'run_0.mcap'
