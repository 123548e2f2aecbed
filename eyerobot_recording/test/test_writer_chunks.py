"""A long recording: one chunk a flush, every chunk in the summary's index, and the
writer's chunk indexes kept out of memory (eyerobot_recording.writer)."""

import gc

from mcap.reader import make_reader
from mcap.records import ChunkIndex
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from eyerobot_recording.reader import open_bag
from eyerobot_recording.writer import BagWriter

TOPICS = ('/a', '/b', '/c')
FLUSHES = 300  # two and a half minutes of a recorder's flushes (every 0.5 s)
PER_CHUNK = 7


def _write(directory, flushes=FLUSHES):
    writer = BagWriter(directory)
    for topic in TOPICS:
        writer.add_topic(topic, 'std_msgs/msg/String', [])
    n = 0
    for _ in range(flushes):
        for _ in range(PER_CHUNK):
            writer.write(TOPICS[n % len(TOPICS)], serialize_message(String(data=str(n))),
                         log_time_ns=1_000 + n)
            n += 1
        writer.flush()
    return writer, n


def test_every_flushed_chunk_is_in_the_summary_and_every_message_reads_back(tmp_path):
    writer, count = _write(tmp_path / 'bag')
    writer.close()
    with open(writer.path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    indexes = summary.chunk_indexes
    assert len(indexes) == FLUSHES == summary.statistics.chunk_count
    # In order, each where its chunk is, with its own messages' times.
    assert [i.message_start_time for i in indexes] == [1_000 + PER_CHUNK * k
                                                       for k in range(FLUSHES)]
    assert [i.message_end_time for i in indexes] == [1_000 + PER_CHUNK * k + PER_CHUNK - 1
                                                     for k in range(FLUSHES)]
    offsets = [i.chunk_start_offset for i in indexes]
    assert offsets == sorted(offsets) and len(set(offsets)) == FLUSHES
    assert all(set(i.message_index_offsets) == {1, 2, 3} for i in indexes)
    bag = open_bag(tmp_path / 'bag')
    assert not bag.recovered
    read = [(m.topic, m.log_time_ns) for m in bag.messages()]
    assert read == [(TOPICS[n % len(TOPICS)], 1_000 + n) for n in range(count)]


def test_the_chunk_indexes_wait_on_disk_not_in_memory(tmp_path):
    # mcap's own Writer holds one ChunkIndex object a chunk until it closes.
    writer, _ = _write(tmp_path / 'bag')
    gc.collect()
    held = sum(1 for o in gc.get_objects() if isinstance(o, ChunkIndex))
    assert held == 0
    writer.close()
