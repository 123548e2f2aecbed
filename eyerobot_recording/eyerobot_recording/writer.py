"""Writing a bag as rosbag2 (Jazzy) writes it with its MCAP storage (see bag_format).

`BagWriter(directory)` opens `<name>/<name>_0.mcap` and writes metadata.yaml at once;
`add_topic` registers a topic (and rewrites metadata.yaml), `write` stores CDR bytes as
they arrived, `flush()` finishes the open chunk (what a crash cannot take) and `close()`
writes the summary and metadata.yaml with the counts. `add_recorded_topic` copies a topic
another bag recorded (reindex). docs/architecture.md, "Bags".
"""

import io
import os
import tempfile
import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.data_stream import RecordBuilder
from mcap.writer import CompressionType, Writer

from eyerobot_common.definitions import DefinitionError, message_definition

from .bag_format import (
    BAG_VERSION,
    MESSAGE_ENCODING,
    PROFILE,
    RECORDER_METADATA,
    ROS_DISTRO,
    SCHEMA_ENCODING,
    BagError,
)

# Infinite durations as rmw reports them (RMW_DURATION_INFINITE).
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}


def _duration(value) -> dict:
    """{'sec', 'nsec'} of an rclpy Duration (nanoseconds) or of a plain int [ns]."""
    ns = getattr(value, 'nanoseconds', value)
    if ns is None or ns >= 2 ** 63 - 1 or ns < 0:
        return dict(_INFINITE)
    return {'sec': int(ns // 1_000_000_000), 'nsec': int(ns % 1_000_000_000)}


def qos_dict(profile) -> dict:
    """A QoS profile (rclpy QoSProfile) as rosbag2 writes it in bag format 9."""
    def name(policy) -> str:
        text = getattr(policy, 'name', str(policy)).lower()
        return {'system_default': 'system_default', 'best_available': 'best_available'}.get(
            text, text)
    return {
        'history': name(profile.history), 'depth': int(profile.depth),
        'reliability': name(profile.reliability), 'durability': name(profile.durability),
        'deadline': _duration(profile.deadline), 'lifespan': _duration(profile.lifespan),
        'liveliness': name(profile.liveliness),
        'liveliness_lease_duration': _duration(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


class _RecordBytes:
    """A record written already, as its bytes: written again as it is."""

    __slots__ = ('data',)

    def __init__(self, data: bytes):
        self.data = data

    def write(self, builder: RecordBuilder) -> None:
        builder.write(self.data)


class _SpilledChunkIndexes:
    """Stands in for the list of chunk indexes of mcap's Writer, which gets one per chunk
    (one a flush: two a second) and holds them all, as Python objects of about 1.6 kB
    each, until finish() writes them into the summary: the recorder grew by 0.08 MiB a
    lap of the soak (bench/soak.py). Here each index is written to its record's bytes
    when it comes (about 0.25 kB with the graph's 21 topics) and kept in an unnamed
    temporary file (gone with the process); finish() reads them back in order."""

    def __init__(self):
        self._file = tempfile.TemporaryFile()  # noqa: SIM115 (closed in close())
        self._sizes = array('I')  # each record's length: 4 bytes a chunk

    def append(self, index) -> None:
        builder = RecordBuilder()
        index.write(builder)
        data = builder.end()
        self._file.seek(0, io.SEEK_END)
        self._file.write(data)
        self._sizes.append(len(data))

    def __iter__(self):
        self._file.seek(0)
        for size in self._sizes:
            yield _RecordBytes(self._file.read(size))

    def close(self) -> None:
        self._file.close()


def _spill_chunk_indexes(writer: Writer) -> _SpilledChunkIndexes:
    """Put a _SpilledChunkIndexes in place of `writer`'s list (a private attribute of
    mcap 1.x's Writer: a version without it is refused here, not left to grow)."""
    name = '_Writer__chunk_indices'
    if not isinstance(getattr(writer, name, None), list) or getattr(writer, name):
        raise RuntimeError(f'this mcap Writer has no empty {name} list; eyerobot_recording.'
                           'writer needs the mcap version of constraints.txt')
    spilled = _SpilledChunkIndexes()
    setattr(writer, name, spilled)
    return spilled


@dataclass
class _Topic:
    name: str
    type: str
    qos: list[dict]
    type_hash: str
    channel: int
    count: int = 0
    serialization_format: str = MESSAGE_ENCODING


@dataclass
class BagWriter:
    """Writes one bag directory, rosbag2-compatible; see the module docstring."""

    directory: Path
    chunk_size: int = 4 * 1024 * 1024
    compression: CompressionType = CompressionType.ZSTD
    topics: dict[str, _Topic] = field(default_factory=dict)

    def __post_init__(self):
        self.directory = Path(self.directory)
        if self.directory.exists() and any(self.directory.iterdir()):
            raise BagError(f'{self.directory} exists and is not empty; choose another bag name')
        self.directory.mkdir(parents=True, exist_ok=True)
        self.name = self.directory.name
        self.path = self.directory / f'{self.name}_0.mcap'
        self._file = open(self.path, 'wb')  # noqa: SIM115 (closed in close())
        self._writer = Writer(self._file, chunk_size=self.chunk_size,
                              compression=self.compression)
        self._chunk_indexes = _spill_chunk_indexes(self._writer)
        self._writer.start(profile=PROFILE, library='eyerobot recorder (rosbag2 mcap format)')
        self._schemas: dict[tuple[str, str, bytes], int] = {}  # (name, encoding, data): id
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self.closed = False
        self.write_metadata_yaml()  # a killed writer leaves a bag directory rosbag2 knows

    def add_topic(self, topic: str, type_name: str, qos_profiles: list[dict],
                  type_hash: str = '') -> None:
        if topic in self.topics:
            return
        try:
            definition = message_definition(type_name)
        except DefinitionError as error:
            raise BagError(str(error)) from None
        qos_text = yaml.safe_dump(qos_profiles, default_flow_style=False, sort_keys=False)
        self._register(_Topic(topic, type_name, qos_profiles, type_hash, 0),
                       SCHEMA_ENCODING, definition.encode(),
                       {'offered_qos_profiles': qos_text, 'topic_type_hash': type_hash})

    def add_recorded_topic(self, topic: str, type_name: str, schema_encoding: str,
                           schema_data: bytes | None, channel_metadata: dict[str, str],
                           message_encoding: str = MESSAGE_ENCODING) -> None:
        """A topic as another bag recorded it: its schema (`schema_data` None: the
        channel had none) and its channel's metadata go into the file as they are;
        metadata.yaml takes the QoS and the type hash from that metadata."""
        if topic in self.topics:
            raise BagError(f'{self.path}: topic {topic} is registered already')
        try:
            qos = yaml.safe_load(channel_metadata.get('offered_qos_profiles') or '[]')
        except yaml.YAMLError:
            qos = []
        qos = [p for p in qos if isinstance(p, dict)] if isinstance(qos, list) else []
        self._register(_Topic(topic, type_name, qos,
                              str(channel_metadata.get('topic_type_hash', '')), 0,
                              serialization_format=message_encoding),
                       schema_encoding, schema_data, dict(channel_metadata))

    def _register(self, entry: _Topic, schema_encoding: str, schema_data: bytes | None,
                  channel_metadata: dict[str, str]) -> None:
        schema = 0  # MCAP's "no schema"
        if schema_data is not None:
            key = (entry.type, schema_encoding, bytes(schema_data))
            if key not in self._schemas:
                self._schemas[key] = self._writer.register_schema(*key)
            schema = self._schemas[key]
        entry.channel = self._writer.register_channel(
            entry.name, entry.serialization_format, schema, channel_metadata)
        self.topics[entry.name] = entry
        self.write_metadata_yaml()

    def write(self, topic: str, data: bytes, log_time_ns: int | None = None,
              publish_time_ns: int | None = None, sequence: int | None = None) -> None:
        """Store one message; `sequence` (MCAP's) defaults to the topic's count so far."""
        entry = self.topics[topic]
        log_time = time.time_ns() if log_time_ns is None else int(log_time_ns)
        self._writer.add_message(entry.channel, log_time=log_time, data=bytes(data),
                                 publish_time=log_time if publish_time_ns is None
                                 else int(publish_time_ns),
                                 sequence=entry.count if sequence is None else int(sequence))
        entry.count += 1
        self.first_ns = log_time if self.first_ns is None else min(self.first_ns, log_time)
        self.last_ns = log_time if self.last_ns is None else max(self.last_ns, log_time)

    def flush(self) -> None:
        """Finish the open chunk and push it to the file (what a crash cannot take)."""
        if not self.closed:
            self._writer.flush()
            os.fsync(self._file.fileno())

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """An MCAP metadata record (close() writes the recorder's)."""
        self._writer.add_metadata(name, dict(data))

    def close(self, recorder_metadata: dict[str, str] | None = None) -> None:
        if self.closed:
            return
        if recorder_metadata:
            self.add_metadata(RECORDER_METADATA, recorder_metadata)
        self._writer.finish()
        self._file.close()
        self._chunk_indexes.close()
        self.closed = True
        self.write_metadata_yaml()

    def write_metadata_yaml(self) -> None:
        start = self.first_ns or 0
        duration = (self.last_ns - self.first_ns) if self.first_ns is not None else 0
        count = sum(t.count for t in self.topics.values())
        info = {
            'version': BAG_VERSION, 'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type,
                                    'serialization_format': t.serialization_format,
                                    'offered_qos_profiles': t.qos,
                                    'type_description_hash': t.type_hash},
                 'message_count': t.count} for t in self.topics.values()],
            'compression_format': '', 'compression_mode': '',
            'relative_file_paths': [self.path.name],
            'files': [{'path': self.path.name,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': None, 'ros_distro': ROS_DISTRO,
        }
        text = yaml.safe_dump({'rosbag2_bagfile_information': info}, default_flow_style=False,
                              sort_keys=False)
        # Written aside and renamed: a writer killed meanwhile leaves the last whole file.
        path = self.directory / 'metadata.yaml'
        aside = path.with_name(path.name + '.tmp')
        aside.write_text(text, encoding='utf-8')
        os.replace(aside, path)
